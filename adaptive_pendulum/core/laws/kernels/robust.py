"""Kernels of the robust modifications (core/laws/robust.py has the equations and sources), shared by all four laws.

A law's adapt kernel calls `before` (the leakage of sigma / e_mod, applied at the start-of-sample estimates, and
the dead zone's scale of the training signal), then its own step with the training signal times that scale, then
`after` (the projection). With robust.modification none, `before` returns 1.0 and touches nothing and `after` does
nothing: the step is the paper's, bit for bit (x * 1.0 == x).
"""

from __future__ import annotations

import math

from numba import njit

from ...model.pd import filtered_error
from ..context import DEAD_ZONE_WIDTH, LOWER, NU, PRIOR, PSI, ROBUST, SIGMA_GAIN, UPPER

NONE, SIGMA, E_MOD, PROJECTION, DEAD_ZONE = 0, 1, 2, 3, 4


@njit(cache=True)
def error_norm(c, d, x):
    """|E_f| of (43): the size of the training error that e_mod and the dead zone measure."""
    e1 = filtered_error(c[PSI:PSI + 2], d, x, 0)
    e2 = filtered_error(c[PSI:PSI + 2], d, x, 1)
    return math.sqrt(e1 * e1 + e2 * e2)


@njit(cache=True)
def leak(est, c, n, dt, lam):
    """est_j -= dt lam (est_j - est0_j): the leakage's Euler step, lam in 1/s."""
    for j in range(n):
        est[j] -= dt * lam * (est[j] - c[PRIOR + j])


@njit(cache=True)
def before(est, c, d, x, n, dt):
    """The modification's part before the law's step: returns the factor of the training signal."""
    mod = int(c[ROBUST])
    if mod == NONE or mod == PROJECTION:
        return 1.0
    if mod == SIGMA:
        leak(est, c, n, dt, c[SIGMA_GAIN])
        return 1.0
    e = error_norm(c, d, x)
    if mod == E_MOD:
        leak(est, c, n, dt, c[NU] * e)
        return 1.0
    w = c[DEAD_ZONE_WIDTH]  # DEAD_ZONE
    return 0.0 if e <= w else 1.0 - w / e


@njit(cache=True)
def after(est, c, n):
    """The projection onto [lower, upper] after the step (a box and a diagonal Gamma: a component-wise clip)."""
    if int(c[ROBUST]) == PROJECTION:
        for j in range(n):
            est[j] = min(max(est[j], c[LOWER + j]), c[UPPER + j])
