"""All nodes of the graph in one process on one executor, as a component container runs them (`run --composed`).

The nodes are the same classes as in the separate-process run; only the transport is intra-process, so the
numbers are the same. `--record` adds the mcap_recorder node. The process ends when the plant is done (or any
node fails, or a signal arrives); the recorder then drains and closes its bag.
"""

from __future__ import annotations

import sys

from .process import run_node
from .feedforward_controller import FeedforwardController
from .mcap_recorder import McapRecorder
from .pd_controller import PdController
from .pendulum_plant import PendulumPlant
from .trajectory_generator import TrajectoryGenerator


def graph_nodes(record: bool, plant_waits: list[str]) -> list:
    """The graph's nodes; plant_waits: further nodes the plant alone waits for (the bring-up's report watcher)."""

    from rclpy.parameter import Parameter

    nodes = []
    try:
        for cls in ([McapRecorder] if record else []) + [TrajectoryGenerator, PdController, FeedforwardController]:
            nodes.append(cls())
        waits = [n for n in nodes[-1].param("wait_for_nodes") if n] + plant_waits  # the controllers' and these
        nodes.append(PendulumPlant(parameter_overrides=[Parameter("wait_for_nodes", value=waits or [""])]))
    except BaseException:
        for n in reversed(nodes):
            n.destroy_node()
        raise
    return nodes


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    record = "--record" in argv
    waits = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--wait-for"]
    rest = [a for i, a in enumerate(argv)
            if a not in ("--record", "--wait-for") and (i == 0 or argv[i - 1] != "--wait-for")]
    return run_node(lambda: graph_nodes(record, waits), rest, prog="composed")


if __name__ == "__main__":
    sys.exit(main())
