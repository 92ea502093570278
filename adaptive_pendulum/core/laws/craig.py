"""Craig's adaptive computed-torque controller (2) with adaptation law (41), W of (42) from measured signals."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..pd import filtered_error, pd_output
from .base import CompactLaw
from .compact import gradient_step, model_torque, regressor
from .context import INERTIA_MIN, KD, KP, PSI


@njit(cache=True)
def control(est, c, d, x, out):
    """(2) u = M-hat (ddth_d + Kd E' + Kp E) + D-hat dth + K-hat th, less the u_PD (8) the PD node adds."""
    servo = np.empty(2)
    pd_output(c[KP:KP + 2], c[KD:KD + 2], d, x, servo)
    model_torque(est, c, x[0], x[1], x[2], x[3], d[4] + servo[0], d[5] + servo[1], out)
    out[0] -= servo[0]
    out[1] -= servo[1]


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(41) dPi/dt = Gamma W^T M-hat^-1 E_f, W (42) with the measured acceleration; I-hat kept >= inertia_min."""
    s1 = filtered_error(c[PSI:PSI + 2], d, x, 0) / est[0]
    s2 = filtered_error(c[PSI:PSI + 2], d, x, 1) / est[1]
    gradient_step(est, c, dt, x[0], x[1], x[2], x[3], acc[0], acc[1], s1, s2)
    est[0] = max(est[0], c[INERTIA_MIN])
    est[1] = max(est[1], c[INERTIA_MIN])


class Craig(CompactLaw):
    """Fig. 1; gains Table II: Gamma = diag(1, 1, 2, 15), Psi = I."""

    name = "craig"
    law_id = 0
    gain_name = "gamma"
    default_gains = (1.0, 1.0, 2.0, 15.0)
    adapt_first = False
    needs_acceleration = True

    def regressor(self, d, x, acc=None):
        acc = np.zeros(2) if acc is None else acc
        return regressor(self.pendulum.length, x[0:2], x[2:4], acc)
