"""All nodes of the graph in one process on one executor, as a component container runs them (`run --composed`).

The nodes are the same classes as in the separate-process run; only the transport is intra-process, so the
numbers are the same. `--record` adds the mcap_recorder node.
"""

from __future__ import annotations

import sys

from rclpy.executors import ExternalShutdownException

from .common import StartupError, init_or_exit, shutdown, spin


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    record = "--record" in argv
    argv = [a for a in argv if a != "--record"]
    failed = init_or_exit(argv, "composed")
    if failed is not None:
        return failed
    nodes = []
    code = 0
    try:
        from .feedforward_controller import FeedforwardController
        from .pd_controller import PdController
        from .pendulum_plant import PendulumPlant
        from .trajectory_generator import TrajectoryGenerator

        if record:
            from .mcap_recorder import McapRecorder
            nodes.append(McapRecorder())
        nodes += [TrajectoryGenerator(), PdController(), FeedforwardController()]
        plant = PendulumPlant()
        nodes.append(plant)
        spin(nodes, done=lambda: plant.done() or any(getattr(n, "error", None) is not None for n in nodes), poll=plant.poll)
        code = max(getattr(n, "exit_code", 0) for n in nodes)
    except StartupError as exc:
        print(f"composed: error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        shutdown(nodes)
    return code


if __name__ == "__main__":
    sys.exit(main())
