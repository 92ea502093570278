"""NN + delta rule (46)/(35): Delta w_i = eta_ji (Kd_i E'_i + Kp_i E_i) x_i per sample (notes 12)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..pd import pd_output
from .base import NetworkLaw
from .context import GAINS, KD, KP
from .network import network_torque, weight_step


@njit(cache=True)
def control(est, c, d, x, out):
    """(31) tau_i = w_i^T x_i."""
    network_torque(est, d, out)


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(46) with the PD output (34) as training signal delta_i; eta per input and neuron (Fig. 8)."""
    delta = np.empty(2)
    pd_output(c[KP:KP + 2], c[KD:KD + 2], d, x, delta)
    weight_step(est, c[GAINS:GAINS + 8], delta[0], delta[1], d)


class Delta(NetworkLaw):
    """Fig. 7; Table II: eta_1 = eta_2 = 0.1 on every input (a per-sample step at dt = 0.1 ms)."""

    name = "delta"
    law_id = 3
    gain_name = "eta"
    default_gains = (0.1,) * 8
