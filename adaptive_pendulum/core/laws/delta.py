"""Neural controller with the delta rule (46)/(35): Delta w_i = eta_i (Kd_i E'_i + Kp_i E_i) x_i per sample;
output (31)."""

from __future__ import annotations

from . import ids
from .base import NetworkLaw, table_default


class Delta(NetworkLaw):
    """Fig. 7; Table II: eta_1 = eta_2 = 0.1 on every input, a per-sample step at dt = 0.1 ms
    (doc/paper-notes.md#12). Kernels: kernels/delta.py."""

    name = "delta"
    law_id = ids.DELTA
    gain_name = "eta"
    default_gains = table_default("delta.eta")  # Table II, stated once in core/params/table.py
