"""The learning laws' numba kernels, and one dispatch on the law id so the offline loop and the nodes run the same code.

Every law has two kernels with one signature: adapt(est, c, d, x, acc, dt) updates the estimates in place with
one sample's training signal, control(est, c, d, x, out) writes the law's torque contribution. `c` is the packed
context (context.py), `d` and `x` the desired sample and measured state (core/signals.py), `acc` the measured
acceleration (Craig's W (42) only). Every adapt kernel applies the robust modification packed in `c` (robust.py;
none: the paper's law).

(numba's cache checks only the caching function's own file: a change in a callee module leaves a cached caller
stale, so a change to any law kernel must come with a change here, as this note did for robust.py.)
"""

from __future__ import annotations

from numba import njit

from ..ids import CRAIG, GAS_COMPACT, GAS_NEURAL
from . import craig, delta, gas_compact, gas_neural


@njit(cache=True)
def adapt(law_id, est, c, d, x, acc, dt):
    if law_id == CRAIG:
        craig.adapt(est, c, d, x, acc, dt)
    elif law_id == GAS_COMPACT:
        gas_compact.adapt(est, c, d, x, acc, dt)
    elif law_id == GAS_NEURAL:
        gas_neural.adapt(est, c, d, x, acc, dt)
    else:
        delta.adapt(est, c, d, x, acc, dt)


@njit(cache=True)
def control(law_id, est, c, d, x, out):
    if law_id == CRAIG:
        craig.control(est, c, d, x, out)
    elif law_id == GAS_COMPACT:
        gas_compact.control(est, c, d, x, out)
    elif law_id == GAS_NEURAL:
        gas_neural.control(est, c, d, x, out)
    else:
        delta.control(est, c, d, x, out)
