"""pendulum_plant: the simulated double pendulum (27)-(29) and the clock master of the graph.

sync lockstep (default): publishes joint_states at t_k (and the measured acceleration of sample k,
doc/paper-notes.md#11), waits until it holds every torque contribution stamped t_k (pd/effort, feedforward/effort;
matched by stamp), sums them (u = u_PD + u_FF), holds u over one period (#14) and publishes sample k+1. A
contribution missing for a second is warned about, by topic; after step_timeout wall seconds the run stops (or, with
on_timeout hold, the last torque is held and counted).

sync realtime: ticks every dt of wall time on absolute deadlines (no drift). Tick k+1 integrates [t_k, t_{k+1}) with
the newest contribution of each controller that has arrived (zero-order hold; on time it is the one computed from
x_k, and the numbers equal lockstep), then publishes x_{k+1}. It never waits; a contribution that arrives after its
tick is late, a tick that finds it absent applies an older one and counts a miss (nodes/timing.py).

Integrity (#12, nodes/integrity.py): a contribution counts only when its publisher GID is that of the expected node's
writer seen at start (contribution_publishers); another publisher (or a second instance of the expected node) stops
the run with one line naming it, or, with unexpected_publishers ignore, its messages are dropped and counted.

Divergence (NaN, inf, state_bound) stops the run. The run's state and timing are reported as data on diagnostics
(wire/status.py): about once a second, and at the end with how it ended and the last sample of each topic, which
the bring-up and the recorder read.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.event_handler import SubscriptionEventCallbacks
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core.params import build as config
from ..graph import PENDULUM_PLANT
from ..wire import codecs, qos, status
from ..wire.topics import ACCELERATION, CLOCK, DESIRED, DIAGNOSTICS, EFFORT_TOPICS, ESTIMATES, JOINT_STATES
from .integrity import Bell, Gate, Taker, expected_name, graph_publishers, wait_taken
from .process import run_node
from .params import ParametrizedNode, StartupError, status_message_type
from ..core.sync.timing import REALTIME_MIN_DT, Timing

WARN_AFTER_S = 1.0  # a contribution missing this long is warned about (once a second)
REPORT_EVERY_S = 1.0
FAILED_FLUSH_S = 2.0
NAME_WAIT_S = 1.0  # stop on an unexpected publisher: how long the graph may take to name it
UNKNOWN = "_NODE_NAME_UNKNOWN_"  # the graph's name of an endpoint whose node it has not yet learnt


class PendulumPlant(ParametrizedNode):
    node_key = PENDULUM_PLANT

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.dt = self.param("dt")
        values = self.values()
        try:
            schedule = config.schedule_from(values)
            self.states = codecs.JointStates(self.dt)
        except ValueError as exc:
            raise StartupError(f"bad parameter: {exc}") from None
        self.period_ns = self.states.period_ns
        self.plant = config.plant_from(values)
        self.n = config.sample_count(self.param("duration"), self.dt)
        self.x = schedule.initial_state(self.dt)
        self.plant.step(self.x, np.zeros(2)), self.plant.acceleration(self.x, np.zeros(2))  # compile before sample 0
        self.k = 0
        self.u_prev = np.zeros(2)
        self.pending: dict[int, dict[int, np.ndarray]] = {}
        self.last_effort = [np.zeros(2) for _ in EFFORT_TOPICS]
        self.held = [0] * len(EFFORT_TOPICS)
        self.held_first: list[float | None] = [None] * len(EFFORT_TOPICS)
        self.last = {JOINT_STATES: -1, ACCELERATION: -1, CLOCK: -1}  # the last sample published on each
        self.started = False
        self.state = "waiting"
        self.reason = ""
        self.wait_for = [n for n in self.param("wait_for_nodes") if n]
        self.accelerations = codecs.accelerations(self.dt)
        self.clock = codecs.Clock(self.dt)
        self.effort_in = [codecs.Effort(self.dt) for _ in EFFORT_TOPICS]  # one cached reader per stream
        self.sync = self.param("sync")
        if self.sync == "realtime" and self.dt < REALTIME_MIN_DT:
            raise StartupError(f"bad parameter: sync realtime: dt = {self.dt:g} s is shorter than the wall clock "
                               f"can be ticked at here ({REALTIME_MIN_DT:g} s at least)")
        self.timing = Timing(self.sync, EFFORT_TOPICS)
        self.newest = [(-1, np.zeros(2)) for _ in EFFORT_TOPICS]  # realtime: (sample, effort) held per controller
        self.arrived_at = [0.0] * len(EFFORT_TOPICS)
        self.next_tick: float | None = None
        self.apply_changes()

        self.state_pub = self.create_publisher(JointState, JOINT_STATES, qos.profile(qos.DATA))
        self.acc_pub = self.create_publisher(Float64MultiArray, ACCELERATION, qos.profile(qos.DATA))
        self.clock_pub = self.create_publisher(Clock, CLOCK, qos.profile(qos.DATA))
        # each contribution is taken with its publisher GID from a subscription no executor spins (nodes/integrity.py);
        # the spun one on the same topic only rings the bell
        self.effort_subs = [self.create_subscription(JointState, topic, lambda _m, i=i: self.on_bell(i),
                                                     qos.profile(qos.DATA), raw=True)
                            for i, topic in enumerate(EFFORT_TOPICS)]
        self.taken_subs = []
        for topic in EFFORT_TOPICS:
            sub = self.create_subscription(JointState, topic, lambda _m: None, qos.profile(qos.DATA), raw=True,
                                           event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
            self._subscriptions.remove(sub)  # the executor must not take its messages
            self.taken_subs.append(sub)
        self.takers = [Taker(sub) for sub in self.taken_subs]
        # lockstep waits a moment for a copy behind its ring; realtime never waits (the spin's drain before each
        # tick takes it)
        self.bells = [Bell(t.take, (lambda t=t: wait_taken(t)) if self.sync == "lockstep" else None)
                      for t in self.takers]
        self.gate = Gate(EFFORT_TOPICS, tuple(expected_name(n, self.get_namespace())
                                              for n in self.param("contribution_publishers")))
        self.ready: set[str] = set()  # the nodes that reported ready (status.READY)
        self.create_subscription(status_message_type(), DIAGNOSTICS, self.on_reports, qos.profile(qos.STATUS))
        self.t_start = self.t_last = self.t_report = self.t_warned = time.monotonic()
        self.get_logger().info(f"waiting for {', '.join(EFFORT_TOPICS)} publishers"
                               + (f" and {', '.join(self.wait_for)}" if self.wait_for else ""))

    def apply_changes(self) -> None:
        """Live parameters, read once per change instead of once per sample."""
        self.changed.clear()
        self.clock_every = self.param("clock_every")
        self.ignore_unexpected = self.param("unexpected_publishers") == "ignore"
        self.state_bound = self.param("state_bound")

    @property
    def finished(self) -> bool:
        return self.state in status.FINAL

    # --- start-up --------------------------------------------------------------------------------------
    def on_reports(self, msg) -> None:
        for r in status.reports_of(msg):
            if r.kind == status.READY:
                self.ready.add(r.node)

    def _not_ready(self) -> str | None:
        """Why sample 0 cannot go out yet, or None when every peer is connected: every contributor and every
        wait_for node has reported ready (its readers match the plant's writers: wire/status.py READY)."""
        desired = self.resolve_topic_name(DESIRED)
        if not self.get_publishers_info_by_topic(desired):
            return f"no publisher on {desired} (is trajectory_generator running?)"
        state_subs = {i.node_name for i in self.get_subscriptions_info_by_topic(self.state_pub.topic_name)}
        for i, sub in enumerate(self.effort_subs):
            writers = graph_publishers(self, sub.topic_name)
            expected = self.gate.expected[i]
            if not any(n == expected for _, n in writers):
                return f"no publisher on {sub.topic_name} from {expected}"
            if any(UNKNOWN in n for _, n in writers):  # the gate classifies writers by node: wait for the names
                return f"waiting for the graph to name every publisher on {sub.topic_name}"
            if min(sub.get_publisher_count(), self.taken_subs[i].get_publisher_count()) < len(writers):
                return f"no publisher on {sub.topic_name}"
            node = expected.rsplit("/", 1)[-1]
            if node not in state_subs:
                return f"{node} not subscribed to {self.state_pub.topic_name}"
        for pub in (self.state_pub, self.acc_pub):
            if pub.get_subscription_count() < len(self.get_subscriptions_info_by_topic(pub.topic_name)):
                return f"matching subscribers of {pub.topic_name}"
        contributors = {n.rsplit("/", 1)[-1] for n in self.gate.expected}
        waiting = sorted((contributors | set(self.wait_for)) - self.ready)
        if waiting:
            return f"waiting for {', '.join(waiting)} to report ready (their readers to match the plant's writers)"
        return None

    def poll(self) -> None:
        now = time.monotonic()
        self.drain()
        if self.changed:
            self.apply_changes()
        if self.finished:
            return
        if not self.started:
            reason = self._not_ready()
            if reason is None and not self.check_start():
                return
            if reason is None:
                self.started = True
                self.state = status.RUNNING
                self.t_start = self.t_last = self.t_report = self.t_warned = time.monotonic()
                self.arrived_at = [self.t_start] * len(EFFORT_TOPICS)
                if self.sync == "realtime":
                    self.next_tick = self.t_start + self.dt
                self.get_logger().info(f"all peers connected; running {self.n} samples")
                self.report(status.RUN, status.OK, "running", self.run_values(), 0)
                self.publish_sample()
            elif now - self.t_start > self.param("startup_timeout"):
                self.end(status.FAILED, f"start-up timed out after {self.param('startup_timeout'):g} s: {reason}", 1)
            return
        if self.sync == "realtime":
            self.poll_realtime(now)
            return
        # sample 0 also waits for the first desired block and first calls: allow the start-up timeout there
        limit = (self.param("step_timeout") if self.k > 0
                 else max(self.param("step_timeout"), self.param("startup_timeout")))
        waited = now - self.t_last
        if waited > limit:
            self.on_timeout(waited)
        elif waited > WARN_AFTER_S and now - self.t_warned > WARN_AFTER_S:
            self.t_warned = now
            self.get_logger().warning(f"waiting {waited:.1f} s for sample {self.k} on {self.missing_text()}")
        if now - self.t_report > REPORT_EVERY_S:
            self.report_run(now)

    # --- realtime --------------------------------------------------------------------------------------
    def next_deadline(self) -> float | None:
        return self.next_tick if self.started and not self.finished else None

    def poll_realtime(self, now: float) -> None:
        """Every tick that is due (a late wake-up runs the ones it missed at once: absolute deadlines)."""
        while not self.finished and self.next_tick is not None and now >= self.next_tick:
            self.tick(self.next_tick, now)
            now = time.monotonic()
        limit = max(self.param("step_timeout"), self.param("startup_timeout")) if self.k == 0 else self.param(
            "step_timeout")
        silent = [i for i, t in enumerate(self.arrived_at) if now - t > limit]
        if silent and not self.finished:
            names = ", ".join(self.effort_subs[i].topic_name for i in silent)
            self.end(status.FAILED, f"no contribution on {names} for {limit:g} s (sync realtime)", 1)
        elif now - self.t_report > REPORT_EVERY_S and not self.finished:
            self.report_run(now)

    def tick(self, planned: float, now: float) -> None:
        """Tick k+1: integrate [t_k, t_{k+1}) with the newest contributions (zero-order hold), publish x_{k+1}."""
        ages = [self.k - kc if kc >= 0 else self.k + 1 for kc, _ in self.newest]
        self.timing.tick(planned, now, ages)
        self.integrate([u for _, u in self.newest])
        self.next_tick = planned + self.dt

    # --- lockstep --------------------------------------------------------------------------------------
    def publish_sample(self) -> None:
        ns = self.k * self.period_ns
        self.report_stamp_ns = ns
        self.send(self.state_pub, self.states.encode(self.k, self.x, self.u_prev))  # the controllers wait for it: first
        self.timing.sent(self.k)
        if self.k % 1000 == 0:
            self.timing.forget_before(self.k - 1000)
        self.last[JOINT_STATES] = self.k
        if self.k % self.clock_every == 0:
            self.send(self.clock_pub, self.clock.encode(self.k))  # off the critical path (the generator is ahead)
            self.last[CLOCK] = self.k

    # --- integrity (#12) ---------------------------------------------------------------------------------
    def check_start(self) -> bool:
        """Before sample 0: the expected node's writer on each contribution topic is the one accepted; any other
        publisher the graph shows stops the run (False) or is ignored from the start."""
        for i, sub in enumerate(self.effort_subs):
            for name in self.gate.start(i, graph_publishers(self, sub.topic_name)):
                if not self.unexpected(i, name, first_message=False):
                    return False
        return True

    def on_bell(self, i: int) -> None:
        """A contribution arrived on topic i: take what is waiting, each message with its publisher GID."""
        for got in self.bells[i].ring():
            self.on_taken(i, *got)

    def drain(self) -> None:
        """What the bells missed (a writer matched with the taking subscription first): once per spin."""
        for i, bell in enumerate(self.bells):
            for got in bell.drain():
                self.on_taken(i, *got)

    def on_taken(self, i: int, data: bytes, gid: bytes) -> None:
        """The gate (hot path: a set lookup): an accepted writer's message goes on; any other is named and stops the
        run, or is dropped and counted."""
        name = self.gate.known(i, gid)
        if name is None:
            self.on_effort(i, data)
            return
        if self.finished:
            return
        if not name:  # never seen: look it up in the graph (discovery may lag behind the data)
            name = self.gate.learn(i, gid, self.graph_name(i, gid, wait=0.0 if self.ignore_unexpected else NAME_WAIT_S))
        self.unexpected(i, name)

    def graph_name(self, i: int, gid: bytes, wait: float) -> str | None:
        """The fully qualified node of the writer with this GID on topic i, waiting up to `wait` s for the graph."""
        deadline = time.monotonic() + wait
        while True:
            name = next((n for g, n in graph_publishers(self, self.effort_subs[i].topic_name)
                         if g == gid and UNKNOWN not in n), None)
            if name is not None or time.monotonic() >= deadline:
                return name
            time.sleep(0.01)

    def unexpected(self, i: int, name: str, first_message: bool = True) -> bool:
        """Another publisher on contribution topic i: stop (False), or count the message and go on (True)."""
        line = self.gate.line(i, name)
        first = self.gate.count(i, name, round(self.k * self.dt, 9), add=first_message)  # not summed, either way
        if not self.ignore_unexpected:
            self.end(status.FAILED, line, 1)
            return False
        if first:
            self.warn_unexpected(line if first_message else line + " (in the graph at start)")
        return True

    def name_unknown(self) -> None:
        """Ignore mode: writers counted before the graph knew their node get their node's name when it does."""
        for i in range(len(EFFORT_TOPICS)):
            for gid, name in list(self.gate.names[i].items()):
                if name.startswith("unknown publisher"):
                    found = self.graph_name(i, gid, 0.0)
                    if found is not None:
                        self.gate.rename(i, gid, found)

    def warn_unexpected(self, line: str) -> None:
        text = f"{line}: its messages are ignored and counted (unexpected_publishers ignore)"
        self.get_logger().warning(text)
        self.report(status.RUN, status.WARN, text, self.run_values())

    def on_effort(self, i: int, data: bytes) -> None:
        """Contributions arrive raw: stamp and efforts are read from the CDR bytes (hot path)."""
        k, effort = self.effort_in[i].decode(data)
        if self.finished:
            if self.sync == "realtime" and k >= self.k - 1:  # the last tick's contribution, after the last tick
                self.timing.arrived(i, k, late=True)
            return
        if len(effort) != 2:
            self.end(status.FAILED, f"{EFFORT_TOPICS[i]} sample {k} has {len(effort)} efforts, expected 2", 1)
            return
        self.arrived_at[i] = time.monotonic()
        if self.sync == "realtime":  # meant for tick k + 1: late if that tick has passed
            self.timing.arrived(i, k, late=k < self.k)
            if k > self.newest[i][0]:
                self.newest[i] = (k, np.array(effort, dtype=float))
            return
        if k < self.k:
            return
        self.timing.arrived(i, k, late=False)
        self.pending.setdefault(k, {})[i] = np.array(effort, dtype=float)
        self.try_advance()

    def try_advance(self) -> None:
        got = self.pending.get(self.k)
        if self.started and not self.finished and got is not None and len(got) == len(EFFORT_TOPICS):
            self.advance([got[i] for i in range(len(EFFORT_TOPICS))])

    def advance(self, efforts: list[np.ndarray]) -> None:
        """Lockstep: sample k's contributions are in; integrate one period and go on."""
        self.pending.pop(self.k, None)
        self.last_effort = efforts
        self.timing.step()
        self.integrate(efforts)
        if self.sync == "lockstep" and not self.finished:
            self.try_advance()

    def integrate(self, efforts: list[np.ndarray]) -> None:
        """Sum the contributions (in EFFORT_TOPICS order, as the offline loop), hold u over [t_k, t_{k+1}), publish
        the acceleration of sample k and the state of sample k+1."""
        u = efforts[0] + efforts[1]
        acc = self.plant.acceleration(self.x, u)
        self.send(self.acc_pub, self.accelerations.encode(self.k, acc))
        self.last[ACCELERATION] = self.k
        x_next = self.plant.step(self.x, u)
        if not np.all(np.abs(x_next) <= self.state_bound):
            t = (self.k + 1) * self.dt
            self.k += 1  # sample k is complete; k + 1 is the state that left the bound
            self.end(status.DIVERGED, f"diverged at t = {t:.4f} s: state {np.array2string(x_next, precision=3)} "
                     f"exceeds state_bound {self.state_bound:g}", 1, diverged_at=t)
            return
        self.x, self.u_prev = x_next, u
        self.k += 1
        self.t_last = time.monotonic()
        if self.k >= self.n:
            self.end(status.COMPLETE, "", 0)
            return
        self.publish_sample()

    def missing(self) -> list[int]:
        got = self.pending.get(self.k, {})
        return [i for i in range(len(EFFORT_TOPICS)) if i not in got]

    def missing_text(self) -> str:
        who = []
        for i in self.missing():
            topic = self.effort_subs[i].topic_name
            nodes = sorted(f"{p.node_namespace.rstrip('/')}/{p.node_name}"
                           for p in self.get_publishers_info_by_topic(topic))
            who.append(f"{topic} (from {', '.join(nodes) if nodes else 'no publisher: node gone'})")
        return "; ".join(who)

    def on_timeout(self, waited: float) -> None:
        what = (f"no contribution for sample {self.k} (t = {self.k * self.dt:.4f} s) within {waited:.1f} s "
                f"on {self.missing_text()}")
        if self.param("on_timeout") == "hold":
            got = self.pending.get(self.k, {})
            for i in self.missing():
                self.held[i] += 1
                if self.held_first[i] is None:
                    self.held_first[i] = self.k * self.dt
                    self.report(status.RUN, status.WARN, what + ": holding the last torque", self.run_values())
            self.get_logger().warning(what + ": holding the last torque")
            self.advance([got.get(i, self.last_effort[i]) for i in range(len(EFFORT_TOPICS))])
        else:
            self.end(status.FAILED, what, 1)

    # --- reports and the end ---------------------------------------------------------------------------
    def run_values(self) -> dict:
        wall = max(time.monotonic() - self.t_start, 1e-9)
        done = self.k  # samples whose contributions were summed: 0 .. k-1
        values = {"state": self.state, "sample": self.k, "t": round(self.k * self.dt, 9), "samples": self.n,
                  "completed": done, "dt": self.dt, "wall_s": round(wall, 3),
                  "samples_per_s": round(done / wall, 1), "real_time_factor": round(done * self.dt / wall, 4),
                  "held": {t: n for t, n in zip(EFFORT_TOPICS, self.held) if n},
                  "held_first_s": {t: v for t, v in zip(EFFORT_TOPICS, self.held_first) if v is not None},
                  "intruders": self.gate.summary(), "intruders_first_s": self.gate.first_summary(),
                  "timing": self.timing.summary()}
        if self.finished:
            values["reason"] = self.reason
            values["last"] = {**self.last, **{t: done - 1 for t in EFFORT_TOPICS}, ESTIMATES: done - 1}
        return values

    def report_run(self, now: float) -> None:
        self.name_unknown()
        v = self.run_values()
        self.get_logger().info(f"progress t = {v['t']:.3f}/{(self.n - 1) * self.dt:.3f} s, {v['samples_per_s']:.0f} "
                               f"samples/s, real-time factor {v['real_time_factor']:.3f}")
        self.report(status.RUN, status.OK, "running", v)
        self.report_timing(v["timing"])
        self.t_report = now

    def report_timing(self, t: dict) -> None:
        """The timing summary as flat key-values, for the ROS tools that read diagnostics (rqt_robot_monitor)."""
        flat = {"sync": t["sync"], "ticks": t["ticks"]}
        for key in ("late", "missed"):
            flat.update({f"{key} {topic}": n for topic, n in t[key].items()})
        for key in ("latency_s", "jitter_s"):
            flat.update({f"{key[:-2]} {q} (s)": v for q, v in (t.get(key) or {}).items()})
        lat = t["latency_s"]["p99"]
        self.report(status.TIMING, status.OK, f"{t['sync']}: {t['ticks']} ticks" +
                    (f", loop latency p99 {lat * 1e3:.3f} ms" if lat is not None else ""), flat)

    def end(self, state: str, reason: str, code: int, diverged_at: float | None = None) -> None:
        """The run is over: say how, once, as data and as a log line; then deliver what is in flight."""
        if self.finished:
            return
        self.state, self.reason, self.exit_code = state, reason, code
        self.name_unknown()
        v = self.run_values()
        if diverged_at is not None:
            v["diverged_at_s"] = diverged_at
        level = {status.COMPLETE: status.OK, status.STOPPED: status.WARN}.get(state, status.ERROR)
        if state == status.COMPLETE:
            held = "" if not any(self.held) else f"; held torques: {v['held']}"
            text = (f"run complete: {self.n} samples in {v['wall_s']:.2f} s wall ({v['samples_per_s']:.0f} samples/s, "
                    f"real-time factor {v['real_time_factor']:.3f}){held}")
            self.get_logger().info(text)
        else:
            text = f"run {state} at sample {self.k} (t = {self.k * self.dt:.4f} s): {reason}"
            (self.get_logger().warning if state == status.STOPPED else self.get_logger().error)(text)
        self.report(status.RUN, level, text, v)
        self.report_timing(v["timing"])
        super().request_stop(reason)  # deliver what is in flight before the writers go (finishing)
        if state == status.FAILED:  # a dead peer's readers never acknowledge: nothing new is in flight anyway
            self.flush_until = min(self.flush_until, time.monotonic() + FAILED_FLUSH_S)

    def request_stop(self, reason: str) -> None:
        if not self.finished:
            self.end(status.STOPPED, reason or "stopped", 0)

    def destroy_node(self) -> None:
        for taker, sub in zip(self.takers, self.taken_subs):
            sub.destroy()
            taker.close()
        self.takers, self.taken_subs = [], []
        super().destroy_node()

    def done(self) -> bool:
        """Finished, once every reader has acknowledged what the plant published (or ACK_LIMIT_S has passed)."""
        if self.error is not None and not self.finished:
            self.end(status.FAILED, self.error, 1)
        return self.finished and not self.finishing()


def main(args=None) -> int:
    return run_node(PendulumPlant, args, prog=PENDULUM_PLANT)


if __name__ == "__main__":
    sys.exit(main())
