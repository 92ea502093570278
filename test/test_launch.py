"""launch/experiment.launch.py on a ROS install (skips where launch / launch_ros are absent, as with the PyPI
wheels)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("launch_ros")  # first: from the repository root, `launch` alone finds our launch/ directory
import launch  # noqa: E402
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler  # noqa: E402
from launch.launch_description_sources import get_launch_description_from_python_launch_file  # noqa: E402
from launch.utilities import perform_substitutions  # noqa: E402
from launch.event_handlers import OnProcessExit  # noqa: E402
from launch.events.process import ProcessStarted  # noqa: E402
from launch_ros.actions import LifecycleNode, Node  # noqa: E402
from launch_ros.events.lifecycle import StateTransition  # noqa: E402
from lifecycle_msgs.msg import State, Transition, TransitionEvent  # noqa: E402

from adaptive_pendulum.core.params.scenario import ScenarioError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / "launch" / "experiment.launch.py"
SCENARIO = ROOT / "config" / "paper_gas_compact.yaml"
GRAPH = {"trajectory_generator", "pd_controller", "feedforward_controller", "pendulum_plant"}


def installed() -> bool:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        get_package_share_directory("adaptive_pendulum")
    except PackageNotFoundError:
        return False
    return True


def expand(**arguments: str):
    """The actions the launch file produces for these arguments (defaults for the rest)."""
    description = get_launch_description_from_python_launch_file(str(LAUNCH_FILE))
    context = launch.LaunchContext()
    context.launch_configurations.update(arguments)
    actions = []
    for entity in description.entities:
        if isinstance(entity, DeclareLaunchArgument):
            entity.execute(context)
        elif isinstance(entity, OpaqueFunction):
            actions += entity.execute(context) or []
    return context, actions


def command_line(context, node: Node) -> list[str]:
    node._perform_substitutions(context)  # what Node.execute does before it starts the process
    name, ns = node.node_name.rsplit("/", 1)[-1], node.expanded_node_namespace
    context.extend_locals({"ros_specific_arguments": {"name": f"__node:={name}", "ns": f"__ns:={ns}"}})
    return [perform_substitutions(context, part) for part in node.cmd]


class ParamsLoader(yaml.SafeLoader):
    """launch_ros dumps list parameters as !!python/tuple; rcl reads them as sequences, and so does this."""


ParamsLoader.add_constructor("tag:yaml.org,2002:python/tuple", lambda loader, node: loader.construct_sequence(node))


def extra_parameters(cmd: list[str]) -> dict:
    """The parameters launch_ros wrote to files for the node (every --params-file but the scenario's)."""
    values = {}
    for f in (cmd[i + 1] for i, part in enumerate(cmd) if part == "--params-file"):
        if f != str(SCENARIO):
            for section in yaml.load(Path(f).read_text(), ParamsLoader).values():
                values.update(section["ros__parameters"])
    return values


def exit_handlers(actions) -> list:
    return [a for a in actions if isinstance(a, RegisterEventHandler) and isinstance(a.event_handler, OnProcessExit)]


def test_declares_the_scenario_and_the_run_options():
    description = get_launch_description_from_python_launch_file(str(LAUNCH_FILE))
    args = {a.name: a for a in description.entities if isinstance(a, DeclareLaunchArgument)}
    assert set(args) == {"scenario", "duration", "dt", "params", "record", "out", "overwrite", "namespace", "sync",
                         "live", "live_port", "keystore"}
    assert perform_substitutions(launch.LaunchContext(), args["live"].default_value) == "false"
    assert perform_substitutions(launch.LaunchContext(), args["scenario"].default_value) == "paper_gas_compact"
    assert perform_substitutions(launch.LaunchContext(), args["record"].default_value) == "true"


def test_starts_the_graph_with_the_scenario_file_and_sim_time(tmp_path):
    context, actions = expand(scenario=str(SCENARIO), record="false", namespace="exp1", duration="0.5",
                              out=str(tmp_path))
    nodes = [a for a in actions if isinstance(a, Node)]
    assert {n.node_executable for n in nodes} == GRAPH
    assert {n.node_package for n in nodes} == {"adaptive_pendulum"}
    assert len(exit_handlers(actions)) == len(nodes)  # shut down when the plant exits, or when any other node fails
    for node in nodes:
        cmd = command_line(context, node)
        assert cmd[cmd.index("--params-file") + 1] == str(SCENARIO), cmd
        extra = extra_parameters(cmd)
        assert extra["use_sim_time"] is True and extra["duration"] == 0.5, extra
        assert "__ns:=/exp1" in cmd and "/clock:=clock" in cmd, cmd


def test_records_into_out_bag_and_the_plant_waits_for_the_recorder(tmp_path):
    context, actions = expand(scenario=str(SCENARIO), out=str(tmp_path / "run"))
    nodes = {a.node_executable: a for a in actions if isinstance(a, Node)}
    assert set(nodes) == GRAPH | {"mcap_recorder"}
    recorder = extra_parameters(command_line(context, nodes["mcap_recorder"]))
    assert recorder["output"] == str(tmp_path / "run" / "bag") and recorder["scenario"] == "paper_gas_compact", recorder
    plant = extra_parameters(command_line(context, nodes["pendulum_plant"]))
    assert plant["wait_for_nodes"] == ["mcap_recorder"], plant


def test_live_adds_the_live_view_on_its_port_and_nothing_waits_for_it(tmp_path):
    context, actions = expand(scenario=str(SCENARIO), out=str(tmp_path / "run"), live="true", live_port="8799")
    nodes = {a.node_executable: a for a in actions if isinstance(a, Node)}
    assert set(nodes) == GRAPH | {"mcap_recorder", "live_view"}
    view = extra_parameters(command_line(context, nodes["live_view"]))
    assert view["port"] == 8799 and view["use_sim_time"] is True, view
    plant = extra_parameters(command_line(context, nodes["pendulum_plant"]))
    assert plant["wait_for_nodes"] == ["mcap_recorder"], plant
    assert len(exit_handlers(actions)) == len(nodes) - 1  # the live view's exit (or failure) ends nothing
    assert not isinstance(nodes["live_view"], LifecycleNode)  # it starts by itself: nothing waits for it
    with pytest.raises(RuntimeError, match="live_port"):
        expand(scenario=str(SCENARIO), out=str(tmp_path / "run2"), live="true", live_port="http")


def replay_chain(context, actions) -> list[tuple[str, str]]:
    """The lifecycle changes the launch asks for, in order, when each node reaches the state it was asked for
    (the launch_ros events fed to the launch file's handlers, as the launch service would)."""
    handlers = [a.event_handler for a in actions if isinstance(a, RegisterEventHandler)]
    managed = [a for a in actions if isinstance(a, LifecycleNode)]
    reached = {Transition.TRANSITION_CONFIGURE: ("configuring", State.PRIMARY_STATE_INACTIVE, "inactive"),
               Transition.TRANSITION_ACTIVATE: ("activating", State.PRIMARY_STATE_ACTIVE, "active")}
    asked, events = [], [ProcessStarted(action=managed[0], name="n", cmd=[], cwd=None, env=None, pid=1)]
    while events and len(asked) < 50:
        event = events.pop(0)
        for handler in (h for h in handlers if h.matches(event)):
            for emit in handler.handle(event, context) or []:
                node = next(n for n in managed if emit.event.lifecycle_node_matcher(n))
                asked.append((node.node_executable, emit.event.transition_id))
                start, goal_id, goal = reached[emit.event.transition_id]
                msg = TransitionEvent(start_state=State(label=start), goal_state=State(id=goal_id, label=goal))
                events.append(StateTransition(action=node, msg=msg))
    return asked


def test_the_launch_configures_every_node_in_order_then_activates_them_the_plant_last(tmp_path):
    context, actions = expand(scenario=str(SCENARIO), out=str(tmp_path / "run"), live="true")
    managed = [a.node_executable for a in actions if isinstance(a, LifecycleNode)]
    assert managed[0] == "mcap_recorder" and managed[-1] == "pendulum_plant" and len(managed) == 5, managed
    for a in actions:
        if isinstance(a, LifecycleNode):
            assert extra_parameters(command_line(context, a))["autostart"] is False
    asked = replay_chain(context, actions)
    assert asked == ([(n, Transition.TRANSITION_CONFIGURE) for n in managed]
                     + [(n, Transition.TRANSITION_ACTIVATE) for n in managed]), asked


def test_dt_and_params_reach_every_node(tmp_path):
    context, actions = expand(scenario=str(SCENARIO), record="false", dt="0.002",
                              params="psi:=[2.0, 3.0] kp:=[30.0, 40.0]")
    for node in (a for a in actions if isinstance(a, Node)):
        extra = extra_parameters(command_line(context, node))
        assert extra["dt"] == 0.002 and list(extra["psi"]) == [2.0, 3.0] and list(extra["kp"]) == [30.0, 40.0], extra
    with pytest.raises(RuntimeError, match="dt"):
        expand(scenario=str(SCENARIO), record="false", dt="fast")
    with pytest.raises(RuntimeError, match="params:=gamma: unknown parameter"):
        expand(scenario=str(SCENARIO), record="false", params="gamma:=3.0")


def test_keystore_puts_every_node_in_its_enclave_in_enforce_mode(tmp_path):
    from launch.actions import SetEnvironmentVariable

    from adaptive_pendulum.deploy import security

    ks = tmp_path / "ks"
    for node in GRAPH | {"mcap_recorder"}:
        d = security.enclave_dir(ks, node)
        d.mkdir(parents=True)
        for f in security.REQUIRED_FILES:
            (d / f).write_text("dummy")
    context, actions = expand(scenario=str(SCENARIO), out=str(tmp_path / "run"), keystore=str(ks))
    env = {perform_substitutions(context, a.name): perform_substitutions(context, a.value)
           for a in actions if isinstance(a, SetEnvironmentVariable)}
    assert env == security.environment(ks)
    for node in (a for a in actions if isinstance(a, Node)):
        cmd = command_line(context, node)
        assert cmd[cmd.index("--enclave") + 1] == f"/adaptive_pendulum/{node.node_executable}", cmd
    (security.enclave_dir(ks, "pd_controller") / "key.pem").unlink()
    with pytest.raises(RuntimeError, match="enclave /adaptive_pendulum/pd_controller lacks key.pem"):
        expand(scenario=str(SCENARIO), out=str(tmp_path / "run2"), keystore=str(ks))


def test_bad_scenarios_fail_before_any_node_starts(tmp_path):
    # the scenario is resolved and checked by the core, as `adaptive-pendulum run` does (one line naming the problem)
    with pytest.raises(ScenarioError, match="does not exist"):
        expand(scenario=str(tmp_path / "missing.yaml"), record="false")
    if installed():
        with pytest.raises(ScenarioError, match="unknown scenario 'no_such_scenario' \\(known: .*paper_gas_compact"):
            expand(scenario="no_such_scenario", record="false")
    with pytest.raises(RuntimeError, match="not a number"):
        expand(scenario=str(SCENARIO), record="false", duration="soon")
    with pytest.raises(ScenarioError, match="duration"):
        expand(scenario=str(SCENARIO), record="false", duration="-1")
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    learning_law: bogus\n")
    with pytest.raises(ScenarioError, match="learning_law"):
        expand(scenario=str(bad), record="false")
    (tmp_path / "run" / "bag").mkdir(parents=True)
    with pytest.raises(RuntimeError, match="exists already"):
        expand(scenario=str(SCENARIO), out=str(tmp_path / "run"))
    _, actions = expand(scenario=str(SCENARIO), out=str(tmp_path / "run"), overwrite="true")  # unless overwrite:=true
    assert any(isinstance(a, Node) and a.node_executable == "mcap_recorder" for a in actions)


@pytest.mark.skipif(not installed(), reason="adaptive_pendulum is not in the ament index (AMENT_PREFIX_PATH)")
def test_scenario_by_name_comes_from_the_package_share():
    context, actions = expand(scenario="paper_craig", record="false")
    from ament_index_python.packages import get_package_share_directory
    share = os.path.join(get_package_share_directory("adaptive_pendulum"), "config", "paper_craig.yaml")
    plant = next(a for a in actions if isinstance(a, Node) and a.node_executable == "pendulum_plant")
    assert share in command_line(context, plant)


@pytest.mark.timeout(180)
@pytest.mark.skipif(not installed() or shutil.which("ros2") is None, reason="needs ros2 and an installed package")
def test_ros2_launch_runs_the_graph_to_the_end(tmp_path, ros_env):
    proc = subprocess.run(["ros2", "launch", "adaptive_pendulum", "experiment.launch.py", "scenario:=paper_gas_compact",
                           "duration:=0.05", f"out:={tmp_path}"], env=ros_env, capture_output=True, text=True,
                          timeout=170)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-3000:]
    assert "run complete" in out, out[-3000:]
    for exe in GRAPH | {"mcap_recorder"}:
        assert f"[{exe}-" in out and "process has died" not in out, out[-3000:]
    assert (tmp_path / "bag" / "metadata.yaml").is_file()


def _launch(env, *args, cwd=None) -> "subprocess.Popen":
    return subprocess.Popen(["ros2", "launch", "adaptive_pendulum", "experiment.launch.py", *args], env=env, cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)


@pytest.mark.timeout(240)
@pytest.mark.skipif(not installed() or shutil.which("ros2") is None, reason="needs ros2 and an installed package")
def test_ros2_launch_runs_twice_without_out(tmp_path, ros_env):
    for _ in range(2):
        p = _launch(ros_env, "scenario:=paper_craig", "duration:=0.05", cwd=tmp_path)
        out = p.communicate(timeout=200)[0]
        assert p.returncode == 0, out[-3000:]
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all((r / "bag" / "metadata.yaml").is_file() for r in runs), runs


@pytest.mark.timeout(240)
@pytest.mark.skipif(not installed() or shutil.which("ros2") is None, reason="needs ros2 and an installed package")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_ros2_launch_stops_every_node_on_a_signal_and_closes_the_bag(tmp_path, ros_env, sig):
    import psutil

    from adaptive_pendulum.bag.analysis import load
    from run_harness import alive, wait_gone
    from adaptive_pendulum.bag.reader import Bag

    p = _launch(ros_env, "scenario:=paper_gas_compact", "duration:=60", f"out:={tmp_path}")
    lines = []
    threading.Thread(target=lambda: [lines.append(x) for x in p.stdout], daemon=True).start()
    deadline = time.monotonic() + 120
    while not any("progress t =" in x for x in lines) and time.monotonic() < deadline:
        time.sleep(0.1)
    children = psutil.Process(p.pid).children(recursive=True)
    assert len(children) >= 5, "".join(lines)[-3000:]
    p.send_signal(sig)
    p.wait(timeout=30)
    gone = wait_gone(children, 10)  # SIGTERM: launch itself leaves at once; its nodes stop when their parent is gone
    out = "".join(lines)
    assert gone is not None and gone < 6.0, [c.cmdline() for c in alive(children)]
    assert "Traceback" not in out and "process has died" not in out, out[-3000:]
    assert Bag(tmp_path / "bag").contents.complete and (tmp_path / "bag" / "metadata.yaml").is_file()
    r = load(tmp_path / "bag")
    assert r.stopped_early is not None and r.diverged_at is None and r.samples_recorded > 100
