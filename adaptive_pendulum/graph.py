"""The nodes of the graph (Fig. 1 / Fig. 2 as ROS nodes) and the tools beside them, named once.

No imports: setup.py reads this file to install one executable per node.
"""

TRAJECTORY_GENERATOR = "trajectory_generator"
PENDULUM_PLANT = "pendulum_plant"
PD_CONTROLLER = "pd_controller"
FEEDFORWARD_CONTROLLER = "feedforward_controller"
MCAP_RECORDER = "mcap_recorder"
BAG_PLAYER = "bag_player"
LIVE_VIEW = "live_view"
#: The node of `adaptive-pendulum run` itself (app/bringup.py): it watches the reports, in a process of its own.
RUN_BRINGUP = "run_bringup"

#: The experiment's nodes in start order: the plant, the clock master, last.
GRAPH = (TRAJECTORY_GENERATOR, PD_CONTROLLER, FEEDFORWARD_CONTROLLER, PENDULUM_PLANT)
#: The controllers: driven by the plant's samples, each publishes one torque contribution.
CONTROLLERS = (PD_CONTROLLER, FEEDFORWARD_CONTROLLER)
#: Every node executable (`ros2 run adaptive_pendulum <name>`).
NODES = GRAPH + (MCAP_RECORDER, BAG_PLAYER, LIVE_VIEW)
#: The command-line tool.
CLI = "adaptive-pendulum"


def module(node: str) -> str:
    """The Python module whose main() runs `node`."""
    return f"adaptive_pendulum.nodes.{node}"
