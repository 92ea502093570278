"""pd_controller: the fixed-gain PD controller (8), u_PD = Kp E + Kd E'.

Its output is a torque contribution the plant sums (Fig. 2), Craig's servo term (2) (the feedforward node
adds M-hat - I times it inside the model), and the delta rule's training signal (34). Kp, Kd change live.
"""

from __future__ import annotations

import sys

import numpy as np
from sensor_msgs.msg import JointState

from ..core.parameters import PD
from ..core.pd import pd_output
from ..topics import PD_EFFORT
from .common import DATA_QOS, SampleController, run


class PdController(SampleController):
    node_key = PD

    def __init__(self, **kwargs):
        super().__init__("pd_controller", **kwargs)
        self.pub = self.create_publisher(JointState, PD_EFFORT, DATA_QOS)
        self.kp = np.asarray(self.param("kp"), dtype=float)
        self.kd = np.asarray(self.param("kd"), dtype=float)
        self.u = np.empty(2)

    def compute(self, k: int, d: np.ndarray, x: np.ndarray) -> None:
        if self.changed:
            self.changed.clear()
            self.kp = np.asarray(self.param("kp"), dtype=float)
            self.kd = np.asarray(self.param("kd"), dtype=float)
        pd_output(self.kp, self.kd, d, x, self.u)
        self.pub.publish(self.effort_message(k, self.u))


def main(args=None) -> int:
    return run(PdController, args)


if __name__ == "__main__":
    sys.exit(main())
