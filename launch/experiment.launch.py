"""One run of the graph of Fig. 1 / Fig. 2 on a ROS 2 install: the four nodes plus the MCAP recorder.

    ros2 launch adaptive_pendulum experiment.launch.py scenario:=paper_gas_compact [duration:=2.0]
        [record:=true] [out:=runs/try1] [overwrite:=false] [namespace:=exp1] [sync:=realtime] [live:=true]
        [live_port:=8765] [keystore:=KEYSTORE] [dt:=0.001] [params:="dt:=0.001 craig.gamma:=[2.0, 2.0, 4.0, 30.0]"]

`scenario` is a name in share/adaptive_pendulum/config (without .yaml) or a path to a parameter file, resolved
and checked as `adaptive-pendulum run` does (core/scenario.py); every node gets it as --params-file, with
use_sim_time true. The bag goes to OUT/bag (default OUT: a new runs/<scenario>-<date>-<time>/). The launch
shuts down once the recorder has closed the bag (it waits for the plant's end and the last sample of every
topic), or when the plant exits without recording, or at once when a node fails. Ctrl-C (SIGINT) or SIGTERM
stops every node cleanly: the plant first reports where the run stopped, the recorder closes a complete bag.
`live:=true` adds the live view (nodes/live_view.py: the topics in Foxglove / Lichtblick on ws://127.0.0.1:PORT).
`keystore:=KS` runs every node under DDS Security (#12, security.py): each in its enclave /adaptive_pendulum/<node>
(--enclave), ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce, ROS_SECURITY_KEYSTORE=KS; a missing enclave
file, or permissions that do not grant a node its topics in this namespace and domain, is one line before any process
starts (doc/secure.md).
Every graph node is a managed node (#25): the launch configures them in order and then activates them (the plant
last) through launch_ros's LifecycleNode and its state-transition events; each ends by itself when the run is over
(end_with_run).
`dt:=` and `params:=` (any parameters, `NAME:=VALUE` separated by spaces: the same as `adaptive-pendulum run -p`, and
checked the same way before any process starts) go to every node on top of the scenario.
"""

from __future__ import annotations

import os
from datetime import datetime

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler,
                            SetEnvironmentVariable)
from launch.event_handlers import OnProcessExit, OnProcessStart
from launch.events import Shutdown, matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

from adaptive_pendulum.core.params.scenario import Scenario, parse_overrides, split_overrides
from adaptive_pendulum.deploy import security
from adaptive_pendulum.core.errors import BadInput
from adaptive_pendulum.graph import CONTROLLERS, GRAPH, LIVE_VIEW, MCAP_RECORDER, PENDULUM_PLANT
from adaptive_pendulum.wire import status

PACKAGE = "adaptive_pendulum"


def _shutdown_on_failure(event, context):
    if event.returncode:
        return [EmitEvent(event=Shutdown(reason=f"{event.action.name} exited with code {event.returncode}"))]
    return None


def _change(node, transition_id: int) -> EmitEvent:
    return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node), transition_id=transition_id))


def lifecycle_chain(nodes: list) -> list:
    """The launch as the graph's lifecycle manager (#25): configure every node in order, then activate them in the
    same order, the plant last; each step once the one before has reached its state (launch_ros events)."""
    chain = [RegisterEventHandler(OnProcessStart(target_action=nodes[0],
                                                 on_start=[_change(nodes[0], Transition.TRANSITION_CONFIGURE)]))]
    for i, n in enumerate(nodes):
        after = (_change(nodes[i + 1], Transition.TRANSITION_CONFIGURE) if i + 1 < len(nodes)
                 else _change(nodes[0], Transition.TRANSITION_ACTIVATE))
        chain.append(RegisterEventHandler(OnStateTransition(target_lifecycle_node=n, start_state="configuring",
                                                            goal_state="inactive", entities=[after])))
        if i + 1 < len(nodes):
            chain.append(RegisterEventHandler(OnStateTransition(
                target_lifecycle_node=n, goal_state="active",
                entities=[_change(nodes[i + 1], Transition.TRANSITION_ACTIVATE)])))
    return chain


def _graph(context):
    arg = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    try:
        duration = float(arg("duration")) if arg("duration") else None
    except ValueError:
        raise RuntimeError(f"duration:={arg('duration')} is not a number of seconds") from None
    try:
        extra = parse_overrides(split_overrides(arg("params")) + ([f"dt:={arg('dt')}"] if arg("dt") else []))
    except BadInput as exc:
        raise RuntimeError(str(exc).replace("-p ", "params:=", 1)) from None
    overrides = {**extra, **({"duration": duration} if duration is not None else {}),
                 **({"sync": arg("sync")} if arg("sync") else {})}
    sc = Scenario.load(arg("scenario"), overrides)  # a bad scenario is one line, before any process starts
    params = str(sc.path.resolve())
    record = arg("record") == "true"
    out = arg("out") or os.path.join("runs", f"{sc.name}-{datetime.now():%Y%m%d-%H%M%S}")
    common = {"use_sim_time": True, **sc.ros_overrides(), "run_id": status.new_run_id()}
    keystore = arg("keystore")

    def node(exe, extra=None, managed=True):
        """A graph node as a managed node (#25): it waits unconfigured (autostart false) for the chain below."""
        kind = LifecycleNode if managed else Node
        return kind(package=PACKAGE, executable=exe, name=exe, namespace=arg("namespace"), output="screen",
                    parameters=[params, {**common, **({"autostart": False} if managed else {}), **(extra or {})}],
                    remappings=[("/clock", "clock")],  # the plant's clock stays inside the namespace
                    ros_arguments=security.enclave_args(exe) if keystore else None)
    actions = []
    if keystore:  # every node in its enclave, Enforce (never Permissive: it falls back to insecure silently)
        started = list(GRAPH) + ([MCAP_RECORDER] if record else []) + ([LIVE_VIEW] if arg("live") == "true" else [])
        namespace = "/" + arg("namespace").strip("/")  # launch_ros makes a relative namespace absolute
        try:
            security.check_keystore(keystore, started)
            security.check_permissions(keystore, started, namespace)  # for this namespace and ROS_DOMAIN_ID (#22)
        except BadInput as exc:
            raise RuntimeError(str(exc).replace("--secure", "keystore:=")) from None
        actions += [SetEnvironmentVariable(k, v) for k, v in security.environment(keystore).items()]
    waits = {"wait_for_nodes": [MCAP_RECORDER] if record else [""]}  # the plant and the controllers wait for it
    recorder = None
    if record:
        bag = os.path.join(os.path.abspath(out), "bag")
        if os.path.exists(bag) and arg("overwrite") != "true":
            raise RuntimeError(f"{bag} exists already: choose another out:= or give overwrite:=true")
        os.makedirs(os.path.dirname(bag), exist_ok=True)
        recorder = node(MCAP_RECORDER, {"output": bag, "scenario": sc.name, "overwrite": arg("overwrite") == "true"})
        actions.append(recorder)
    view = None
    if arg("live") == "true":  # off the critical path: nobody waits for it, and its exit ends nothing
        try:
            port = int(arg("live_port"))
        except ValueError:
            raise RuntimeError(f"live_port:={arg('live_port')} is not a port number") from None
        view = node(LIVE_VIEW, {"port": port}, managed=False)  # it starts by itself: nobody waits for it
        actions.append(view)
    actions += [node(exe, waits if exe in CONTROLLERS + (PENDULUM_PLANT,) else None) for exe in GRAPH]
    plant = actions[-1]
    last = recorder if record else plant  # its exit ends the launch
    actions += lifecycle_chain(([recorder] if record else []) + actions[-len(GRAPH):])
    actions += [
        RegisterEventHandler(OnProcessExit(target_action=last, on_exit=lambda event, _: [EmitEvent(event=Shutdown(
            reason=f"{event.action.name} exited with code {event.returncode}"))])),
        *[RegisterEventHandler(OnProcessExit(target_action=a, on_exit=_shutdown_on_failure))
          for a in actions if isinstance(a, Node) and a is not last and a is not view],
    ]
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="paper_gas_compact",
                              description="scenario name in share/adaptive_pendulum/config or a parameter file path"),
        DeclareLaunchArgument("duration", default_value="", description="simulated seconds (empty: the scenario's)"),
        DeclareLaunchArgument("record", default_value="true", choices=["true", "false"],
                              description="record every topic with mcap_recorder into OUT/bag"),
        DeclareLaunchArgument("out", default_value="",
                              description="output directory (default: a new runs/<scenario>-<date>-<time>/)"),
        DeclareLaunchArgument("overwrite", default_value="false", choices=["true", "false"],
                              description="replace a bag already in OUT/bag"),
        DeclareLaunchArgument("namespace", default_value="", description="ROS namespace of the whole graph"),
        DeclareLaunchArgument("sync", default_value="", choices=["", "lockstep", "realtime"],
                              description="the plant's sync (empty: the scenario's; lockstep by default)"),
        DeclareLaunchArgument("live", default_value="false", choices=["true", "false"],
                              description="serve the topics to Foxglove / Lichtblick (live_view, Foxglove WebSocket)"),
        DeclareLaunchArgument("live_port", default_value="8765", description="the live view's TCP port"),
        DeclareLaunchArgument("dt", default_value="", description="control period in s (empty: the scenario's)"),
        DeclareLaunchArgument("params", default_value="",
                              description="parameters on top of the scenario, NAME:=VALUE separated by spaces, as "
                                          "`adaptive-pendulum run -p` (e.g. \"dt:=0.001 craig.gamma:=[2.0, 2.0, 4.0, "
                                          "30.0]\")"),
        DeclareLaunchArgument("keystore", default_value="",
                              description="SROS2 keystore: every node in its enclave /adaptive_pendulum/<node>, "
                                          "Enforce (empty: no DDS Security)"),
        OpaqueFunction(function=_graph),
    ])
