"""Neural controller with the GAS law on the compact parameter vector (44): dPi/dt = Gamma W_d^T M^-1 E_f;
output (7)."""

from __future__ import annotations

from ..model.signals import DDTH_D, DTH_D, TH_D
from . import ids
from .base import CompactLaw, compact_regressor, table_default


class GasCompact(CompactLaw):
    """Fig. 6(a); gains Table II: Gamma = diag(2, 2, 4, 20), Psi = I. Kernels: kernels/gas_compact.py."""

    name = "gas_compact"
    law_id = ids.GAS_COMPACT
    gain_name = "gamma"
    default_gains = table_default("gas_compact.gamma")  # Table II, stated once in core/params/table.py

    def regressor(self, d, x, acc=None):
        return compact_regressor(self.pendulum.length, d[TH_D:TH_D + 2], d[DTH_D:DTH_D + 2], d[DDTH_D:DDTH_D + 2])
