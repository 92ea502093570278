"""feedforward_controller: the adaptive feedforward of Fig. 1 (Craig) or Fig. 2 (neural network), any of four laws.

learning_law in {craig (41), gas_compact (44), gas_neural (45), delta (46)}; every gain of Table II is a parameter
and changes live. The node only does I/O: core/feedforward.py decides the order of each sample's steps, when the
law learns and how a switch carries the estimates over (37). It publishes its torque contribution (u = u_PD + u_FF
at the plant) and the estimates in force for each sample's output, and reports each new segment (law, learning,
gains) on diagnostics. The training signal is formed from the same joint_states sample, so it adds no hop.
The monitors (core/monitors.py, computed by the stepper) go out on feedforward/excitation and
feedforward/lyapunov at their own rates.
"""

from __future__ import annotations

import sys
from collections import deque

import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core.sim import feedforward
from ..graph import FEEDFORWARD_CONTROLLER, PENDULUM_PLANT
from ..wire import codecs, qos, status
from ..wire.topics import ACCELERATION, ESTIMATES, EXCITATION, FF_EFFORT, LYAPUNOV
from .controller import SampleController
from .follow import PdGains
from .managed import UNCONFIGURED
from .process import run_node
from .qos import profile


class FeedforwardController(SampleController):
    node_key = FEEDFORWARD_CONTROLLER

    def setup(self) -> None:
        super().setup()
        self.ff = feedforward.Feedforward(self.values())
        self.effort_pub = self.create_publisher(JointState, FF_EFFORT, profile(qos.DATA))
        self.estimates_pub = self.create_publisher(Float64MultiArray, ESTIMATES, profile(qos.DATA))
        self.excitation_pub = self.create_publisher(Float64MultiArray, EXCITATION, profile(qos.DATA))
        self.lyapunov_pub = self.create_publisher(Float64MultiArray, LYAPUNOV, profile(qos.DATA))
        self.lyapunov_out = codecs.lyapunov(self.dt)
        self.accelerations_in = codecs.accelerations(self.dt)
        self.inputs.append(self.input(Float64MultiArray, ACCELERATION, self.on_acceleration, PENDULUM_PLANT))
        self.accelerations: deque[tuple[int, np.ndarray]] = deque()
        self._codec_for(self.ff.law)
        self.pd_gains = PdGains(self)
        self.last_computed = -1
        self.following = False  # setting kp, kd to pd_controller's (only this node may)
        self.get_logger().info(f"learning law {self.ff.law.name}")

    def refusal(self, p) -> str | None:
        if p.name in ("kp", "kd") and not self.following and self.lc != UNCONFIGURED:  # (unconfigured: a manager's)
            return (f"{p.name} belongs to pd_controller (ros2 param set /pd_controller {p.name} ...): the feedforward "
                    "follows it from the sample pd_controller announces")
        return super().refusal(p)

    def starting(self) -> str | None:
        return None if self.pd_gains.started else "pd_controller's kp and kd (its configuration report)"

    def follow_pd(self, k: int) -> None:
        """pd_controller's gains in force at sample k, as this node's own kp and kd (a new segment)."""
        change = self.pd_gains.schedule.due(k)
        if change is None or (list(change.kp), list(change.kd)) == (self.param("kp"), self.param("kd")):
            return
        if k > 0:
            self.get_logger().info(f"kp {list(change.kp)}, kd {list(change.kd)} from sample {k} (pd_controller's)")
        self.following = True
        try:
            self.set_parameters([Parameter("kp", Parameter.Type.DOUBLE_ARRAY, list(change.kp)),
                                 Parameter("kd", Parameter.Type.DOUBLE_ARRAY, list(change.kd))])
        finally:
            self.following = False

    def warm_up(self) -> None:
        feedforward.warm_up()

    def _codec_for(self, law) -> None:
        self.estimates_out = codecs.estimates(self.dt, law.labels)
        self.excitation_out = codecs.excitation(self.dt, law.labels)
        self.estimates_labels = law.labels

    def on_acceleration(self, data: bytes) -> None:
        """Measured accelerations arrive raw; only Craig's law uses them, the others let them go at once."""
        k, acc = self.accelerations_in.decode(data)
        if self.ff.law.needs_acceleration or self.ff.waiting_for() is not None:
            self.accelerations.append((k, np.array(acc, dtype=float)))
        self.drain()

    def _acceleration(self, k: int) -> np.ndarray | None:
        while self.accelerations and self.accelerations[0][0] < k:
            self.accelerations.popleft()
        if self.accelerations and self.accelerations[0][0] == k:
            return self.accelerations[0][1]
        return None

    def ready(self, k: int) -> bool:
        need = self.ff.waiting_for()
        return need is None or self._acceleration(need) is not None

    def compute(self, k: int, d: np.ndarray, x: np.ndarray) -> None:
        self.follow_pd(k)
        self.last_computed = k
        if self.changed:
            self.changed.clear()
            self.ff.request(self.values())
        need = self.ff.waiting_for()
        d_next = self.desired.get(k + 1) if self.ff.lead else None  # ff_lead: the blocks are published ahead
        u = self.ff.step(k, d, x, None if need is None else self._acceleration(need), d_next)
        law = self.ff.law
        if law.labels != self.estimates_labels:
            self._codec_for(law)
        self.send(self.effort_pub, self.efforts.encode(k, u))  # the plant waits for this one: first (measured +12 %)
        # the monitors every 1/rate s (core/monitors.py), before the estimates the recorder's end waits for
        if self.ff.excitation is not None:
            self.send(self.excitation_pub, self.excitation_out.encode(*self.ff.excitation))
        if self.ff.lyapunov is not None:
            self.send(self.lyapunov_pub, self.lyapunov_out.encode(*self.ff.lyapunov))
        self.send(self.estimates_pub, self.estimates_out.encode(k, law.estimates))  # off the critical path
        for seg in self.ff.unannounced():
            self._announce(seg)

    def _announce(self, seg: feedforward.Segment) -> None:
        switch = next((f"{a} -> {b}" for k, a, b in self.ff.switches if k == seg.start_k), None)
        text = (f"{'learning law ' + switch if switch else seg.law} from sample {seg.start_k}, "
                f"learning {'on' if seg.learning else 'off'}")
        if switch:
            self.get_logger().info(text)
        self.report(status.CONFIGURATION, status.OK, text,
                    {"sample": seg.start_k, "law": seg.law, "learning": seg.learning, "gains": seg.gains,
                     "labels": list(self.ff.law.labels)}, seg.start_k * self.period_ns)


def main(args=None) -> int:
    return run_node(FeedforwardController, args, prog=FEEDFORWARD_CONTROLLER)


if __name__ == "__main__":
    sys.exit(main())
