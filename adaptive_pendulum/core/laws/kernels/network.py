"""Kernels of the 8-weight network of Fig. 4: two adaptive linear combiners (31), shared by GAS (45) and delta (46)."""

from __future__ import annotations

from numba import njit

from ...model.signals import DDTH_D, DTH_D, TH_D


@njit(cache=True)
def network_torque(w, d, out):
    """(31) tau_i = w_i^T x_i, x_i = [ddth_id, dth1d - dth2d, th1d, th2d] (doc/paper-notes.md#2, #3)."""
    x1 = d[DTH_D] - d[DTH_D + 1]
    out[0] = w[0] * d[DDTH_D] + w[1] * x1 + w[2] * d[TH_D] + w[3] * d[TH_D + 1]
    out[1] = w[4] * d[DDTH_D + 1] + w[5] * x1 + w[6] * d[TH_D] + w[7] * d[TH_D + 1]


@njit(cache=True)
def weight_step(w, gains, g1, g2, d):
    """w_ji += gains_ji g_i x_ji: the update (45) and (46) share, each with its own gains and neuron signals g_i."""
    x1 = d[DTH_D] - d[DTH_D + 1]
    w[0] += gains[0] * g1 * d[DDTH_D]
    w[1] += gains[1] * g1 * x1
    w[2] += gains[2] * g1 * d[TH_D]
    w[3] += gains[3] * g1 * d[TH_D + 1]
    w[4] += gains[4] * g2 * d[DDTH_D + 1]
    w[5] += gains[5] * g2 * x1
    w[6] += gains[6] * g2 * d[TH_D]
    w[7] += gains[7] * g2 * d[TH_D + 1]
