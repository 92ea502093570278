"""trajectory_generator: publishes the desired th_d, dth_d, ddth_d of both joints ahead of the plant, in blocks.

The trajectory is a known function of time, so its samples go out ahead (block_size samples per message,
lookahead_blocks ahead of the plant's clock) instead of adding a hop to every sample's critical path. Its segments
(trajectory.types, .starts and each segment's trajectory.segment<n>.* parameters) are data; a join that is
discontinuous in angle or velocity is warned about at start, in the log and on diagnostics.
"""

from __future__ import annotations

import sys

from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from ..core.params import build as config
from ..graph import TRAJECTORY_GENERATOR
from ..wire import codecs, qos, status
from ..wire.topics import CLOCK, DESIRED
from .follow import EndWithPlant
from .process import run_node
from .params import ParametrizedNode, StartupError
from .qos import profile


class TrajectoryGenerator(ParametrizedNode):
    node_key = TRAJECTORY_GENERATOR

    def setup(self) -> None:
        self.dt = self.param("dt")
        try:
            self.trajectory = config.schedule_from(self.values())
        except ValueError as exc:
            raise StartupError(f"bad parameter: {exc}") from None
        jumps = self.trajectory.discontinuities()
        for line in jumps:
            self.get_logger().warning(line)
        self.report(status.TRAJECTORY, status.WARN if jumps else status.OK, "; ".join(jumps) or "continuous joins",
                    status.trajectory_values(self.trajectory), 0)
        self.codec = codecs.Desired(self.dt)
        self.clock = codecs.Clock(self.dt)
        self.n = config.sample_count(self.param("duration"), self.dt)
        self.block = self.param("block_size")
        self.lookahead = self.param("lookahead_blocks")
        self.next_k = 0
        self.trajectory.samples(0, 1, self.dt)  # compile (or load) the kernel before anyone waits on it
        self.pub = self.create_publisher(Float64MultiArray, DESIRED, profile(qos.desired(self.lookahead)))
        self.create_subscription(Clock, CLOCK, self.on_clock, profile(qos.MEMBER), raw=True)
        self.follow = EndWithPlant(self)
        self.publish_until(0)
        self.get_logger().info(f"{self.n} samples of {'+'.join(self.trajectory.types)} at dt {self.dt:g} s, "
                               f"{self.block} per block")

    def publish_until(self, k_now: int) -> None:
        """Keep lookahead_blocks blocks published beyond sample k_now."""
        while self.next_k < self.n and self.next_k < k_now + self.lookahead * self.block:
            n = min(self.block, self.n - self.next_k)
            self.send(self.pub, self.codec.encode(self.next_k, self.trajectory.samples(self.next_k, n, self.dt)))
            self.next_k += n

    def on_clock(self, data: bytes) -> None:
        self.publish_until(self.clock.decode(data))


def main(args=None) -> int:
    return run_node(TrajectoryGenerator, args, prog=TRAJECTORY_GENERATOR)


if __name__ == "__main__":
    sys.exit(main())
