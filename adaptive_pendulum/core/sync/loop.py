"""The plant's sample loop (#19, #21): which contributions a sample waits for, the zero-order hold (#14), late and
missed counts, timeouts, the members' window, stalls and overload. Plain data and decisions, no ROS.

nodes/pendulum_plant.py wires topics and timers to it: `contribution(i, k, effort)` for every accepted torque
contribution (topic i of `topics`), `progress_of(member, k)` for every progress report of a member (the
recorder), `poll()` between spins; the loop calls its `io` to publish and to end, and reads the wall time from
`clock` (time.monotonic; a test gives its own).

Each period goes through the plant's real conditions (core/model/conditions.py `PlantConditions`, issue 24), the
offline loop's `advance`: joint_states carries the measured state y_k (sensor noise) and the applied torque
(saturation), joint_accelerations the acceleration Craig's law gets (true or filtered); the state bound is on the
true state. With every condition off (the default) that is the plant of (27)-(29), bit for bit.

lockstep: sample k+1 goes out once every contribution stamped t_k is in (u = their sum, held over [t_k, t_{k+1})).
A member (a node the run waits for that reports its progress, the recorder) may fall at most `window` samples
behind: further on, the next sample waits for it. Any wait longer than STALL_S is a stall: when, how long, for
whom. A contribution missing for `step_timeout` ends the run (or, on_timeout hold, the last torque is held).
realtime: tick k+1 at t_start + (k+1) dt of wall time integrates the newest contribution of each controller (on
time: the one computed from x_k). Late and missed contributions are counted; when more than overload_fraction of
the contributions of one second came late or not at all, the run is overloaded: said once, recorded, and
(on_overload stop) ended as failed instead of passing for a result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ..model.conditions import Conditions, PlantConditions
from .timing import Timing

#: The run's states; the last four end it.
WAITING, RUNNING = "waiting", "running"
COMPLETE, STOPPED, DIVERGED, FAILED = "complete", "stopped", "diverged", "failed"
FINAL = (COMPLETE, STOPPED, DIVERGED, FAILED)
WARN_AFTER_S = 1.0  # a wait this long is warned about, once a second
STALL_S = 0.25  # a wait this long is a stall (metrics.json events.stalls)
MAX_STALLS = 100  # stalls listed one by one; the rest only counted
OVERLOAD_WINDOW_S = 1.0


class LoopIO(Protocol):
    def publish_state(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> None: ...
    def publish_acceleration(self, k: int, acc: np.ndarray) -> None: ...
    def warn(self, text: str) -> None: ...
    def ended(self, state: str, reason: str, code: int) -> None: ...
    def missing_text(self, indices: list[int]) -> str: ...


@dataclass
class Settings:
    dt: float
    n: int  # samples in the run
    sync: str = "lockstep"
    step_timeout: float = 10.0
    startup_timeout: float = 60.0
    on_timeout: str = "stop"  # | hold
    state_bound: float = 1000.0
    window: int = 500  # samples a member may fall behind
    overload_fraction: float = 0.2
    on_overload: str = "stop"  # | warn


@dataclass
class Stalls:
    """Every wait of the loop longer than STALL_S: {"at_s", "wait_s", "waiting_for"} (node or topic names)."""

    items: list = field(default_factory=list)
    count: int = 0
    total_s: float = 0.0
    open: dict | None = None

    def waiting(self, t_s: float, since: float, now: float, who: list[str]) -> None:
        if now - since < STALL_S:
            return
        if self.open is None:
            self.open = {"at_s": round(t_s, 9), "since": since, "waiting_for": []}
        self.open["waiting_for"] = sorted(set(self.open["waiting_for"]) | set(who))

    def resumed(self, now: float) -> None:
        if self.open is None:
            return
        wait = now - self.open.pop("since")
        self.count += 1
        self.total_s += wait
        if len(self.items) < MAX_STALLS:
            self.items.append({**self.open, "wait_s": round(wait, 3)})
        self.open = None

    def summary(self) -> dict:
        return {"count": self.count, "total_s": round(self.total_s, 3), "stalls": list(self.items)}


class Loop:
    """What both sync modes share: the state x_k, integrating one period, the end, the run's values."""

    def __init__(self, plant, x0: np.ndarray, settings: Settings, topics: tuple[str, ...], io: LoopIO,
                 names: tuple[str, ...] | None = None, clock: Callable[[], float] = time.monotonic,
                 conditions: Conditions | None = None):
        self.plant, self.s, self.topics, self.io, self.clock = plant, settings, topics, io, clock
        self.names = names or topics  # who publishes each topic (for the messages)
        self.x = np.array(x0, dtype=float)  # the true state x_k
        self.sampler = PlantConditions(conditions or Conditions(), plant)
        self.y = self.sampler.start(self.x)  # the measured y_k, published (the kernel compiled before sample 0)
        self.k = 0
        self.u_prev = np.zeros(2)
        self.state, self.reason, self.exit_code = WAITING, "", 0
        self.timing = Timing(settings.sync, topics)
        self.stalls = Stalls()
        self.t_start = self.t_last = 0.0
        self.diverged_at: float | None = None
        self.last_effort = [np.zeros(2) for _ in topics]
        self.paused_at: float | None = None  # wall time of a pause (a deactivated plant, #25), None while running
        self.pauses: list[dict] = []  # {"at_s", "wall_s"} of every pause, once resumed

    @property
    def paused(self) -> bool:
        return self.paused_at is not None

    def pause(self) -> None:
        """Hold the run at the current sample (lockstep: the next sample is not sent; realtime: no tick)."""
        if self.running and not self.paused:
            self.paused_at = self.clock()

    def resume(self) -> None:
        """Go on from where the pause held the run; its time counts as no wait (no timeout, no stall)."""
        if not self.paused:
            return
        now = self.clock()
        self.pauses.append({"at_s": round(self.k * self.s.dt, 9), "wall_s": round(now - self.paused_at, 3)})
        self.paused_at = None
        self.t_last = now
        self.resumed(now)

    def resumed(self, now: float) -> None:
        """What a sync mode does when a pause ends."""

    @property
    def finished(self) -> bool:
        return self.state in FINAL

    @property
    def running(self) -> bool:
        return self.state == RUNNING

    def begin(self) -> None:
        self.state = RUNNING
        self.t_start = self.t_last = self.clock()
        self.publish_sample()

    def publish_sample(self) -> None:
        self.timing.sent(self.k)
        if self.k % 1000 == 0:
            self.timing.forget_before(self.k - 1000)
        self.io.publish_state(self.k, self.y, self.u_prev)

    def integrate(self, efforts: list[np.ndarray]) -> bool:
        """Sum the contributions (in topic order, as the offline loop), hold u (after the saturation) over
        [t_k, t_{k+1}), publish the acceleration of sample k; x_{k+1} and its measurement y_{k+1}. False when the run
        ended here (diverged, complete)."""
        u = efforts[0] + efforts[1]
        sample = self.sampler.step(self.k, self.x, u)
        self.io.publish_acceleration(self.k, sample.acceleration)
        x_next = sample.state
        if not np.all(np.abs(x_next) <= self.s.state_bound):
            self.k += 1  # sample k is complete; k + 1 is the state that left the bound
            t = self.k * self.s.dt
            self.diverged_at = t
            self.end(DIVERGED, f"diverged at t = {t:.4f} s: state {np.array2string(x_next, precision=3)} exceeds "
                     f"state_bound {self.s.state_bound:g}", 1)
            return False
        self.x, self.y, self.u_prev = x_next, sample.measured, sample.applied
        self.k += 1
        self.t_last = self.clock()
        if self.k >= self.s.n:
            self.end(COMPLETE, "", 0)
            return False
        return True

    def end(self, state: str, reason: str, code: int) -> None:
        """The run is over: once."""
        if self.finished:
            return
        self.stalls.resumed(self.clock())
        self.state, self.reason, self.exit_code = state, reason, code
        self.io.ended(state, reason, code)

    def contribution_shape(self, i: int, k: int, effort) -> bool:
        if len(effort) != 2:
            self.end(FAILED, f"{self.topics[i]} sample {k} has {len(effort)} efforts, expected 2", 1)
            return False
        return True

    def values(self) -> dict:
        """The run as the plant reports it (diagnostics, run_stats, metrics.json's timing)."""
        wall = max(self.clock() - self.t_start, 1e-9) if self.state != WAITING else 0.0
        done = self.k  # samples whose contributions were summed: 0 .. k-1
        v = {"state": self.state, "sample": self.k, "t": round(self.k * self.s.dt, 9), "samples": self.s.n,
             "completed": done, "dt": self.s.dt, "wall_s": round(wall, 3),
             "samples_per_s": round(done / wall, 1) if wall else 0.0,
             "real_time_factor": round(done * self.s.dt / wall, 4) if wall else 0.0,
             "timing": self.timing.summary(), "stalls": self.stalls.summary(), "pauses": list(self.pauses),
             "paused": self.paused}
        if self.finished:
            v["reason"] = self.reason
        if self.diverged_at is not None:
            v["diverged_at_s"] = self.diverged_at
        return v


class Lockstep(Loop):
    """Sample k+1 once sample k's contributions are in and every member is within the window."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.pending: dict[int, dict[int, np.ndarray]] = {}
        self.progress: dict[str, int] = {}  # member -> the last sample it reported
        self.deferred = False  # sample k is due but waits for a member
        self.held = [0] * len(self.topics)
        self.held_first: list[float | None] = [None] * len(self.topics)
        self.t_warned = 0.0

    def member(self, name: str) -> None:
        """A node whose progress the run waits for (its first report may come later)."""
        self.progress.setdefault(name, -1)

    def behind(self) -> list[str]:
        return [m for m, j in self.progress.items() if self.k - j > self.s.window]

    def contribution(self, i: int, k: int, effort) -> None:
        if self.finished or k < self.k or not self.contribution_shape(i, k, effort):
            return
        self.timing.arrived(i, k, late=False)
        self.pending.setdefault(k, {})[i] = np.array(effort, dtype=float)
        self.try_advance()

    def progress_of(self, name: str, k: int) -> None:
        if k > self.progress.get(name, -1):
            self.progress[name] = k
        self.send_deferred()

    def send_deferred(self) -> None:
        """The sample held for a member or a pause, once neither holds it any more."""
        if self.deferred and not self.behind() and self.running and not self.paused:
            self.deferred = False
            self.stalls.resumed(self.clock())
            self.t_last = self.clock()
            self.publish_sample()
            self.try_advance()

    def resumed(self, now: float) -> None:
        self.send_deferred()

    def try_advance(self) -> None:
        while self.running and not self.deferred:
            got = self.pending.get(self.k)
            if got is None or len(got) < len(self.topics):
                return
            self.advance([got[i] for i in range(len(self.topics))])

    def advance(self, efforts: list[np.ndarray]) -> None:
        self.pending.pop(self.k, None)
        self.last_effort = efforts
        self.timing.step()
        self.stalls.resumed(self.clock())
        if not self.integrate(efforts):
            return
        if self.behind() or self.paused:
            self.deferred = True
            return
        self.publish_sample()

    def missing(self) -> list[int]:
        got = self.pending.get(self.k, {})
        return [i for i in range(len(self.topics)) if i not in got]

    def poll(self) -> None:
        if not self.running or self.paused:
            return
        now = self.clock()
        waited = now - self.t_last
        if self.deferred:
            late = self.behind()
            who = [f"{m} (recorded through sample {self.progress[m]})" for m in late]
            self.stalls.waiting(self.k * self.s.dt, self.t_last, now, late)
            if waited > self.s.step_timeout:
                self.end(FAILED, f"sample {self.k} waited {waited:.1f} s for {', '.join(who)}: more than "
                         f"{self.s.window} samples behind", 1)
            elif waited > WARN_AFTER_S and now - self.t_warned > WARN_AFTER_S:
                self.t_warned = now
                self.io.warn(f"sample {self.k} waits {waited:.1f} s for {', '.join(who)}")
            return
        missing = self.missing()
        self.stalls.waiting(self.k * self.s.dt, self.t_last, now, [self.names[i] for i in missing])
        # sample 0 also waits for the first desired block and first calls: allow the start-up timeout there
        limit = self.s.step_timeout if self.k > 0 else max(self.s.step_timeout, self.s.startup_timeout)
        if waited > limit:
            self.on_timeout(waited, missing)
        elif waited > WARN_AFTER_S and now - self.t_warned > WARN_AFTER_S:
            self.t_warned = now
            self.io.warn(f"waiting {waited:.1f} s for sample {self.k} on {self.io.missing_text(missing)}")

    def on_timeout(self, waited: float, missing: list[int]) -> None:
        what = (f"no contribution for sample {self.k} (t = {self.k * self.s.dt:.4f} s) within {waited:.1f} s "
                f"on {self.io.missing_text(missing)}")
        if self.s.on_timeout != "hold":
            self.end(FAILED, what, 1)
            return
        got = self.pending.get(self.k, {})
        for i in missing:
            self.held[i] += 1
            if self.held_first[i] is None:
                self.held_first[i] = self.k * self.s.dt
        self.io.warn(what + ": holding the last torque")
        self.advance([got.get(i, self.last_effort[i]) for i in range(len(self.topics))])
        self.try_advance()

    def values(self) -> dict:
        v = super().values()
        v["held"] = {t: n for t, n in zip(self.topics, self.held) if n}
        v["held_first_s"] = {t: h for t, h in zip(self.topics, self.held_first) if h is not None}
        return v


class Realtime(Loop):
    """Ticks on absolute wall-clock deadlines; never waits for a contribution (zero-order hold of the newest)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.newest = [(-1, np.zeros(2)) for _ in self.topics]  # (sample, effort) held per controller
        self.arrived_at = [0.0] * len(self.topics)
        self.next_tick: float | None = None
        self.window_start: float | None = None
        self.window_counts = (0, 0, 0)  # ticks, late, missed at the window's start
        self.overloads: list[dict] = []

    def begin(self) -> None:
        now = self.clock()
        self.arrived_at = [now] * len(self.topics)
        self.next_tick = now + self.s.dt
        self.window_start = now
        super().begin()

    def contribution(self, i: int, k: int, effort) -> None:
        """Sample k's contribution is meant for tick k + 1: late if that tick has passed."""
        if self.finished:
            if k >= self.k - 1:  # the last tick's contribution, after the last tick
                self.timing.arrived(i, k, late=True)
            return
        if not self.contribution_shape(i, k, effort):
            return
        self.arrived_at[i] = self.clock()
        self.timing.arrived(i, k, late=k < self.k)
        if k > self.newest[i][0]:
            self.newest[i] = (k, np.array(effort, dtype=float))

    def deadline(self) -> float | None:
        return self.next_tick if self.running and not self.paused else None

    def resumed(self, now: float) -> None:
        """The ticks go on from now: a pause is no late tick and no silent controller."""
        self.next_tick = now + self.s.dt
        self.arrived_at = [now] * len(self.topics)
        self.window_start = now
        t = self.timing
        self.window_counts = (t.ticks, sum(t.late), sum(t.missed))

    def poll(self) -> None:
        """Every tick that is due (a late wake-up runs the ones it missed at once: absolute deadlines)."""
        if self.paused:
            return
        now = self.clock()
        while self.running and self.next_tick is not None and now >= self.next_tick:
            self.tick(self.next_tick, now)
            now = self.clock()
        if not self.running:
            return
        limit = max(self.s.step_timeout, self.s.startup_timeout) if self.k == 0 else self.s.step_timeout
        silent = [i for i, t in enumerate(self.arrived_at) if now - t > limit]
        if silent:
            self.end(FAILED, f"no contribution on {', '.join(self.topics[i] for i in silent)} for {limit:g} s "
                     f"(sync realtime)", 1)

    def tick(self, planned: float, now: float) -> None:
        """Tick k+1: integrate [t_k, t_{k+1}) with the newest contributions, publish x_{k+1}."""
        ages = [self.k - kc if kc >= 0 else self.k + 1 for kc, _ in self.newest]
        self.timing.tick(planned, now, ages)
        self.next_tick = planned + self.s.dt
        if self.integrate([u for _, u in self.newest]):
            self.publish_sample()
            self.check_overload(planned)

    def check_overload(self, planned: float) -> None:
        """Once a second of ticks: the fraction of contributions that came late or not at all."""
        if planned - self.window_start < OVERLOAD_WINDOW_S:
            return
        t = self.timing
        ticks, late, missed = t.ticks, sum(t.late), sum(t.missed)
        t0, l0, m0 = self.window_counts
        self.window_counts, self.window_start = (ticks, late, missed), planned
        n = (ticks - t0) * len(self.topics)
        frac = max(late - l0, missed - m0) / n if n else 0.0
        if frac <= self.s.overload_fraction:
            return
        at = round(self.k * self.s.dt, 9)
        self.overloads.append({"at_s": at, "late_fraction": round(frac, 3)})
        text = (f"overload at t = {at:.3f} s: {100 * frac:.0f} % of the contributions of the last second came late "
                f"or not at all (threshold {100 * self.s.overload_fraction:.0f} %): this machine does not run the "
                f"graph at dt = {self.s.dt:g} s in real time (CPU busy? realtime_priority off or refused?)")
        if self.s.on_overload == "stop":
            self.end(FAILED, text, 1)
        elif len(self.overloads) == 1:
            self.io.warn(text + "; going on (on_overload warn)")

    def values(self) -> dict:
        v = super().values()
        v["overload"] = {"seconds": len(self.overloads), "first": self.overloads[0] if self.overloads else None,
                         "worst_late_fraction": max((o["late_fraction"] for o in self.overloads), default=None)}
        return v


def make(plant, x0: np.ndarray, settings: Settings, topics: tuple[str, ...], io: LoopIO, **kwargs) -> Loop:
    """The loop of the settings' sync mode."""
    return (Realtime if settings.sync == "realtime" else Lockstep)(plant, x0, settings, topics, io, **kwargs)
