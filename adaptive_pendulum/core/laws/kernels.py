"""Dispatch on law_id to each law's numba kernels, so the offline loop and the nodes run the same code."""

from __future__ import annotations

from numba import njit

from . import craig, delta, gas_compact, gas_neural


@njit(cache=True)
def adapt(law_id, est, c, d, x, acc, dt):
    if law_id == 0:
        craig.adapt(est, c, d, x, acc, dt)
    elif law_id == 1:
        gas_compact.adapt(est, c, d, x, acc, dt)
    elif law_id == 2:
        gas_neural.adapt(est, c, d, x, acc, dt)
    else:
        delta.adapt(est, c, d, x, acc, dt)


@njit(cache=True)
def control(law_id, est, c, d, x, out):
    if law_id == 0:
        craig.control(est, c, d, x, out)
    elif law_id == 1:
        gas_compact.control(est, c, d, x, out)
    elif law_id == 2:
        gas_neural.control(est, c, d, x, out)
    else:
        delta.control(est, c, d, x, out)
