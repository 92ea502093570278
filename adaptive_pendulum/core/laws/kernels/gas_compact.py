"""Kernels of the neural controller with the GAS law on the compact parameters (44) and output (7)."""

from __future__ import annotations

from numba import njit

from ...model.pd import filtered_error
from ...model.signals import DDTH_D, DTH_D, TH_D
from ..context import MINV, PSI
from . import robust
from .compact import gradient_step, model_torque


@njit(cache=True)
def control(est, c, d, x, out):
    """(7) u_NN = M-hat ddth_d + D-hat dth_d + K-hat th_d."""
    model_torque(est, c, d[TH_D], d[TH_D + 1], d[DTH_D], d[DTH_D + 1], d[DDTH_D], d[DDTH_D + 1], out)


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(44) dPi/dt = Gamma W_d^T M^-1 E_f, W_d = W (42) of the desired signals; M^-1 true or lumped (#9); with the
    robust modification of c (kernels/robust.py)."""
    s1 = filtered_error(c[PSI:PSI + 2], d, x, 0) * c[MINV]
    s2 = filtered_error(c[PSI:PSI + 2], d, x, 1) * c[MINV + 1]
    f = robust.before(est, c, d, x, 4, dt)
    gradient_step(est, c, dt, d[TH_D], d[TH_D + 1], d[DTH_D], d[DTH_D + 1], d[DDTH_D], d[DDTH_D + 1], s1 * f,
                  s2 * f)
    robust.after(est, c, 4)
