"""NN + GAS law with the compact parameter vector (44): dPi/dt = Gamma W_d^T M^-1 E_f; output (7)."""

from __future__ import annotations

from numba import njit

from ..pd import filtered_error
from .base import CompactLaw
from .compact import gradient_step, model_torque, regressor
from .context import MINV, PSI


@njit(cache=True)
def control(est, c, d, x, out):
    """(7) u_NN = M-hat ddth_d + D-hat dth_d + K-hat th_d."""
    model_torque(est, c, d[0], d[1], d[2], d[3], d[4], d[5], out)


@njit(cache=True)
def adapt(est, c, d, x, acc, dt):
    """(44) with W_d = W (42) at the desired signals and M^-1 (true, or 1 when lumped: notes 9)."""
    s1 = filtered_error(c[PSI:PSI + 2], d, x, 0) * c[MINV]
    s2 = filtered_error(c[PSI:PSI + 2], d, x, 1) * c[MINV + 1]
    gradient_step(est, c, dt, d[0], d[1], d[2], d[3], d[4], d[5], s1, s2)


class GasCompact(CompactLaw):
    """Fig. 6(a); gains Table II: Gamma = diag(2, 2, 4, 20), Psi = I."""

    name = "gas_compact"
    law_id = 1
    gain_name = "gamma"
    default_gains = (2.0, 2.0, 4.0, 20.0)

    def regressor(self, d, x, acc=None):
        return regressor(self.pendulum.length, d[0:2], d[2:4], d[4:6])
