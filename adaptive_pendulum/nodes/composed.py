"""All nodes of the graph in one process on one executor, as a component container runs them (`run --composed`).

The nodes are the same classes as in the separate-process run; only the transport is intra-process, so the
numbers are the same. `--record` adds the mcap_recorder node. The process ends when the plant is done (or any
node fails, or a signal arrives); the recorder then drains and closes its bag.
"""

from __future__ import annotations

import sys

from .lifecycle import run_node


def graph_nodes(record: bool) -> list:
    from .feedforward_controller import FeedforwardController
    from .mcap_recorder import McapRecorder
    from .pd_controller import PdController
    from .pendulum_plant import PendulumPlant
    from .trajectory_generator import TrajectoryGenerator

    nodes = []
    try:
        for cls in ([McapRecorder] if record else []) + [TrajectoryGenerator, PdController, FeedforwardController,
                                                         PendulumPlant]:
            nodes.append(cls())
    except BaseException:
        for n in reversed(nodes):
            n.destroy_node()
        raise
    return nodes


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    record = "--record" in argv
    return run_node(lambda: graph_nodes(record), [a for a in argv if a != "--record"], prog="composed")


if __name__ == "__main__":
    sys.exit(main())
