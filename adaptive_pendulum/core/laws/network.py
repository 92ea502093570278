"""The 8-weight network of Fig. 4: two adaptive linear combiners (31) shared by GAS (45) and the delta rule (46)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def network_torque(w, d, out):
    """(31) tau_i = w_i^T x_i, x_i = [ddth_id, dth1d - dth2d, th1d, th2d] (notes 2, 3), for both neurons."""
    common = w[1] * (d[2] - d[3]) + w[2] * d[0] + w[3] * d[1]
    out[0] = w[0] * d[4] + common
    common = w[5] * (d[2] - d[3]) + w[6] * d[0] + w[7] * d[1]
    out[1] = w[4] * d[5] + common


@njit(cache=True)
def weight_step(w, rate, sig1, sig2, d):
    """w_ji += rate_ji * sig_i * x_ji: the update both (45) and (46) take, with their own rates and signals."""
    x1 = d[2] - d[3]
    w[0] += rate[0] * sig1 * d[4]
    w[1] += rate[1] * sig1 * x1
    w[2] += rate[2] * sig1 * d[0]
    w[3] += rate[3] * sig1 * d[1]
    w[4] += rate[4] * sig2 * d[5]
    w[5] += rate[5] * sig2 * x1
    w[6] += rate[6] * sig2 * d[0]
    w[7] += rate[7] * sig2 * d[1]


def regressor(d) -> np.ndarray:
    """(38) W_d (2 x 8), block-diagonal: row i holds x_i^T in neuron i's four columns (notes 4)."""
    w = np.zeros((2, 8))
    x1 = d[2] - d[3]
    w[0, 0:4] = (d[4], x1, d[0], d[1])
    w[1, 4:8] = (d[5], x1, d[0], d[1])
    return w
