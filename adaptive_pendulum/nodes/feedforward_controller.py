"""feedforward_controller: the adaptive feedforward of Fig. 1 (Craig) or Fig. 2 (neural network), any of four laws.

learning_law in {craig (41), gas_compact (44), gas_neural (45), delta (46)}; every gain of Table II is a
parameter and changes live. A change of learning_law takes effect at the next sample and carries the current
estimates over through the (37) mapping. Publishes its torque contribution (u = u_PD + u_FF at the plant) and the
estimates in force for each sample's output. The training signal (E, E') is formed here from the same
joint_states sample with the core's PD code, so it adds no hop to the critical path.
"""

from __future__ import annotations

import sys
from collections import deque

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..bag.cdr import multi_array_data
from ..core.experiment import law_from, pendulum_from
from ..core.laws import law_class
from ..core.parameters import FF
from ..core.trajectory import first_sample_at
from ..topics import ACCELERATION, ESTIMATES, FF_EFFORT, sample_of
from .common import DATA_QOS, SampleController, row_packer, run


class FeedforwardController(SampleController):
    node_key = FF

    def __init__(self, **kwargs):
        super().__init__("feedforward_controller", **kwargs)
        self.law = law_from(self.values(), self.pendulum())
        self.effort_pub = self.create_publisher(JointState, FF_EFFORT, DATA_QOS)
        self.estimates_pub = self.create_publisher(Float64MultiArray, ESTIMATES, DATA_QOS)
        self.create_subscription(Float64MultiArray, ACCELERATION, self.on_acceleration, DATA_QOS, raw=True)
        self.accelerations: deque[tuple[int, np.ndarray]] = deque()
        self.previous: tuple[int, np.ndarray, np.ndarray] | None = None  # Craig adapts sample k-1 at sample k
        self.learn_enabled = self.param("learning_enabled")
        self.stop_k = self._stop_sample()
        self._new_rows()
        self.get_logger().info(f"learning law {self.law.name}")

    def _new_rows(self) -> None:
        self.row = np.empty(1 + len(self.law.labels))
        self.estimates_pack = row_packer(("t",) + self.law.labels)

    def values(self) -> dict:
        return {name: self.param(name) for name in self._specs}

    def pendulum(self):
        return pendulum_from(self.values())

    def _stop_sample(self) -> int:
        t = self.param("learning_stop_time")
        return first_sample_at(t, self.dt) if t >= 0 else 1 << 62

    def learning(self, k: int) -> bool:
        return self.learn_enabled and k < self.stop_k

    def apply_changes(self) -> None:
        """Parameter sets take effect at the next sample."""
        changed, self.changed = self.changed, set()
        values = self.values()
        if "learning_law" in changed and values["learning_law"] != self.law.name:
            new = law_from(values, self.law.pendulum)
            new.take_over(self.law)
            self.get_logger().info(f"learning law {self.law.name} -> {new.name} at the next sample")
            self.law = new
            self.previous = None
            self._new_rows()
        cls = law_class(self.law.name)
        self.law.configure(gains=values[f"{cls.name}.{cls.gain_name}"], kp=values["kp"], kd=values["kd"], psi=values["psi"],
                           lump_inertia=values["lump_inertia"], inertia_min=values["craig.inertia_min"])
        self.learn_enabled = values["learning_enabled"]
        self.stop_k = self._stop_sample()

    def on_acceleration(self, data: bytes) -> None:
        """Measured accelerations arrive raw; only Craig's law uses them, the others let them go at once."""
        row = multi_array_data(data)
        k = sample_of(int(round(row[0] * 1e9)), self.period_ns)
        if self.law.needs_acceleration:
            self.accelerations.append((k, np.array(row[1:3], dtype=float)))
        self.drain()

    def _acceleration(self, k: int) -> np.ndarray | None:
        while self.accelerations and self.accelerations[0][0] < k:
            self.accelerations.popleft()
        if self.accelerations and self.accelerations[0][0] == k:
            return self.accelerations[0][1]
        return None

    def ready(self, k: int) -> bool:
        if self.changed:
            self.apply_changes()
        law = self.law
        if law.adapt_first or self.previous is None or not self.learning(self.previous[0]):
            return True
        return self._acceleration(self.previous[0]) is not None

    def compute(self, k: int, d: np.ndarray, x: np.ndarray) -> None:
        law = self.law
        if law.adapt_first:
            if self.learning(k):
                law.adapt(d, x)  # notes 13: sample k's training signal first, then sample k's output
        elif self.previous is not None and self.learning(self.previous[0]):
            kp, dp, xp = self.previous
            law.adapt(dp, xp, self._acceleration(kp))  # Craig: the acceleration sample k-1's output produced
        u = law.control(d, x)
        self.row[0] = k * self.dt
        self.row[1:] = law.estimates
        self.effort_pub.publish(self.effort_message(k, u))  # the plant waits for this one: first (measured +12 %)
        self.estimates_pub.publish(self.estimates_pack(self.row))  # off the critical path
        self.previous = (k, d, x) if not law.adapt_first else None
        self._acceleration(k)  # drop what no sample will ask for any more


def main(args=None) -> int:
    return run(FeedforwardController, args)


if __name__ == "__main__":
    sys.exit(main())
