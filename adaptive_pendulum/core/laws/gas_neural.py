"""NN + GAS law on the 8 weights (45)/(39): dw_i/dt = (1/I_i) Gamma_i (E'_i + psi_i E_i) x_i."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..pd import filtered_error
from .base import NetworkLaw
from .context import GAINS, PSI
from .network import network_torque, weight_step


@njit(cache=True)
def control(est, c, d, x, out):
    """(31) tau_i = w_i^T x_i."""
    network_torque(est, d, out)


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(45); the kernel gains hold dt gamma_ji / I_i already (kernel_gains)."""
    weight_step(est, c[GAINS:GAINS + 8], filtered_error(c[PSI:PSI + 2], d, x, 0), filtered_error(c[PSI:PSI + 2], d, x, 1), d)


class GasNeural(NetworkLaw):
    """Fig. 6(b); gains Table II (notes 10): neuron 1 Gamma_1 = diag(1, 5, 100, 50), neuron 2 diag(1, 5, 50, 100)."""

    name = "gas_neural"
    law_id = 2
    gain_name = "gamma"
    default_gains = (1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0)

    def kernel_gains(self):
        minv = np.ones(2) if self.lump_inertia else 1.0 / np.asarray(self.pendulum.inertia, dtype=float)
        return self.dt * self.gains * np.repeat(minv, 4)
