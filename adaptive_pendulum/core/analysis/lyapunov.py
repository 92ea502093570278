"""The Lyapunov function of the GAS laws, V = X^T P X + Phi^T Gamma^-1 Phi (20), whose derivative is -X^T Q X
(26) in continuous time. A simulation diagnostic: it needs the true parameters (Phi = Pi - Pi-hat) and the true
M, D, K of the error equation (11), which no real controller has.

X = [E, E'] and (11) in state-space form (19): A = [[0, I], [-H, -G]], B = [0; I], C = [Psi, I] (E_f = E' + Psi E),
G = M^-1 (D + Kd), H = M^-1 (K + Kp). P is the matrix of the SPR conditions (18), A^T P + P A = -Q < 0 and
P B = C^T: PB = C^T fixes P = [[P11, Psi], [Psi, I]], and P11 = sym(Psi G + H^T) cancels the cross terms of
A^T P + P A, leaving Q = diag(Psi H + H^T Psi, G + G^T - 2 Psi). If that P or Q is not definite, P11 is searched
numerically; if none is found, V is not defined (the reason says why).

Under a robust modification (core/laws/robust.py) V keeps its formula; what it says changes (`STATEMENTS`): with
projection (the true parameters inside the box) V' <= -X^T Q X still; with sigma and e_mod only
V' <= -X^T Q X - l |Phi|_G^2 + l |Pi - est0|_G^2 (V may rise, ultimately bounded); with the dead zone (26) does not
hold and V is not defined for the run (`why` says so).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..model.signals import DTH, DTH_D, TH, TH_D
from ..params.table import BY_NAME

#: The laws whose adaptation is (25) and so have V of (20).
GAS_LAWS = ("gas_compact", "gas_neural")
LABELS = ("V", "V_error", "V_parameters")  # V = X^T P X + Phi^T Gamma^-1 Phi, and its two terms
DEFAULT_RATE = BY_NAME["lyapunov.rate"].default  # the parameter table is its one home
#: What (20) guarantees under each robust modification (doc/robustness.md); the dead zone: nothing.
STATEMENTS = {
    "none": "V' = -X^T Q X (26): V does not rise",
    "projection": "V' <= -X^T Q X (26) with the true parameters inside the box: V does not rise",
    "sigma": "V' <= -X^T Q X - sigma |Phi|_G^2 + sigma |Pi - est0|_G^2 (|v|_G^2 = v^T Gamma^-1 v): V may rise only "
             "while X^T Q X + sigma |Phi|_G^2 < sigma |Pi - est0|_G^2 (ultimately bounded, not monotone)",
    "e_mod": "V' <= -X^T Q X - nu |E_f| (|Phi|_G^2 - |Pi - est0|_G^2) (|v|_G^2 = v^T Gamma^-1 v): V may rise only "
             "while |Phi|_G < |Pi - est0|_G or X^T Q X is small (ultimately bounded, not monotone)",
}


@dataclass(frozen=True)
class Spr:
    """P and Q of (18) for one pendulum and set of gains, with the checks."""

    a: np.ndarray
    p: np.ndarray
    q: np.ndarray

    @property
    def p_min_eigenvalue(self) -> float:
        return float(np.linalg.eigvalsh(self.p)[0])

    @property
    def q_min_eigenvalue(self) -> float:
        return float(np.linalg.eigvalsh(self.q)[0])

    @property
    def valid(self) -> bool:
        return self.p_min_eigenvalue > 0 and self.q_min_eigenvalue > 0


def error_system(pendulum, kp, kd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A of (19) and its G, H (11)."""
    minv = np.linalg.inv(pendulum.M)
    g = minv @ (pendulum.D + np.diag(np.asarray(kd, dtype=float)))
    h = minv @ (pendulum.K + np.diag(np.asarray(kp, dtype=float)))
    a = np.zeros((4, 4))
    a[0:2, 2:4] = np.eye(2)
    a[2:4, 0:2] = -h
    a[2:4, 2:4] = -g
    return a, g, h


def _p_of(p11: np.ndarray, psi: np.ndarray) -> np.ndarray:
    p = np.zeros((4, 4))
    p[0:2, 0:2] = p11
    p[0:2, 2:4] = psi
    p[2:4, 0:2] = psi
    p[2:4, 2:4] = np.eye(2)
    return p


def spr(pendulum, kp, kd, psi) -> Spr:
    """P, Q of (18) with P B = C^T; P11 from the cross-term cancellation, else the best found numerically."""
    a, g, h = error_system(pendulum, kp, kd)
    ps = np.diag(np.asarray(psi, dtype=float))
    p11 = ps @ g + h.T
    p = _p_of(0.5 * (p11 + p11.T), ps)
    q = -(a.T @ p + p @ a)
    best = Spr(a, p, q)
    if best.valid:
        return best
    from scipy.optimize import minimize

    def worst(v):
        pp = _p_of(np.array([[v[0], v[1]], [v[1], v[2]]]), ps)
        return max(float(np.linalg.eigvalsh(a.T @ pp + pp @ a)[-1]), -float(np.linalg.eigvalsh(pp)[0]))

    x0 = [p[0, 0], p[0, 1], p[1, 1]]
    res = minimize(worst, x0, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
    pp = _p_of(np.array([[res.x[0], res.x[1]], [res.x[1], res.x[2]]]), ps)
    cand = Spr(a, pp, -(a.T @ pp + pp @ a))
    return cand if cand.valid else best


def gamma_inverse(law) -> tuple[np.ndarray | None, str]:
    """Gamma^-1 of (20) for this law's gains, or (None, why not). With lump_inertia (doc/paper-notes.md#9) the
    law's rate is Gamma M^-1-free, i.e. (25) with Gamma_eff = Gamma M (per weight row for (45); for (44) only when
    I1 = I2)."""
    if law.name not in GAS_LAWS:
        return None, f"{law.name} is not a GAS law (25): V of (20) is defined for {', '.join(GAS_LAWS)}"
    g = np.asarray(law.gains, dtype=float).copy()
    if np.any(g <= 0):
        return None, f"{law.gain_parameter} has a zero gain: Gamma^-1 of (20) does not exist"
    if law.lump_inertia:
        inertia = np.asarray(law.pendulum.inertia, dtype=float)
        if len(g) == 8:
            g *= np.repeat(inertia, 4)
        elif inertia[0] == inertia[1]:
            g *= inertia[0]
        else:
            return None, "lump_inertia with I1 != I2: (44) is then not (25) for any Gamma, V of (20) does not exist"
    return 1.0 / g, ""


@njit(cache=True)
def values(p, ginv, true, des, state, est, out):
    """out[k] = (V, X^T P X, Phi^T Gamma^-1 Phi) at every sample k; X = [E, E'], Phi = true - est."""
    x = np.empty(4)
    for k in range(des.shape[0]):
        x[0] = des[k, TH_D] - state[k, TH]
        x[1] = des[k, TH_D + 1] - state[k, TH + 1]
        x[2] = des[k, DTH_D] - state[k, DTH]
        x[3] = des[k, DTH_D + 1] - state[k, DTH + 1]
        ve = 0.0
        for i in range(4):
            for j in range(4):
                ve += x[i] * p[i, j] * x[j]
        vp = 0.0
        for j in range(est.shape[1]):
            e = true[j] - est[k, j]
            vp += e * ginv[j] * e
        out[k, 0] = ve + vp
        out[k, 1] = ve
        out[k, 2] = vp


class Function:
    """V of (20) for one law (its gains, PD and filter gains) on the true pendulum; `why` says why it is None."""

    def __init__(self, law, pendulum):
        self.ginv, self.why = gamma_inverse(law)
        robust = getattr(law, "robust", None)
        self.modification = robust.modification if robust is not None else "none"
        if self.ginv is not None and self.modification == "dead_zone":
            self.ginv, self.why = None, ("robust.modification dead_zone: inside the zone the law does not adapt and "
                                         "the error term of (26) is not cancelled, so V of (20) is no Lyapunov "
                                         "function of this run")
        if self.ginv is not None and self.modification == "projection":
            lo, hi = robust.bounds(len(law.labels), pendulum.length, pendulum.mgl)
            true = law.true_estimates()
            if np.any(true < lo) or np.any(true > hi):
                self.ginv, self.why = None, ("robust.modification projection with the true parameters outside "
                                             "robust.lower..upper: (26) does not hold")
        self.spr = None
        if self.ginv is not None:
            self.spr = spr(pendulum, law.kp, law.kd, law.psi)
            if not self.spr.valid:
                self.why = (f"no P of (18) with P B = C^T: P min eigenvalue {self.spr.p_min_eigenvalue:.3g}, "
                            f"Q min eigenvalue {self.spr.q_min_eigenvalue:.3g}")
                self.ginv = None
        self.true = law.true_estimates()

    @property
    def defined(self) -> bool:
        return self.ginv is not None

    def of(self, desired, state, estimates) -> np.ndarray:
        """(N, 3): V, X^T P X, Phi^T Gamma^-1 Phi at each sample."""
        des = np.ascontiguousarray(desired, dtype=float)
        out = np.empty((des.shape[0], 3))
        values(self.spr.p, self.ginv, self.true, des, np.ascontiguousarray(state, dtype=float),
               np.ascontiguousarray(estimates, dtype=float), out)
        return out


def increases(v: np.ndarray) -> dict:
    """metrics.json "lyapunov": how often and by how much V rose from one sample to the next."""
    dv = np.diff(np.asarray(v, dtype=float))
    dv = dv[np.isfinite(dv)]
    up = dv[dv > 0]
    return {"increases": int(up.size), "max_increase": float(up.max()) if up.size else 0.0}
