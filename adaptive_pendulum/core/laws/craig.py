"""Craig's adaptive computed-torque controller (2) with adaptation law (41), W of (42) from measured signals
(Fig. 1)."""

from __future__ import annotations

import numpy as np

from ..model.signals import DTH, TH
from . import ids
from .base import CompactLaw, compact_regressor, table_default


class Craig(CompactLaw):
    """Fig. 5; gains Table II: Gamma = diag(1, 1, 2, 15), Psi = I. Kernels: kernels/craig.py."""

    name = "craig"
    law_id = ids.CRAIG
    gain_name = "gamma"
    default_gains = table_default("craig.gamma")  # Table II, stated once in core/params/table.py
    adapt_first = False
    needs_acceleration = True

    def regressor(self, d, x, acc=None):
        acc = np.zeros(2) if acc is None else acc
        return compact_regressor(self.pendulum.length, x[TH:TH + 2], x[DTH:DTH + 2], acc)
