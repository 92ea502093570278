"""pendulum_plant: the simulated double pendulum (27)-(29) and the clock master of the lockstep graph.

Publishes joint_states at t_k (and the measured acceleration of sample k, notes 11), then waits until it holds
every torque contribution stamped t_k (pd/effort, feedforward/effort; matched by stamp), sums them
(u = u_PD + u_FF), holds u over one period (notes 14) and publishes sample k+1. A missing contribution is
reported by node and topic after step_timeout wall seconds; divergence (NaN, inf, state_bound) stops the run.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core.experiment import pendulum_from, sample_count
from ..core.parameters import PLANT
from ..core.plant import Plant
from ..topics import ACCELERATION, ACCELERATION_LABELS, CLOCK, DESIRED, EFFORT_TOPICS, ESTIMATES, JOINT_NAMES, JOINT_STATES, sample_of
from ..bag.cdr import clock_bytes, joint_state_packer, joint_state_reader
from .common import DATA_QOS, ParametrizedNode, row_packer, run


class PendulumPlant(ParametrizedNode):
    node_key = PLANT

    def __init__(self, **kwargs):
        super().__init__("pendulum_plant", **kwargs)
        self.dt = self.param("dt")
        self.period_ns, schedule = self.schedule()
        values = {name: self.param(name) for name in self._specs}
        self.plant = Plant(pendulum_from(values), self.dt, self.param("integrator"), self.param("rk4_substeps"))
        self.n = sample_count(self.param("duration"), self.dt)
        self.x = schedule.initial_state(self.dt)
        self.k = 0
        self.u_prev = np.zeros(2)
        self.pending: dict[int, dict[int, np.ndarray]] = {}
        self.last_effort = [np.zeros(2) for _ in EFFORT_TOPICS]
        self.misses = [0] * len(EFFORT_TOPICS)
        self.started = False
        self.finished = False
        self.linger_until: float | None = None
        self.wait_for = [n for n in self.param("wait_for_nodes") if n]
        # outgoing messages as CDR bytes, published raw
        self.state_pack = joint_state_packer(JOINT_NAMES, position=2, velocity=2, effort=2)
        self.acc_pack = row_packer(ACCELERATION_LABELS)
        self.effort_fields = [joint_state_reader() for _ in EFFORT_TOPICS]  # one per contribution stream
        self.apply_changes()

        self.state_pub = self.create_publisher(JointState, JOINT_STATES, DATA_QOS)
        self.acc_pub = self.create_publisher(Float64MultiArray, ACCELERATION, DATA_QOS)
        self.clock_pub = self.create_publisher(Clock, CLOCK, DATA_QOS)
        self.effort_subs = [self.create_subscription(JointState, topic, lambda m, i=i: self.on_effort(i, m), DATA_QOS, raw=True)
                            for i, topic in enumerate(EFFORT_TOPICS)]
        self.t_start = time.monotonic()
        self.t_last = self.t_start
        self.t_report = self.t_start
        self.get_logger().info(f"waiting for {', '.join(EFFORT_TOPICS)} publishers"
                               + (f" and {', '.join(self.wait_for)}" if self.wait_for else ""))

    def apply_changes(self) -> None:
        """Live parameters, read once per change instead of once per sample."""
        self.changed.clear()
        self.clock_every = self.param("clock_every")
        self.state_bound = self.param("state_bound")

    # --- start-up --------------------------------------------------------------------------------------
    def _not_ready(self) -> str | None:
        """Why sample 0 cannot go out yet, or None when every peer is connected."""
        desired = self.resolve_topic_name(DESIRED)
        if not self.get_publishers_info_by_topic(desired):
            return f"no publisher on {desired} (is trajectory_generator running?)"
        state_subs = {i.node_name for i in self.get_subscriptions_info_by_topic(self.state_pub.topic_name)}
        for topic, sub in zip(EFFORT_TOPICS, self.effort_subs):
            pubs = {i.node_name for i in self.get_publishers_info_by_topic(sub.topic_name)}
            if not pubs or sub.get_publisher_count() < len(pubs):
                return f"no publisher on {sub.topic_name}"
            if not pubs <= state_subs:
                return f"{', '.join(sorted(pubs - state_subs))} not subscribed to {self.state_pub.topic_name}"
        estimates = self.resolve_topic_name(ESTIMATES)
        estimate_subs = {i.node_name for i in self.get_subscriptions_info_by_topic(estimates)}
        for name in self.wait_for:  # loggers (the recorder): they need both from sample 0 on
            if name not in state_subs or name not in estimate_subs:
                return f"{name} not subscribed to {self.state_pub.topic_name} and {estimates}"
        for pub in (self.state_pub, self.acc_pub):
            if pub.get_subscription_count() < len(self.get_subscriptions_info_by_topic(pub.topic_name)):
                return f"matching subscribers of {pub.topic_name}"
        return None

    def poll(self) -> None:
        now = time.monotonic()
        if self.changed:
            self.apply_changes()
        if not self.started:
            reason = self._not_ready()
            if reason is None:
                time.sleep(0.3)  # let the data plane finish matching what discovery has shown
                self.started = True
                self.t_start = self.t_last = self.t_report = time.monotonic()
                self.get_logger().info(f"all peers connected; running {self.n} samples")
                self.publish_sample()
            elif now - self.t_start > self.param("startup_timeout"):
                self.fail(f"start-up timed out after {self.param('startup_timeout'):g} s: {reason}", 1)
            return
        if self.finished:
            return
        # sample 0 also waits for the first desired block and first calls: allow the start-up timeout there
        limit = self.param("step_timeout") if self.k > 0 else max(self.param("step_timeout"), self.param("startup_timeout"))
        if now - self.t_last > limit:
            self.on_timeout(now)
        if now - self.t_report > 2.0:
            self.report(now)

    # --- lockstep --------------------------------------------------------------------------------------
    def publish_sample(self) -> None:
        ns = self.k * self.period_ns
        x = self.x
        self.state_pub.publish(self.state_pack(ns, x[0:2], x[2:4], self.u_prev))  # the controllers wait for it: first
        if self.k % self.clock_every == 0:
            self.clock_pub.publish(clock_bytes(ns))  # off the critical path (the generator publishes blocks ahead)

    def on_effort(self, i: int, data: bytes) -> None:
        """Contributions arrive raw: stamp and efforts are read from the CDR bytes (hot path)."""
        ns, _, _, effort = self.effort_fields[i](data)
        k = sample_of(ns, self.period_ns)
        if self.finished or k < self.k:
            return
        if len(effort) != 2:
            self.fail(f"{EFFORT_TOPICS[i]} sample {k} has {len(effort)} efforts, expected 2", 1)
            return
        self.pending.setdefault(k, {})[i] = np.array(effort, dtype=float)
        self.try_advance()

    def try_advance(self) -> None:
        got = self.pending.get(self.k)
        if self.started and not self.finished and got is not None and len(got) == len(EFFORT_TOPICS):
            self.advance([got[i] for i in range(len(EFFORT_TOPICS))])

    def advance(self, efforts: list[np.ndarray]) -> None:
        """Sum the contributions of sample k (in EFFORT_TOPICS order, as the offline loop), integrate one period."""
        self.pending.pop(self.k, None)
        self.last_effort = efforts
        u = efforts[0] + efforts[1]
        acc = self.plant.acceleration(self.x, u)
        t = self.k * self.dt
        self.acc_pub.publish(self.acc_pack((t, acc[0], acc[1])))
        x_next = self.plant.step(self.x, u)
        if not np.all(np.abs(x_next) <= self.state_bound):
            self.fail(f"diverged at t = {t + self.dt:.4f} s: state {np.array2string(x_next, precision=3)} exceeds "
                      f"state_bound {self.param('state_bound'):g}", 1)
            return
        self.x, self.u_prev = x_next, u
        self.k += 1
        self.t_last = time.monotonic()
        if self.k >= self.n:
            self.finish()
            return
        self.publish_sample()
        self.try_advance()

    def on_timeout(self, now: float) -> None:
        got = self.pending.get(self.k, {})
        missing = [i for i in range(len(EFFORT_TOPICS)) if i not in got]
        who = []
        for i in missing:
            topic = self.effort_subs[i].topic_name
            nodes = sorted(f"{p.node_namespace.rstrip('/')}/{p.node_name}" for p in self.get_publishers_info_by_topic(topic))
            who.append(f"{topic} (from {', '.join(nodes) if nodes else 'no publisher: node gone'})")
        what = (f"no contribution for sample {self.k} (t = {self.k * self.dt:.4f} s) within {now - self.t_last:.1f} s "
                f"on {'; '.join(who)}")
        if self.param("on_timeout") == "hold":
            for i in missing:
                self.misses[i] += 1
            self.get_logger().warning(what + ": holding the last torque")
            self.advance([got.get(i, self.last_effort[i]) for i in range(len(EFFORT_TOPICS))])
        else:
            self.fail(what, 1)

    def report(self, now: float) -> None:
        wall = now - self.t_start
        sim = self.k * self.dt
        self.get_logger().info(f"progress t = {sim:.3f}/{(self.n - 1) * self.dt:.3f} s, {self.k / wall:.0f} samples/s, "
                               f"real-time factor {sim / wall:.3f}")
        self.t_report = now

    def finish(self) -> None:
        self.finished = True
        wall = time.monotonic() - self.t_start
        sim = (self.n - 1) * self.dt
        misses = "" if not any(self.misses) else f"; held torques: {dict(zip(EFFORT_TOPICS, self.misses))}"
        self.get_logger().info(f"run complete: {self.n} samples in {wall:.2f} s wall ({self.n / wall:.0f} samples/s, "
                               f"real-time factor {sim / wall:.3f}){misses}")

    def fail(self, what: str, code: int) -> None:
        self.get_logger().error(what)
        self.finished = True
        self.exit_code = code

    def done(self) -> bool:
        """Finished, after a short linger so that reliable writers deliver what is in flight."""
        if self.error is not None:
            self.finished = True
        if self.finished and self.linger_until is None:
            self.linger_until = time.monotonic() + 0.5
        return self.finished and time.monotonic() > self.linger_until


def main(args=None) -> int:
    return run(PendulumPlant, args)


if __name__ == "__main__":
    sys.exit(main())
