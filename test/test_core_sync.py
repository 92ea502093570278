"""The plant's sample loop without ROS (core/sync/loop.py, #19/#21): lockstep bookkeeping, the members' window,
stalls, timeouts and holds; realtime ticks, zero-order hold, late and missed counts, overload."""

from __future__ import annotations

import numpy as np
import pytest

from adaptive_pendulum.core.model.pendulum import Pendulum
from adaptive_pendulum.core.model.plant import Plant
from adaptive_pendulum.core.sync import loop


TOPICS = ("pd/effort", "feedforward/effort")


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class IO:
    def __init__(self):
        self.states, self.accs, self.warnings, self.end = [], [], [], None

    def publish_state(self, k, x, u_prev):
        self.states.append((k, x.copy(), u_prev.copy()))

    def publish_acceleration(self, k, acc):
        self.accs.append((k, acc.copy()))

    def warn(self, text):
        self.warnings.append(text)

    def ended(self, state, reason, code):
        self.end = (state, reason, code)

    def missing_text(self, indices):
        return "; ".join(TOPICS[i] for i in indices)


def make(sync="lockstep", n=50, **settings):
    dt = 1e-3
    clock, io = Clock(), IO()
    s = loop.Settings(dt=dt, n=n, sync=sync, **settings)
    lp = loop.make(Plant(Pendulum(), dt), np.array([0.1, -0.1, 0.0, 0.0]), s, TOPICS, io,
                   names=("pd_controller", "feedforward_controller"), clock=clock)
    return lp, io, clock


def test_lockstep_sums_both_contributions_then_sends_the_next_sample_equal_to_the_plant_model():
    lp, io, clock = make(n=5)
    lp.begin()
    assert [k for k, *_ in io.states] == [0]
    lp.contribution(0, 0, (1.0, 2.0))
    assert len(io.states) == 1  # one contribution is not enough
    lp.contribution(1, 0, (0.5, -1.0))
    assert [k for k, *_ in io.states] == [0, 1]
    u = np.array([1.5, 1.0])
    expected = Plant(Pendulum(), 1e-3).step(np.array([0.1, -0.1, 0.0, 0.0]), u)
    assert np.array_equal(io.states[1][1], expected) and np.array_equal(io.states[1][2], u)
    assert io.accs[0][0] == 0
    for k in range(1, 5):
        lp.contribution(1, k, (0.0, 0.0))  # any order
        lp.contribution(0, k, (0.0, 0.0))
    assert io.end == (loop.COMPLETE, "", 0) and lp.k == 5
    assert lp.values()["completed"] == 5


def test_contributions_ahead_wait_and_old_ones_are_dropped():
    lp, io, _ = make(n=10)
    lp.begin()
    lp.contribution(0, 1, (0.0, 0.0))
    lp.contribution(1, 1, (0.0, 0.0))  # sample 1 before sample 0: kept until 0 is in
    assert len(io.states) == 1
    lp.contribution(0, 0, (0.0, 0.0))
    lp.contribution(1, 0, (0.0, 0.0))
    assert [k for k, *_ in io.states] == [0, 1, 2]
    lp.contribution(0, 0, (9.0, 9.0))  # an old one: ignored
    assert lp.pending.get(0) is None


def test_a_member_more_than_the_window_behind_holds_the_next_sample_and_the_wait_is_a_stall():
    lp, io, clock = make(n=100, window=5)
    lp.member("mcap_recorder")
    lp.begin()
    for k in range(5):
        lp.contribution(0, k, (0.0, 0.0))
        lp.contribution(1, k, (0.0, 0.0))
    # sample 5 would be 6 ahead of the recorder, which has reported nothing (-1): it waits
    assert lp.k == 5 and lp.deferred and io.states[-1][0] == 4
    clock.t += 0.4
    lp.poll()
    clock.t += 0.1
    lp.progress_of("mcap_recorder", 3)  # within the window again: sample 5 goes out
    assert not lp.deferred and io.states[-1][0] == 5
    st = lp.values()["stalls"]
    assert st["count"] == 1 and st["stalls"][0]["waiting_for"] == ["mcap_recorder"]
    assert st["stalls"][0]["wait_s"] == pytest.approx(0.5) and st["stalls"][0]["at_s"] == pytest.approx(0.005)


def test_a_member_that_never_catches_up_fails_the_run_naming_it():
    lp, io, clock = make(n=100, window=2, step_timeout=1.0)
    lp.member("mcap_recorder")
    lp.begin()
    for k in range(3):
        lp.contribution(0, k, (0.0, 0.0))
        lp.contribution(1, k, (0.0, 0.0))
    assert lp.deferred
    clock.t += 1.5
    lp.poll()
    assert io.end[0] == loop.FAILED and "mcap_recorder (recorded through sample -1)" in io.end[1]


def test_a_missing_contribution_warns_then_fails_or_is_held_and_counted():
    lp, io, clock = make(n=10, step_timeout=2.0, startup_timeout=0.1)
    lp.begin()
    lp.contribution(0, 0, (1.0, 1.0))
    clock.t += 1.5
    lp.poll()
    assert io.warnings and "feedforward/effort" in io.warnings[-1]
    assert lp.values()["stalls"]["count"] == 0 and lp.stalls.open["waiting_for"] == ["feedforward_controller"]
    clock.t += 1.0
    lp.poll()
    assert io.end[0] == loop.FAILED and "no contribution for sample 0" in io.end[1]
    assert lp.values()["stalls"]["stalls"][0]["waiting_for"] == ["feedforward_controller"]

    lp, io, clock = make(n=10, step_timeout=2.0, startup_timeout=0.1, on_timeout="hold")
    lp.begin()
    lp.contribution(0, 0, (1.0, 1.0))
    clock.t += 2.5
    lp.poll()
    assert io.end is None and lp.k == 1 and lp.values()["held"] == {"feedforward/effort": 1}
    assert np.array_equal(io.states[-1][2], [1.0, 1.0])  # the missing one held at its last value (0)


def test_divergence_ends_the_run_at_the_state_that_left_the_bound():
    lp, io, _ = make(n=10, state_bound=0.05)
    lp.begin()
    lp.contribution(0, 0, (0.0, 0.0))
    lp.contribution(1, 0, (0.0, 0.0))
    assert io.end[0] == loop.DIVERGED and lp.values()["diverged_at_s"] == pytest.approx(0.001)


def test_realtime_ticks_on_absolute_deadlines_with_the_newest_contribution_and_counts_late_and_missed():
    lp, io, clock = make("realtime", n=100, overload_fraction=0.99)
    lp.begin()
    clock.t += 0.0005
    lp.poll()
    assert lp.k == 0  # not due yet
    lp.contribution(0, 0, (1.0, 0.0))
    lp.contribution(1, 0, (0.0, 1.0))
    clock.t += 0.0006
    lp.poll()
    assert lp.k == 1 and np.array_equal(io.states[-1][2], [1.0, 1.0])
    clock.t += 0.0025  # a late wake-up: the missed ticks run at once, with the held contributions
    lp.poll()
    assert lp.k == 3
    lp.contribution(0, 1, (2.0, 0.0))  # meant for tick 2, which has passed: late
    t = lp.values()["timing"]
    assert t["late"] == {"pd/effort": 1, "feedforward/effort": 0}
    assert t["missed"]["pd/effort"] == 2 and t["ticks"] == 3


def test_realtime_overload_stops_the_run_or_is_warned_once():
    for policy in ("stop", "warn"):
        lp, io, clock = make("realtime", n=5000, overload_fraction=0.2, on_overload=policy)
        lp.begin()
        for _ in range(1100):  # no contribution ever arrives: every tick misses
            clock.t += 0.001
            lp.poll()
            if lp.finished:
                break
        v = lp.values()
        assert v["overload"]["seconds"] >= 1 and v["overload"]["worst_late_fraction"] == 1.0
        if policy == "stop":
            assert io.end[0] == loop.FAILED and "overload" in io.end[1] and lp.k < 1100
        else:
            assert io.end is None and len([w for w in io.warnings if "overload" in w]) == 1


def test_realtime_on_time_contributions_are_no_overload():
    lp, io, clock = make("realtime", n=3000)
    lp.begin()
    for _ in range(1500):
        k = lp.k
        lp.contribution(0, k, (0.0, 0.0))
        lp.contribution(1, k, (0.0, 0.0))
        clock.t += 0.001
        lp.poll()
    v = lp.values()
    assert io.end is None and v["overload"]["seconds"] == 0 and sum(v["timing"]["missed"].values()) == 0
