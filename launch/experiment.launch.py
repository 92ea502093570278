"""One run of the graph of Fig. 1 / Fig. 2 on a ROS 2 install: the four nodes plus the MCAP recorder.

    ros2 launch adaptive_pendulum experiment.launch.py scenario:=paper_gas_compact [duration:=2.0]
        [record:=true] [out:=runs/paper_gas_compact] [namespace:=exp1]

`scenario` is a file name in share/adaptive_pendulum/config (without .yaml) or a path to a parameter file; every
node gets it as --params-file, with use_sim_time true. The whole launch shuts down when pendulum_plant exits
(after a 1 s drain for the recorder), or at once when another node fails. The bag goes to OUT/bag.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler, TimerAction
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from adaptive_pendulum.core.scenario import Scenario

PACKAGE = "adaptive_pendulum"
GRAPH = ("trajectory_generator", "pd_controller", "feedforward_controller", "pendulum_plant")
RECORDER = "mcap_recorder"
DRAIN_S = 1.0  # the recorder receives what is still in flight after the plant's last sample


def scenario_file(name_or_path: str, duration: float | None) -> str:
    """A scenario name in the package's share/config, or a path to a ROS 2 parameter file; checked like the nodes do."""
    if name_or_path.endswith((".yaml", ".yml")) or os.sep in name_or_path:
        path = os.path.abspath(name_or_path)
        if not os.path.isfile(path):
            raise RuntimeError(f"scenario file {path} does not exist")
    else:
        config = os.path.join(get_package_share_directory(PACKAGE), "config")
        path = os.path.join(config, name_or_path + ".yaml")
        if not os.path.isfile(path):
            known = sorted(f[:-5] for f in os.listdir(config) if f.endswith(".yaml"))
            raise RuntimeError(f"unknown scenario {name_or_path!r} (known: {', '.join(known)})")
    Scenario.load(path, {"duration": duration} if duration is not None else {})  # one line naming the problem, before any process
    return path


def _shutdown_on_failure(event, context):
    if event.returncode:
        return [EmitEvent(event=Shutdown(reason=f"{event.action.name} exited with code {event.returncode}"))]
    return None


def _graph(context):
    arg = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    try:
        duration = float(arg("duration")) if arg("duration") else None
    except ValueError:
        raise RuntimeError(f"duration:={arg('duration')} is not a number of seconds") from None
    params = scenario_file(arg("scenario"), duration)
    name = os.path.splitext(os.path.basename(params))[0]
    record = arg("record") == "true"
    out = arg("out") or os.path.join("runs", name)
    common = {"use_sim_time": True, **({"duration": duration} if duration is not None else {})}
    node = lambda exe, extra=None: Node(  # noqa: E731
        package=PACKAGE, executable=exe, name=exe, namespace=arg("namespace"), output="screen",
        parameters=[params, {**common, **(extra or {})}],
        remappings=[("/clock", "clock")],  # the plant's clock stays inside the namespace (topics.CLOCK)
    )
    actions = []
    if record:
        bag = os.path.join(os.path.abspath(out), "bag")
        if os.path.exists(bag):
            raise RuntimeError(f"{bag} exists already: choose another out:= or remove it")
        os.makedirs(os.path.dirname(bag), exist_ok=True)
        actions.append(node(RECORDER, {"output": bag, "scenario": name}))
    waits = {"wait_for_nodes": [RECORDER] if record else [""]}  # the plant and the controllers wait for the recorder
    actions += [node(exe, waits if exe in ("pd_controller", "feedforward_controller") else None) for exe in GRAPH[:-1]]
    plant = node(GRAPH[-1], waits)
    actions.append(plant)
    others = [a for a in actions if a is not plant]
    actions += [
        RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=lambda event, _: [
            TimerAction(period=DRAIN_S if record else 0.0, actions=[EmitEvent(event=Shutdown(
                reason=f"pendulum_plant exited with code {event.returncode}"))])])),
        *[RegisterEventHandler(OnProcessExit(target_action=a, on_exit=_shutdown_on_failure)) for a in others],
    ]
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="paper_gas_compact",
                              description="scenario name in share/adaptive_pendulum/config or a parameter file path"),
        DeclareLaunchArgument("duration", default_value="", description="simulated seconds (empty: the scenario's)"),
        DeclareLaunchArgument("record", default_value="true", choices=["true", "false"],
                              description="record every topic with mcap_recorder into OUT/bag"),
        DeclareLaunchArgument("out", default_value="", description="output directory (default: runs/<scenario>)"),
        DeclareLaunchArgument("namespace", default_value="", description="ROS namespace of the whole graph"),
        OpaqueFunction(function=_graph),
    ])
