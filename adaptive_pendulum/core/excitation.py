"""Persistent excitation (50) of a scenario's trajectory for its law: alpha I_r <= int W_d^T W_d dt <= beta I_r.

W_d is the law's regressor of the desired signals, (42) for the compact parameters [I1, I2, b, k] of (41)/(44)
(Craig's W at zero tracking error) and (38) for the network's 8 weights of (45)/(46), which is block-diagonal:
each neuron is a problem of four parameters of its own (Section VI). The integral's smallest eigenvalue over a
window is alpha: zero (to rounding) means some direction of the parameter error is never excited, and the
estimates may settle on wrong values there; the rank says how many directions are.
"""

from __future__ import annotations

import numpy as np

from .signals import DDTH_D

RANK_TOLERANCE = 1e-9  # an eigenvalue below this times the largest counts as zero
STEP_S = 1e-3  # the integral's step (the desired signals are smooth at this scale)


def gram(experiment, t0: float = 0.0, t1: float | None = None) -> np.ndarray:
    """int_{t0}^{t1} W_d^T W_d dt (r x r) of the experiment's trajectory and law (t1: the end of the run)."""
    dt = experiment.dt
    t1 = experiment.duration if t1 is None else t1
    stride = max(1, int(round(STEP_S / dt)))
    k0, k1 = int(round(t0 / dt)), int(round(t1 / dt))
    law = experiment.law
    des = experiment.schedule.samples(k0, k1 - k0 + 1, dt)[::stride]
    w = np.array([law.regressor(d, d[:4], d[DDTH_D:DDTH_D + 2]) for d in des])  # zero tracking error
    weights = np.full(len(des), stride * dt)
    weights[[0, -1]] *= 0.5  # trapezoid
    return np.einsum("k,kij,kil->jl", weights, w, w)


def blocks(experiment) -> list[tuple[str, slice]]:
    """The independent parameter groups: the compact vector, or each neuron's four weights."""
    r = len(experiment.law.labels)
    return [("compact", slice(0, 4))] if r == 4 else [("neuron 1", slice(0, 4)), ("neuron 2", slice(4, 8))]


def excitation(experiment, t0: float = 0.0, t1: float | None = None) -> list[dict]:
    """Per parameter group: the eigenvalues of (50)'s integral over [t0, t1], its rank, alpha = the smallest."""
    g = gram(experiment, t0, t1)
    out = []
    for name, sl in blocks(experiment):
        eig = np.linalg.eigvalsh(g[sl, sl])
        eig = np.where(eig > RANK_TOLERANCE * max(eig.max(), 0.0), eig, 0.0)  # rounding noise is zero
        rank = int(np.count_nonzero(eig))
        out.append({"parameters": name, "labels": list(experiment.law.labels[sl]), "eigenvalues": eig.tolist(),
                    "rank": rank, "of": eig.size, "alpha": float(eig.min())})
    return out
