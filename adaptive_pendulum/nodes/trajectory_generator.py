"""trajectory_generator: publishes the desired th_d, dth_d, ddth_d of both joints ahead of the plant, in blocks.

The trajectory is a known function of time, so its samples go out ahead (block_size samples per message,
lookahead_blocks ahead of the plant's clock) instead of adding a hop to every sample's critical path.
"""

from __future__ import annotations

import sys

import numpy as np
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from ..core.experiment import sample_count
from ..core.parameters import TRAJ
from ..topics import CLOCK, DESIRED, DESIRED_LABELS
from .common import DATA_QOS, ParametrizedNode, desired_qos, rows_message, run


class TrajectoryGenerator(ParametrizedNode):
    node_key = TRAJ

    def __init__(self, **kwargs):
        super().__init__("trajectory_generator", **kwargs)
        self.dt = self.param("dt")
        self.period_ns, self.trajectory = self.schedule()
        self.n = sample_count(self.param("duration"), self.dt)
        self.block = self.param("block_size")
        self.lookahead = self.param("lookahead_blocks")
        self.next_k = 0
        self.pub = self.create_publisher(Float64MultiArray, DESIRED, desired_qos(self.lookahead))
        self.create_subscription(Clock, CLOCK, self.on_clock, DATA_QOS)
        self.publish_until(0)
        self.get_logger().info(f"{self.n} samples of {'+'.join(self.trajectory.types)} at dt {self.dt:g} s, "
                               f"{self.block} per block")

    def publish_until(self, k_now: int) -> None:
        """Keep lookahead_blocks blocks published beyond sample k_now."""
        while self.next_k < self.n and self.next_k < k_now + self.lookahead * self.block:
            n = min(self.block, self.n - self.next_k)
            rows = self.trajectory.samples(self.next_k, n, self.dt)
            t = (self.next_k + np.arange(n)) * self.dt
            self.pub.publish(rows_message(DESIRED_LABELS, np.column_stack([t, rows])))
            self.next_k += n

    def on_clock(self, msg: Clock) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        self.publish_until(ns // self.period_ns)


def main(args=None) -> int:
    return run(TrajectoryGenerator, args)


if __name__ == "__main__":
    sys.exit(main())
