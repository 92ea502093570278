"""core/monitor.py: what the live view derives for a sample (true values, relative errors, tracking error)."""

import math

import pytest

from adaptive_pendulum.core.analysis.live_series import Monitor
from adaptive_pendulum.core.model.pendulum import COMPACT_LABELS, WEIGHT_LABELS, Pendulum
from adaptive_pendulum.core.model.trajectory import Schedule

PENDULUM = Pendulum(inertia=(1.5, 1.2), damping=0.7, stiffness=2.0)


def test_compact_estimates_against_the_plants_true_values():
    m = Monitor(PENDULUM, Schedule(), 1e-3)
    doc = m.parameters(("t",) + COMPACT_LABELS, [0.25, 1.65, 1.2, 0.0, 1.0])
    assert doc["t"] == 0.25 and doc["true"] == {"I1": 1.5, "I2": 1.2, "b": 0.7, "k": 2.0}
    assert doc["rel_error"] == pytest.approx({"I1": 0.1, "I2": 0.0, "b": -1.0, "k": -0.5})
    assert doc["physical"]["rel_error"] == pytest.approx(doc["rel_error"])


def test_weights_are_compared_to_37_and_mapped_back_to_the_physical_parameters():
    m = Monitor(PENDULUM, Schedule(), 1e-3)
    true_w = PENDULUM.weights()
    doc = m.parameters(("t",) + WEIGHT_LABELS, [1.0, *true_w])
    assert list(doc["true"].values()) == pytest.approx(list(true_w))
    assert all(e is None or abs(e) < 1e-12 for e in doc["rel_error"].values())  # None where a true weight is 0
    assert list(doc["physical"]["estimate"].values()) == pytest.approx(list(PENDULUM.compact()))
    assert m.parameters(("t", "a", "b"), [0.0, 1.0, 2.0]) is None  # a layout that is neither


def test_tracking_error_is_desired_minus_measured_and_json_safe():
    sched = Schedule(("paper_pe", "non_pe"), (0.0, 1.0))
    m = Monitor(PENDULUM, sched, 1e-3)
    d = sched.samples(1500, 1, 1e-3)[0]
    doc = m.tracking(1.5, [d[0] - 0.01, d[1] + 0.02])
    assert (doc["E1"], doc["E2"]) == pytest.approx((0.01, -0.02)) and doc["norm"] == pytest.approx(math.hypot(.01, .02))
    assert m.tracking(1.5004, [0.0, 0.0]) is None  # not a sample time
    assert m.tracking(0.0, [float("nan"), 0.0])["E1"] is None  # never NaN in JSON
