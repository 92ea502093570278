"""pd_controller: the fixed-gain PD controller (8), u_PD = Kp E + Kd E'.

Its output is a torque contribution the plant sums (Fig. 2), Craig's servo term (2) (the feedforward node adds
M-hat - I times it inside the model), and the delta rule's training signal (34). Kp, Kd are this node's (#20):
a live set applies from the sample it announces, core/sync/gains.py lead(dt) samples on, and the feedforward
applies the same gains from the same sample.
"""

from __future__ import annotations

import sys

import numpy as np
from sensor_msgs.msg import JointState

from ..graph import PD_CONTROLLER
from ..core.model.pd import pd_output
from ..core.sync import gains
from ..wire import qos, status
from ..wire.topics import PD_EFFORT
from .controller import SampleController
from .process import run_node
from .qos import profile


class PdController(SampleController):
    node_key = PD_CONTROLLER

    def setup(self) -> None:
        super().setup()
        self.pub = self.create_publisher(JointState, PD_EFFORT, profile(qos.DATA))
        self.u = np.empty(2)
        self.kp = np.asarray(self.param("kp"), dtype=float)
        self.kd = np.asarray(self.param("kd"), dtype=float)
        self.schedule = gains.Schedule()
        self.lead = gains.lead(self.dt)
        self.k = -1  # the last sample computed
        self.announce(gains.Change(0, tuple(self.kp), tuple(self.kd)))

    def warm_up(self) -> None:
        pd_output(np.zeros(2), np.zeros(2), np.zeros(6), np.zeros(4), np.empty(2))

    def announce(self, change: gains.Change) -> None:
        """Kp, Kd from sample k_from, for the feedforward too (core/sync/gains.py)."""
        self.schedule.add(change)
        self.report(status.CONFIGURATION, status.OK, f"kp {list(change.kp)}, kd {list(change.kd)} from sample "
                    f"{change.k_from}", {"sample": change.k_from, "kp": list(change.kp), "kd": list(change.kd)},
                    max(self.k, 0) * self.period_ns)

    def poll(self) -> None:
        if self.changed:  # a set: announced at once, in force `lead` samples on (both controllers, same sample)
            self.changed.clear()
            self.announce(gains.Change(max(self.k, 0) + self.lead, tuple(self.param("kp")), tuple(self.param("kd"))))
        super().poll()

    def compute(self, k: int, d: np.ndarray, x: np.ndarray) -> None:
        change = self.schedule.due(k)
        if change is not None:
            self.kp, self.kd = np.asarray(change.kp), np.asarray(change.kd)
        self.k = k
        pd_output(self.kp, self.kd, d, x, self.u)
        self.send(self.pub, self.efforts.encode(k, self.u))


def main(args=None) -> int:
    return run_node(PdController, args, prog=PD_CONTROLLER)


if __name__ == "__main__":
    sys.exit(main())
