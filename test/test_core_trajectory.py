"""Desired trajectories (47)/(48), Fig. 8's pair and the segment schedule (notes 16)."""

import math

import numpy as np
import pytest

from adaptive_pendulum.core.trajectory import Schedule, first_sample_at

TWO_PI = 2 * math.pi


def closed_form(name, t):
    """th_d, dth_d, ddth_d written out from the paper."""
    if name == "paper_pe":  # (47), (48)
        q = [2 * np.sin(4 * t) - np.sin(8 * t), 1 + np.cos(4 * t) - np.cos(8 * t)]
        dq = [8 * np.cos(4 * t) - 8 * np.cos(8 * t), -4 * np.sin(4 * t) + 8 * np.sin(8 * t)]
        ddq = [-32 * np.sin(4 * t) + 64 * np.sin(8 * t), -16 * np.cos(4 * t) + 64 * np.cos(8 * t)]
    else:  # Fig. 8: 1 - cos 2t, sin 2t
        q = [1 - np.cos(2 * t), np.sin(2 * t)]
        dq = [2 * np.sin(2 * t), 2 * np.cos(2 * t)]
        ddq = [4 * np.cos(2 * t), -4 * np.sin(2 * t)]
    return np.column_stack(q + dq + ddq)


@pytest.mark.parametrize("name", ["paper_pe", "non_pe"])
def test_segment_matches_the_paper(name):
    dt = 1e-3
    d = Schedule((name,), (0.0,)).samples(0, 3000, dt)
    assert np.allclose(d, closed_form(name, np.arange(3000) * dt), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["paper_pe", "non_pe"])
def test_derivatives_against_finite_differences(name):
    h = 1e-5
    d = Schedule((name,), (0.0,)).samples(0, 200001, h)  # 0 .. 2 s
    fd1 = (d[2:, 0:2] - d[:-2, 0:2]) / (2 * h)
    fd2 = (d[2:, 2:4] - d[:-2, 2:4]) / (2 * h)
    assert np.max(np.abs(fd1 - d[1:-1, 2:4])) < 1e-6
    assert np.max(np.abs(fd2 - d[1:-1, 4:6])) < 1e-5


def test_fig8_switch_in_a_schedule():
    dt = 1e-4
    sched = Schedule(("non_pe", "paper_pe"), (0.0, TWO_PI))
    k_switch = first_sample_at(TWO_PI, dt)
    assert k_switch == 62832 and (k_switch - 1) * dt < TWO_PI <= k_switch * dt
    k0 = k_switch - 2000
    d = sched.samples(k0, 4000, dt)
    t = (k0 + np.arange(4000)) * dt
    before, after = slice(0, 2000), slice(2000, 4000)
    assert np.allclose(d[before], closed_form("non_pe", t[before]), rtol=0, atol=1e-12)
    # each segment runs on the absolute clock: (47)/(48) have period pi/2, so this is their restart at 2 pi
    assert np.allclose(d[after], closed_form("paper_pe", t[after]), rtol=0, atol=1e-12)
    assert np.allclose(d[after], closed_form("paper_pe", t[after] - TWO_PI), rtol=0, atol=1e-9)
    # the switch is abrupt: th2d jumps from sin(4 pi) = 0 to 1 + cos 0 - cos 0 = 1
    assert d[2000, 1] - d[1999, 1] == pytest.approx(1.0, abs=1e-2)
    # derivatives stay consistent within each segment, on both sides of the switch
    for seg in (slice(0, 1999), slice(2000, 3999)):
        x = d[seg]
        fd = (x[2:, 0:4] - x[:-2, 0:4]) / (2 * dt)
        assert np.max(np.abs(fd - x[1:-1, 2:6])) < 2e-3


def test_samples_are_offset_invariant():
    sched = Schedule(("non_pe", "paper_pe"), (0.0, 1.0))
    whole = sched.samples(0, 2000, 1e-3)
    assert np.array_equal(sched.samples(900, 200, 1e-3), whole[900:1100])


def test_initial_state_is_desired_angles_zero_velocity():
    assert np.allclose(Schedule().initial_state(1e-4), [0.0, 1.0, 0.0, 0.0])
    assert np.allclose(Schedule(("non_pe",), (0.0,)).initial_state(1e-4), [0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("types,starts,word", [
    ((), (), "empty"), (("paper_pe",), (0.0, 1.0), "starts"), (("circle",), (0.0,), "circle"),
    (("paper_pe", "non_pe"), (0.5, 1.0), "0.0"), (("paper_pe", "non_pe"), (0.0, 0.0), "increasing"),
])
def test_bad_schedule_is_named(types, starts, word):
    with pytest.raises(ValueError, match=word):
        Schedule(types, starts)
