"""pd_controller: the fixed-gain PD controller (8), u_PD = Kp E + Kd E'.

Its output is a torque contribution the plant sums (Fig. 2), Craig's servo term (2) (the feedforward node adds
M-hat - I times it inside the model), and the delta rule's training signal (34). Kp, Kd change live.
"""

from __future__ import annotations

import sys

import numpy as np
from sensor_msgs.msg import JointState

from ..graph import PD_CONTROLLER
from ..core.model.pd import pd_output
from ..wire import qos, status
from ..wire.topics import PD_EFFORT
from .controller import SampleController
from .process import run_node
from .qos import profile


class PdController(SampleController):
    node_key = PD_CONTROLLER

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.pub = self.create_publisher(JointState, PD_EFFORT, profile(qos.DATA))
        self.u = np.empty(2)
        self.configure(0)

    def warm_up(self) -> None:
        pd_output(np.zeros(2), np.zeros(2), np.zeros(6), np.zeros(4), np.empty(2))

    def configure(self, k: int) -> None:
        self.changed.clear()
        self.kp = np.asarray(self.param("kp"), dtype=float)
        self.kd = np.asarray(self.param("kd"), dtype=float)
        self.report(status.CONFIGURATION, status.OK, f"kp {self.kp.tolist()}, kd {self.kd.tolist()} from sample {k}",
                    {"sample": k, "kp": self.kp.tolist(), "kd": self.kd.tolist()}, k * self.period_ns)

    def compute(self, k: int, d: np.ndarray, x: np.ndarray) -> None:
        if self.changed:
            self.configure(k)
        pd_output(self.kp, self.kd, d, x, self.u)
        self.send(self.pub, self.efforts.encode(k, self.u))


def main(args=None) -> int:
    return run_node(PdController, args, prog=PD_CONTROLLER)


if __name__ == "__main__":
    sys.exit(main())
