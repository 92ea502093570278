"""Neural controller with the GAS law on the 8 weights (45)/(39): dw_i/dt = (1/I_i) Gamma_i E_f,i x_i; output (31)."""

from __future__ import annotations

from . import ids
from .base import NetworkLaw, table_default


class GasNeural(NetworkLaw):
    """Fig. 6(b); Table II (doc/paper-notes.md#10): Gamma_1 = diag(1, 5, 100, 50), Gamma_2 = diag(1, 5, 50, 100).
    Kernels: kernels/gas_neural.py."""

    name = "gas_neural"
    law_id = ids.GAS_NEURAL
    gain_name = "gamma"
    default_gains = table_default("gas_neural.gamma")  # Table II, stated once in core/params/table.py
