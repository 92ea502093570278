"""Neural controller with the GAS law on the compact parameter vector (44): dPi/dt = Gamma W_d^T M^-1 E_f;
output (7)."""

from __future__ import annotations

from ..model.signals import DDTH_D, DTH_D, TH_D
from . import ids
from .base import CompactLaw, compact_regressor


class GasCompact(CompactLaw):
    """Fig. 6(a); gains Table II: Gamma = diag(2, 2, 4, 20), Psi = I. Kernels: kernels/gas_compact.py."""

    name = "gas_compact"
    law_id = ids.GAS_COMPACT
    gain_name = "gamma"
    default_gains = (2.0, 2.0, 4.0, 20.0)

    def regressor(self, d, x, acc=None):
        return compact_regressor(self.pendulum.length, d[TH_D:TH_D + 2], d[DTH_D:DTH_D + 2], d[DDTH_D:DDTH_D + 2])
