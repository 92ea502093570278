"""metrics.py: settling time, report times, RMS windows and the metrics.json dict, on synthetic runs."""

import math

import numpy as np
import pytest

from adaptive_pendulum.core.analysis.metrics import compute, settling_time
from adaptive_pendulum.core.analysis.windows import report_times, rms_windows, time_key
from adaptive_pendulum.core.model.pendulum import COMPACT_LABELS, WEIGHT_LABELS, Pendulum

T = np.arange(11) * 0.5  # 0 .. 5 s


@pytest.mark.parametrize("err,expected", [
    ([0.0] * 11, 0.0),  # always inside
    ([0.5, 0.3, 0.1, 0.01, 0, 0, 0, 0, 0, 0, 0], 1.5),  # enters at t = 1.5 and stays
    ([0.5, 0.01, 0.01, 0.3, 0.01, 0, 0, 0, 0, 0, 0], 2.0),  # the first entry at 0.5 does not count: it left again
    ([0, 0, 0, 0, 0, 0, 0, 0, 0, 0.0, 0.2], None),  # outside at the end
    ([-0.5, -0.2, 0.05, -0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0),  # |err| == band is inside; sign ignored
    ([0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float("nan")], None),  # NaN (diverged) is outside
])
def test_settling_time(err, expected):
    assert settling_time(T, np.array(err), 0.05) == expected


def test_time_keys_and_report_times():
    assert time_key(4.0) == "4.0" and time_key(2 * math.pi) == "6.283" and time_key(12) == "12.0"
    assert report_times(12.0, -1.0) == [4.0, 8.0, 12.0]
    assert report_times(12.0, 5.0) == [4.0, 5.0, 8.0, 12.0]
    assert report_times(6.0, -1.0) == [4.0, 6.0]


def test_rms_windows():
    assert rms_windows(12.0, -1.0, (0.0,)) == [(10.0, 12.0)]
    w = rms_windows(12.0, 5.0, (0.0, 2 * math.pi))  # paper_non_pe
    assert [(time_key(a), time_key(b)) for a, b in w] == [("10.0", "12.0"), ("5.0", "6.283"), ("6.283", "12.0")]
    assert rms_windows(1.0, -1.0, (0.0,)) == [(0.0, 1.0)]


def synthetic(labels, n=1201, dt=0.01, pendulum=Pendulum()):  # noqa: B008 - a frozen dataclass, safe to share
    """A 12 s run whose estimates approach the truth as exp(-t) and whose tracking error is known per window."""
    t = np.arange(n) * dt
    true = pendulum.compact() if labels == COMPACT_LABELS else pendulum.weights()
    est = true[None, :] * (1 + 0.3 * np.exp(-t)[:, None])
    desired = np.zeros((n, 6))
    state = np.zeros((n, 4))
    state[:, 0] = np.where(t < 2 * math.pi, 0.001, 0.02)  # E1 = -0.001 before the switch, -0.02 after
    state[:, 1] = np.where(t < 5.0, 0.0, 0.003)
    return t, desired, state, est


def test_compute_compact():
    t, desired, state, est = synthetic(COMPACT_LABELS)
    m = compute(scenario="s", law="craig", dt=0.01, duration=12.0, labels=COMPACT_LABELS, t=t, desired=desired,
                state=state, estimates=est, pendulum=Pendulum(), learning_stop_time=5.0, starts=(0.0, 2 * math.pi))
    assert m["scenario"] == "s" and m["law"] == "craig" and m["dt"] == 0.01 and m["duration"] == 12.0
    assert "weights" not in m
    assert list(m["parameters"]) == list(COMPACT_LABELS)
    i1 = m["parameters"]["I1"]
    assert i1["true"] == 1.33 and i1["final"] == pytest.approx(1.33 * (1 + 0.3 * math.exp(-12)))
    assert list(i1["rel_error"]) == ["4.0", "5.0", "8.0", "12.0"]
    assert i1["rel_error"]["4.0"] == pytest.approx(0.3 * math.exp(-4.0), rel=1e-9)
    # 0.3 exp(-t) <= 0.02 from t = ln 15 = 2.708 s on, <= 0.05 from ln 6 = 1.792 s on (first sample at or after)
    assert i1["settle_2pct_s"] == pytest.approx(math.ceil(math.log(15) / 0.01) * 0.01)
    assert i1["settle_5pct_s"] == pytest.approx(math.ceil(math.log(6) / 0.01) * 0.01)
    rms = m["tracking_rms"]
    assert list(rms) == ["10.0-12.0", "5.0-6.283", "6.283-12.0"]
    assert rms["10.0-12.0"]["E1"] == pytest.approx(0.02) and rms["10.0-12.0"]["E2"] == pytest.approx(0.003)
    assert rms["5.0-6.283"]["E1"] == pytest.approx(0.001)  # the window ends before the switch
    assert rms["6.283-12.0"]["norm"] == pytest.approx(math.hypot(0.02, 0.003))


def test_compute_network_reports_each_mapping_and_weight():
    t, desired, state, est = synthetic(WEIGHT_LABELS)
    m = compute(scenario="s", law="delta", dt=0.01, duration=12.0, labels=WEIGHT_LABELS, t=t, desired=desired,
                state=state, estimates=est, pendulum=Pendulum())
    assert set(m["parameters"]) == {"I1", "I2", "b", "b(-w22)", "k", "k(-w41)", "k(-w32)", "k(w42-mgL)"}
    assert list(m["weights"]) == list(WEIGHT_LABELS)
    assert m["weights"]["w31"]["true"] == pytest.approx(10.81)
    assert m["weights"]["w31"]["rel_error"]["4.0"] == pytest.approx(0.3 * math.exp(-4.0), rel=1e-9)
    # k read from w31 - mgL: its relative error is 0.3 exp(-t) * 10.81 / 1
    assert m["parameters"]["k"]["rel_error"]["4.0"] == pytest.approx(0.3 * math.exp(-4.0) * 10.81, rel=1e-9)
    assert m["parameters"]["b(-w22)"]["true"] == 1.0
    assert list(m["tracking_rms"]) == ["10.0-12.0"]
