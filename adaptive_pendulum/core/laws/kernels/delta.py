"""Kernels of the neural controller with the delta rule (46)/(35) and output (31)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.pd import pd_output
from ..context import GAINS, KD, KP
from . import robust
from .network import network_torque, weight_step


@njit(cache=True)
def control(est, c, d, x, out):
    """(31) tau_i = w_i^T x_i."""
    network_torque(est, d, out)


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(46) Delta w_i = eta_i delta_i x_i per sample (#12), delta_i = the PD output (34); eta per input (Fig. 8);
    with the robust modification of c (kernels/robust.py)."""
    delta = np.empty(2)
    pd_output(c[KP:KP + 2], c[KD:KD + 2], d, x, delta)
    f = robust.before(est, c, d, x, 8, dt)
    weight_step(est, c[GAINS:GAINS + 8], delta[0] * f, delta[1] * f, d)
    robust.after(est, c, 8)
