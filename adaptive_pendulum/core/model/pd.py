"""PD controller (8) and the filtered error (6)/(16)/(43)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .signals import DTH, DTH_D, TH, TH_D


@njit(cache=True)
def pd_output(kp: np.ndarray, kd: np.ndarray, d: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """(8) u_PD = Kp (th_d - th) + Kd (dth_d - dth); also Craig's servo term in (2) and delta's training signal (34)."""
    for i in range(2):
        out[i] = kp[i] * (d[TH_D + i] - x[TH + i]) + kd[i] * (d[DTH_D + i] - x[DTH + i])


@njit(cache=True)
def filtered_error(psi: np.ndarray, d: np.ndarray, x: np.ndarray, i: int) -> float:
    """(43) E_f,i = (dth_id - dth_i) + psi_i (th_id - th_i)."""
    return (d[DTH_D + i] - x[DTH + i]) + psi[i] * (d[TH_D + i] - x[TH + i])
