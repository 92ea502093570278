"""What a live viewer plots that the topics do not carry: the estimates against their true values, the relative
errors, and the tracking error, one sample at a time (the live view computes them for the samples it forwards).

The true values are the plant's (Table I): Pi = [I1, I2, b, k] (40) for the compact laws, the weights (37) for the
8-weight laws, whose estimates are also mapped back to [I1, I2, b, k] (the least-squares inverse of (37), as
metrics.json does), so one plot of the physical parameters serves every law. The tracking error is
E = theta_d - theta of (8), with theta_d from the run's trajectory schedule at the sample's time.
Values that do not exist (a relative error of a zero true value) are None, never NaN.
"""

from __future__ import annotations

import math

import numpy as np

from .metrics import as_compact
from ..model.pendulum import COMPACT_LABELS, WEIGHT_LABELS, Pendulum
from ..model.trajectory import Schedule, desired_samples


def _number(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _relative(est: float, true: float) -> float | None:
    return _number((est - true) / true) if true != 0.0 else None


class Monitor:
    """The derived series of one run: its pendulum (the true values), trajectory schedule and control period."""

    def __init__(self, pendulum: Pendulum, schedule: Schedule, dt: float):
        self.pendulum, self.schedule, self.dt = pendulum, schedule, float(dt)
        self.true = {COMPACT_LABELS: pendulum.compact(), WEIGHT_LABELS: pendulum.weights()}
        self._tables = schedule.tables(self.dt)
        self._desired = np.empty((1, 6))

    def parameters(self, labels, row) -> dict | None:
        """One row of feedforward/estimates ([t, estimates...], labelled "t,I1,I2,b,k" or "t,w11,...,w42"):
        {"t", "estimate", "true", "rel_error"} by label, and "physical" {"estimate", "true", "rel_error"} for
        [I1, I2, b, k]; None for a layout that is neither."""
        labels = tuple(labels[1:]) if labels and labels[0] == "t" else tuple(labels)
        if labels not in self.true or len(row) != len(labels) + 1:
            return None
        est = np.asarray(row[1:], dtype=float)
        true = self.true[labels]
        physical = est if labels == COMPACT_LABELS else as_compact(labels, est[None, :], self.pendulum)[0]
        compact = self.true[COMPACT_LABELS]
        return {
            "t": _number(row[0]),
            "estimate": {n: _number(v) for n, v in zip(labels, est)},
            "true": {n: float(v) for n, v in zip(labels, true)},
            "rel_error": {n: _relative(e, v) for n, e, v in zip(labels, est, true)},
            "physical": {
                "estimate": {n: _number(v) for n, v in zip(COMPACT_LABELS, physical)},
                "true": {n: float(v) for n, v in zip(COMPACT_LABELS, compact)},
                "rel_error": {n: _relative(e, v) for n, e, v in zip(COMPACT_LABELS, physical, compact)},
            },
        }

    def tracking(self, t: float, position) -> dict | None:
        """(8) E = theta_d - theta at the sample of time t (a joint_states message): {"t", "E1", "E2", "norm",
        "desired": [th1d, th2d], "actual": [th1, th2]}; None where t is not a sample time of the run."""
        k = int(round(t / self.dt))
        if k < 0 or abs(k * self.dt - t) > 1e-3 * self.dt or len(position) < 2:
            return None
        desired_samples(k, self.dt, *self._tables, self._desired)
        d = self._desired[0]
        e = [float(d[i] - position[i]) for i in range(2)]
        return {"t": _number(t), "E1": _number(e[0]), "E2": _number(e[1]), "norm": _number(math.hypot(*e)),
                "desired": [float(d[0]), float(d[1])], "actual": [float(position[0]), float(position[1])]}
