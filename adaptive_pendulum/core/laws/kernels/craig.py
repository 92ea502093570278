"""Kernels of Craig's adaptive computed-torque controller (2) with adaptation law (41)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.pd import filtered_error, pd_output
from ...model.signals import DDTH_D, DTH, TH
from ..context import INERTIA_MIN, KD, KP, PSI
from . import robust
from .compact import gradient_step, model_torque


@njit(cache=True)
def control(est, c, d, x, out):
    """(2) u = M-hat (ddth_d + Kd E' + Kp E) + D-hat dth + K-hat th, less the u_PD (8) the PD node adds."""
    servo = np.empty(2)
    pd_output(c[KP:KP + 2], c[KD:KD + 2], d, x, servo)
    model_torque(est, c, x[TH], x[TH + 1], x[DTH], x[DTH + 1], d[DDTH_D] + servo[0], d[DDTH_D + 1] + servo[1], out)
    out[0] -= servo[0]
    out[1] -= servo[1]


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(41) dPi/dt = Gamma W^T M-hat^-1 E_f, W (42) of the measured signals; I-hat kept >= inertia_min (#11);
    with the robust modification of c (kernels/robust.py)."""
    s1 = filtered_error(c[PSI:PSI + 2], d, x, 0) / est[0]
    s2 = filtered_error(c[PSI:PSI + 2], d, x, 1) / est[1]
    f = robust.before(est, c, d, x, 4, dt)
    gradient_step(est, c, dt, x[TH], x[TH + 1], x[DTH], x[DTH + 1], acc[0], acc[1], s1 * f, s2 * f)
    robust.after(est, c, 4)
    est[0] = max(est[0], c[INERTIA_MIN])
    est[1] = max(est[1], c[INERTIA_MIN])
