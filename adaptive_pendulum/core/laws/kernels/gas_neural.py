"""Kernels of the neural controller with the GAS law on the 8 weights (45)/(39) and output (31)."""

from __future__ import annotations

from numba import njit

from ...model.pd import filtered_error
from ..context import GAINS, MINV, PSI
from . import robust
from .network import network_torque, weight_step


@njit(cache=True)
def control(est, c, d, x, out):
    """(31) tau_i = w_i^T x_i."""
    network_torque(est, d, out)


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(45) dw_i/dt = (1/I_i) Gamma_i E_f,i x_i, one Euler step of dt; 1/I_i true or lumped (#9), as in (44); with
    the robust modification of c (kernels/robust.py)."""
    s1 = dt * filtered_error(c[PSI:PSI + 2], d, x, 0) * c[MINV]
    s2 = dt * filtered_error(c[PSI:PSI + 2], d, x, 1) * c[MINV + 1]
    f = robust.before(est, c, d, x, 8, dt)
    weight_step(est, c[GAINS:GAINS + 8], s1 * f, s2 * f, d)
    robust.after(est, c, 8)
