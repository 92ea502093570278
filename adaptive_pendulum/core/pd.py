"""PD controller (8) and the filtered error (6)/(16)/(43)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pd_output(kp: np.ndarray, kd: np.ndarray, d: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """(8) u_PD = Kp (th_d - th) + Kd (dth_d - dth); also Craig's servo term in (2) and delta's training signal (34).

    d = [th1d, th2d, dth1d, dth2d, ddth1d, ddth2d], x = [th1, th2, dth1, dth2].
    """
    for i in range(2):
        out[i] = kp[i] * (d[i] - x[i]) + kd[i] * (d[2 + i] - x[2 + i])


@njit(cache=True)
def filtered_error(psi: np.ndarray, d: np.ndarray, x: np.ndarray, i: int) -> float:
    """(43) E_f,i = (dth_id - dth_i) + psi_i (th_id - th_i)."""
    return (d[2 + i] - x[2 + i]) + psi[i] * (d[i] - x[i])


def pd(kp, kd, d, x) -> np.ndarray:
    """(8) for one sample, as a new array."""
    out = np.empty(2)
    pd_output(np.asarray(kp, dtype=float), np.asarray(kd, dtype=float), np.asarray(d, dtype=float), np.asarray(x, dtype=float), out)
    return out
