"""pendulum_plant: the simulated double pendulum (27)-(29) and the clock master of the graph.

The node is I/O: core/sync/loop.py decides (lockstep: sample k+1 once every contribution stamped t_k is in, the
members' window, timeouts, stalls; realtime: ticks on absolute deadlines, zero-order hold, late and missed counts,
overload). The node publishes joint_states at t_k (and the measured acceleration of sample k,
doc/paper-notes.md#11, and /clock every clock_every samples), takes the contributions (pd/effort,
feedforward/effort) through nodes/inputs.py (only the expected node's writer, #12; with unexpected_publishers
ignore, every message by its publisher GID, nodes/integrity.py), the recorder's progress (recorder/progress) and
the peers' reports (diagnostics), and reports the run as data on diagnostics (wire/status.py): about once a second,
and at the end with how it ended and the last sample of each topic, which the bring-up and the recorder read.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core.params import build as config
from ..core.sync import loop
from ..core.sync.gate import expected_name
from ..core.sync.timing import REALTIME_MIN_DT
from ..graph import PENDULUM_PLANT
from ..wire import codecs, qos, status
from ..wire.topics import ACCELERATION, CLOCK, DESIRED, DIAGNOSTICS, EFFORT_TOPICS, ESTIMATES, JOINT_STATES, PROGRESS
from .inputs import GidInput, Input
from .managed import FINALIZED
from .params import ParametrizedNode, StartupError, status_message_type
from .process import run_node
from .qos import profile

REPORT_EVERY_S = 1.0
FAILED_FLUSH_S = 2.0


def publishers_text(node, topics: list[str]) -> str:
    """Each topic with the nodes that publish it (what a missing contribution's message names)."""
    who = []
    for topic in topics:
        infos = node.get_publishers_info_by_topic(topic)
        nodes = sorted(f"{p.node_namespace.rstrip('/')}/{p.node_name}" for p in infos)
        who.append(f"{topic} (from {', '.join(nodes) if nodes else 'no publisher: node gone'})")
    return "; ".join(who)


class PendulumPlant(ParametrizedNode):
    node_key = PENDULUM_PLANT

    def setup(self) -> None:
        values, v = self.values(), self.typed()
        self.dt = v.dt
        try:
            schedule = config.schedule_from(values)
            self.states = codecs.JointStates(self.dt)
        except ValueError as exc:
            raise StartupError(f"bad parameter: {exc}") from None
        if v.sync == "realtime" and self.dt < REALTIME_MIN_DT:
            raise StartupError(f"bad parameter: sync realtime: dt = {self.dt:g} s is shorter than the wall clock "
                               f"can be ticked at here ({REALTIME_MIN_DT:g} s at least)")
        self.period_ns = self.states.period_ns
        plant, conditions = config.plant_from(values), config.conditions_from(values)  # the offline loop's (#24)
        x0 = schedule.initial_state(self.dt)
        self.expected = tuple(expected_name(n, self.get_namespace()) for n in v.contribution_publishers)
        settings = loop.Settings(dt=self.dt, n=config.sample_count(v.duration, self.dt), sync=v.sync,
                                 step_timeout=v.step_timeout, startup_timeout=v.startup_timeout,
                                 on_timeout=v.on_timeout, state_bound=v.state_bound, window=qos.MEMBER_WINDOW,
                                 overload_fraction=v.overload_fraction, on_overload=v.on_overload)
        self.loop = loop.make(plant, x0, settings, EFFORT_TOPICS, self, conditions=conditions,
                              names=tuple(n.rsplit("/", 1)[-1] for n in self.expected))
        self.last = {JOINT_STATES: -1, ACCELERATION: -1, CLOCK: -1}  # the last sample published on each
        self.wait_for = [n for n in v.wait_for_nodes if n]
        self.accelerations = codecs.accelerations(self.dt)
        self.clock = codecs.Clock(self.dt)
        self.effort_in = [codecs.Effort(self.dt) for _ in EFFORT_TOPICS]  # one cached reader per stream
        self.apply_changes()

        self.state_pub = self.create_publisher(JointState, JOINT_STATES, profile(qos.DATA))
        self.acc_pub = self.create_publisher(Float64MultiArray, ACCELERATION, profile(qos.DATA))
        self.clock_pub = self.create_publisher(Clock, CLOCK, profile(qos.DATA))
        kind = GidInput if v.unexpected_publishers == "ignore" else Input
        self.inputs = [kind(self, JointState, topic, profile(qos.MEMBER), lambda d, i=i: self.on_effort(i, d),
                            self.expected[i], self.on_unexpected) for i, topic in enumerate(EFFORT_TOPICS)]
        self.ready: set[str] = set()  # the nodes that reported ready (status.READY)
        self.create_subscription(status_message_type(), DIAGNOSTICS, self.on_reports, profile(qos.STATUS))
        self.create_subscription(Float64MultiArray, PROGRESS, self.on_progress, profile(qos.MEMBER), raw=True)
        self.t_start = self.t_report = time.monotonic()
        self.why_waiting: str | None = ""
        self.get_logger().info(f"waiting for {', '.join(EFFORT_TOPICS)} publishers"
                               + (f" and {', '.join(self.wait_for)}" if self.wait_for else ""))

    def apply_changes(self) -> None:
        """Live parameters, read once per change instead of once per sample."""
        self.changed.clear()
        v = self.typed()
        self.clock_every = v.clock_every
        s = self.loop.s
        s.state_bound, s.step_timeout, s.on_timeout = v.state_bound, v.step_timeout, v.on_timeout
        s.on_overload, s.overload_fraction = v.on_overload, v.overload_fraction

    @property
    def finished(self) -> bool:
        return self.loop is not None and self.loop.finished

    loop = None  # the sample loop (core/sync/loop.py), made at configure

    # --- the lifecycle (nodes/managed.py) -------------------------------------------------------------------
    def start(self) -> None:
        """activate: the run starts (sample 0 once every peer is ready) or, after a pause, goes on."""
        if self.loop.paused:
            self.loop.resume()
            self.get_logger().info(f"resumed at sample {self.loop.k}")
            self.report(status.RUN, status.OK, f"resumed at sample {self.loop.k}", self.run_values())

    def pause(self) -> None:
        """deactivate: the run holds at the current sample (lockstep: the next sample is not sent; realtime: no
        tick) until activate."""
        if self.loop.running:
            self.loop.pause()
            text = f"paused at sample {self.loop.k} (t = {self.loop.k * self.dt:.4f} s): deactivated"
            self.get_logger().info(text)
            self.report(status.RUN, status.WARN, text, {**self.run_values(), "state": "paused"})

    def teardown(self) -> None:
        for inp in self.inputs:
            inp.close()
        self.loop = None

    # --- the loop's io (core/sync/loop.py LoopIO) --------------------------------------------------------
    def publish_state(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> None:
        self.report_stamp_ns = k * self.period_ns
        self.send(self.state_pub, self.states.encode(k, x, u_prev))  # the controllers wait for it: first
        self.last[JOINT_STATES] = k
        if k % self.clock_every == 0:
            self.send(self.clock_pub, self.clock.encode(k))  # off the critical path (the generator is ahead)
            self.last[CLOCK] = k

    def publish_acceleration(self, k: int, acc: np.ndarray) -> None:
        self.send(self.acc_pub, self.accelerations.encode(k, acc))
        self.last[ACCELERATION] = k

    def warn(self, text: str) -> None:
        self.get_logger().warning(text)
        self.report(status.RUN, status.WARN, text, self.run_values())

    def missing_text(self, indices: list[int]) -> str:
        return publishers_text(self, [self.inputs[i].topic for i in indices])

    def ended(self, state: str, reason: str, code: int) -> None:
        """The run is over: say how, once, as data and as a log line; then deliver what is in flight."""
        self.exit_code = code
        v = self.run_values()
        level = {status.COMPLETE: status.OK, status.STOPPED: status.WARN}.get(state, status.ERROR)
        if state == status.COMPLETE:
            held = "" if not v.get("held") else f"; held torques: {v['held']}"
            text = (f"run complete: {v['samples']} samples in {v['wall_s']:.2f} s wall ({v['samples_per_s']:.0f} "
                    f"samples/s, real-time factor {v['real_time_factor']:.3f}){held}")
            self.get_logger().info(text)
        else:
            text = f"run {state} at sample {self.loop.k} (t = {self.loop.k * self.dt:.4f} s): {reason}"
            (self.get_logger().warning if state == status.STOPPED else self.get_logger().error)(text)
        self.report(status.RUN, level, text, v)
        self.report_timing(v["timing"])
        super().request_stop(reason)  # deliver what is in flight before the writers go (finishing)
        if state == status.FAILED:  # a dead peer's readers never acknowledge: nothing new is in flight anyway
            self.flush_until = min(self.flush_until, time.monotonic() + FAILED_FLUSH_S)

    # --- inputs -------------------------------------------------------------------------------------------
    def on_effort(self, i: int, data: bytes) -> None:
        """Contributions arrive raw: stamp and efforts are read from the CDR bytes (hot path)."""
        k, effort = self.effort_in[i].decode(data)
        self.loop.contribution(i, k, effort)

    def on_unexpected(self, line: str, first: bool = True) -> None:
        if isinstance(self.inputs[0], GidInput):  # ignore mode: counted, never summed
            if first:
                self.warn(f"{line}: its messages are ignored and counted (unexpected_publishers ignore)")
            return
        self.loop.end(status.FAILED, line, 1)

    def on_progress(self, data: bytes) -> None:
        """A member's progress (the recorder: every sample of every topic recorded through sample k)."""
        node, k = codecs.Progress.decode(data, self.period_ns)
        if node in self.members:
            self.loop.progress_of(node, k)

    def on_reports(self, msg) -> None:
        for r in status.reports_of(msg):
            if r.kind == status.READY and r.values.get("run") in (None, self.run_id or r.values.get("run")):
                self.ready.add(r.node)
                if r.values.get("progress") and isinstance(self.loop, loop.Lockstep) and r.node in self.wait_for:
                    self.loop.member(r.node)

    @property
    def members(self):
        return getattr(self.loop, "progress", {})

    # --- start-up -----------------------------------------------------------------------------------------
    def not_ready(self) -> str | None:
        """Why sample 0 cannot go out yet, or None when every peer is connected: every contributor and every
        wait_for node has reported ready (its readers match the plant's writers: wire/status.py READY)."""
        desired = self.resolve_topic_name(DESIRED)
        if not self.get_publishers_info_by_topic(desired):
            return f"no publisher on {desired} (is trajectory_generator running?)"
        state_subs = {i.node_name for i in self.get_subscriptions_info_by_topic(self.state_pub.topic_name)}
        for inp in self.inputs:
            reason = inp.not_ready()
            if reason:
                return reason
            node = inp.expected.rsplit("/", 1)[-1]
            if node not in state_subs:
                return f"{node} not subscribed to {self.state_pub.topic_name}"
        for pub in (self.state_pub, self.acc_pub):
            if pub.get_subscription_count() < len(self.get_subscriptions_info_by_topic(pub.topic_name)):
                return f"matching subscribers of {pub.topic_name}"
        waiting = sorted(({n.rsplit("/", 1)[-1] for n in self.expected} | set(self.wait_for)) - self.ready)
        if waiting:
            return f"waiting for {', '.join(waiting)} to report ready (their readers to match the plant's writers)"
        return None

    def begin_run(self) -> None:
        """Sample 0: the expected writers are accepted (any other stops the run, or is ignored from the start)."""
        for inp in self.inputs:
            self.get_logger().debug(f"{inp.topic}: accepting the writer of {inp.expected}")
            for line in inp.accept():
                self.on_unexpected(line + " (in the graph at start)")
                if self.finished:
                    return
        self.get_logger().info(f"all peers connected; running {self.loop.s.n} samples")
        self.report(status.RUN, status.OK, "running", {**self.run_values(), "state": status.RUNNING}, 0)
        self.t_report = time.monotonic()
        self.loop.begin()

    def poll(self) -> None:
        for inp in self.inputs:
            inp.drain()
        if self.changed:
            self.apply_changes()
        if self.finished:
            return
        now = time.monotonic()
        if self.loop.state == status.WAITING:
            reason = self.not_ready()
            if reason != self.why_waiting:
                self.why_waiting = reason
                self.get_logger().debug(f"before sample 0: {reason or 'every peer is connected'}")
            if reason is None:
                self.begin_run()
            elif now - self.t_start > self.param("startup_timeout"):
                self.loop.end(status.FAILED, f"start-up timed out after {self.param('startup_timeout'):g} s: "
                              f"{reason}", 1)
            return
        self.loop.poll()
        if now - self.t_report > REPORT_EVERY_S and not self.finished:
            self.report_run(now)

    def next_deadline(self) -> float | None:
        return self.loop.deadline() if isinstance(self.loop, loop.Realtime) else None

    # --- reports and the end ------------------------------------------------------------------------------
    def run_values(self) -> dict:
        v = self.loop.values()
        intruders = [inp.gate for inp in self.inputs]
        v["intruders"] = {g.topics[0]: dict(g.counts[0]) for g in intruders if g.counts[0]}
        v["intruders_first_s"] = {g.topics[0]: dict(g.first_s[0]) for g in intruders if g.first_s[0]}
        if self.finished:
            done = self.loop.k
            v["last"] = {**self.last, **{t: done - 1 for t in EFFORT_TOPICS}, ESTIMATES: done - 1}
        return v

    def report_run(self, now: float) -> None:
        for inp in self.inputs:
            inp.name_unknown()
        v = self.run_values()
        self.get_logger().info(f"progress t = {v['t']:.3f}/{(v['samples'] - 1) * self.dt:.3f} s, "
                               f"{v['samples_per_s']:.0f} samples/s, real-time factor {v['real_time_factor']:.3f}")
        self.report(status.RUN, status.OK, "running", v)
        self.report_timing(v["timing"])
        self.t_report = now

    def report_timing(self, t: dict) -> None:
        self.report(status.TIMING, status.OK, *status.timing_report(t))

    def request_stop(self, reason: str) -> None:
        if self.loop is not None and not self.finished:
            self.loop.end(status.STOPPED, reason or "stopped", 0)

    def done(self) -> bool:
        """Finished (end_with_run; else it waits for its manager's next step), once every reader has acknowledged
        what the plant published (or ACK_LIMIT_S has passed)."""
        if self.error is not None and self.loop is not None and not self.finished:
            self.loop.end(status.FAILED, self.error, 1)
        return self.lc == FINALIZED or (self.finished and not self.finishing() and self.param("end_with_run"))


def main(args=None) -> int:
    return run_node(PendulumPlant, args, prog=PENDULUM_PLANT)


if __name__ == "__main__":
    sys.exit(main())
