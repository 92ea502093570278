"""Plant (27)-(29) under a zero-order hold (doc/paper-notes.md#14): x[k+1] = Ad x[k] + Bd u[k],
x = [th1, th2, dth1, dth2].

Ad, Bd come from the matrix exponential (exact) or from RK4 substeps (the RK4 map of a linear system with a
held input is itself linear); both integrators step through the same kernel, so they differ only in Ad, Bd.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.linalg import expm

from .pendulum import Pendulum
from .signals import DTH, TH

INTEGRATORS = ("exact", "rk4")


def continuous_matrices(p: Pendulum) -> tuple[np.ndarray, np.ndarray]:
    """State-space form of (27): xdot = A x + B u."""
    minv = np.linalg.inv(p.M)
    a = np.zeros((4, 4))
    a[0:2, 2:4] = np.eye(2)
    a[2:4, 0:2] = -minv @ p.K
    a[2:4, 2:4] = -minv @ p.D
    b = np.zeros((4, 2))
    b[2:4, :] = minv
    return a, b


def discretize(p: Pendulum, dt: float, integrator: str = "exact", substeps: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(doc/paper-notes.md#14) ZOH discretisation over one control period: exact (expm) or `substeps` RK4 steps."""
    a, b = continuous_matrices(p)
    if integrator == "exact":
        aug = np.zeros((6, 6))
        aug[0:4, 0:4] = a
        aug[0:4, 4:6] = b
        e = expm(aug * dt)
        return np.ascontiguousarray(e[0:4, 0:4]), np.ascontiguousarray(e[0:4, 4:6])
    if integrator == "rk4":
        h = dt / substeps
        ha = h * a
        i4 = np.eye(4)
        ha2 = ha @ ha
        ha3 = ha2 @ ha
        phi = i4 + ha + ha2 / 2.0 + ha3 / 6.0 + ha3 @ ha / 24.0
        gam = h * (i4 + ha / 2.0 + ha2 / 6.0 + ha3 / 24.0) @ b
        ad, bd = np.eye(4), np.zeros((4, 2))
        for _ in range(substeps):
            ad, bd = phi @ ad, phi @ bd + gam
        return ad, bd
    raise ValueError(f"unknown integrator {integrator!r} (expected one of {', '.join(INTEGRATORS)})")


@njit(cache=True)
def step(ad: np.ndarray, bd: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """(#14) one held-input sample: out = Ad x + Bd u (out may not alias x)."""
    for i in range(4):
        s = 0.0
        for j in range(4):
            s += ad[i, j] * x[j]
        for j in range(2):
            s += bd[i, j] * u[j]
        out[i] = s


@njit(cache=True)
def acceleration(minv: np.ndarray, dmat: np.ndarray, kmat: np.ndarray, x: np.ndarray, u: np.ndarray,
                 out: np.ndarray) -> None:
    """(27) measured acceleration at the start of the held sample: M^-1 (u - D dth - K th) (doc/paper-notes.md#11)."""
    for i in range(2):
        f = u[i]
        for j in range(2):
            f -= dmat[i, j] * x[DTH + j] + kmat[i, j] * x[TH + j]
        out[i] = minv[i] * f


class Plant:
    """The simulated pendulum: holds Ad, Bd and the true M^-1, D, K; one call advances one control period."""

    def __init__(self, pendulum: Pendulum, dt: float, integrator: str = "exact", substeps: int = 10):
        self.pendulum = pendulum
        self.dt = dt
        self.ad, self.bd = discretize(pendulum, dt, integrator, substeps)
        self.minv = 1.0 / np.asarray(pendulum.inertia, dtype=float)
        self.dmat = pendulum.D
        self.kmat = pendulum.K

    def acceleration(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.empty(2)
        acceleration(self.minv, self.dmat, self.kmat, x, u, out)
        return out

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.empty(4)
        step(self.ad, self.bd, np.asarray(x, dtype=float), np.asarray(u, dtype=float), out)
        return out
