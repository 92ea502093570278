"""Managed nodes (#25), driven from another process through the lifecycle services (what `ros2 lifecycle` calls):
every node reports its state; the plant paused with deactivate holds the run and goes on with activate, the run
equals the offline one and metrics.json records the pause; a node started with autostart false waits in
unconfigured, refuses a bad read-only parameter at configure in one line and stays there, takes it after cleanup."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.bag.analysis import load
from adaptive_pendulum.core.params.scenario import Scenario, resolve
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.graph import GRAPH
from graph_harness import NODES

pytestmark = [pytest.mark.graph, pytest.mark.timeout(300)]


class Lifecycle:
    """A client node of its own context: the lifecycle services of the graph's nodes, and their parameters."""

    def __init__(self, env: dict):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = Node("_lifecycle_test", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.clients = {}

    def call(self, node: str, srv_type, service: str, request, timeout: float = 60.0):
        key = (node, service)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(srv_type, f"/{node}/{service}")
        cli = self.clients[key]
        assert cli.wait_for_service(timeout_sec=timeout), f"no /{node}/{service}"
        fut = cli.call_async(request)
        t0 = time.monotonic()
        while not fut.done() and time.monotonic() - t0 < timeout:
            self.ex.spin_once(timeout_sec=0.05)
        assert fut.done(), f"/{node}/{service} did not answer"
        return fut.result()

    def state(self, node: str) -> str:
        from lifecycle_msgs.srv import GetState

        return self.call(node, GetState, "get_state", GetState.Request()).current_state.label

    def change(self, node: str, label: str) -> bool:
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        return self.call(node, ChangeState, "change_state",
                         ChangeState.Request(transition=Transition(label=label))).success

    def set(self, node: str, **values):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self.call(node, SetParameters, "set_parameters", req).results

    def close(self):
        self.ex.shutdown(timeout_sec=0.1)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def start(node: str, env: dict, params: dict) -> tuple[subprocess.Popen, list[str]]:
    cmd = [sys.executable, "-m", f"adaptive_pendulum.nodes.{node}", "--ros-args", "--params-file",
           str(resolve("paper_gas_compact")), "-p", "use_sim_time:=true"]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={json.dumps(v) if isinstance(v, list) else v}"]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: [lines.append(x) for x in p.stdout], daemon=True).start()
    return p, lines


def test_the_plant_pauses_on_deactivate_and_goes_on_on_activate(ros_env, tmp_path):
    bag = tmp_path / "bag"
    run = {"duration": 6.0, "dt": 0.001}
    waits = {"wait_for_nodes": ["mcap_recorder"]}
    procs = {"mcap_recorder": start("mcap_recorder", ros_env, {"output": str(bag)})}
    for n in NODES:
        procs[n] = start(n, ros_env, {**run, **(waits if n != "trajectory_generator" else {})})
    lc = Lifecycle(ros_env)
    try:
        for n in GRAPH:  # autostart: each stepped itself to active
            deadline = time.monotonic() + 60
            while lc.state(n) != "active":
                assert time.monotonic() < deadline, f"{n} is {lc.state(n)}"
                time.sleep(0.2)
        plant = procs["pendulum_plant"][1]
        deadline = time.monotonic() + 120
        while not any("all peers connected" in x for x in plant):
            assert time.monotonic() < deadline and procs["pendulum_plant"][0].poll() is None, "".join(plant)[-2000:]
            time.sleep(0.05)
        time.sleep(0.5)
        assert lc.change("pendulum_plant", "deactivate") and lc.state("pendulum_plant") == "inactive"
        paused = [x for x in plant if "paused at sample" in x]
        assert paused, "".join(plant)[-2000:]
        k = int(paused[0].split("paused at sample ")[1].split()[0])
        time.sleep(3.0)
        assert procs["pendulum_plant"][0].poll() is None, "the plant ended while paused"
        assert lc.change("pendulum_plant", "activate")
        resumed = [x for x in plant if "resumed at sample" in x]
        assert resumed, "".join(plant)[-2000:]
        k2 = int(resumed[0].split("resumed at sample ")[1].split()[0])
        assert k2 in (k, k + 1), (k, k2)  # the sample in flight at the pause completes; the next one waits
        procs["pendulum_plant"][0].wait(timeout=180)
        procs["mcap_recorder"][0].wait(timeout=30)
    finally:
        lc.close()
        for p, _ in procs.values():
            if p.poll() is None:
                p.kill()
    assert procs["pendulum_plant"][0].returncode == 0, "".join(procs["pendulum_plant"][1])[-2000:]
    r = load(bag)
    ref = Experiment.from_scenario(Scenario.load("paper_gas_compact", run)).run()
    assert r.samples_recorded == len(ref.t) and np.array_equal(r.estimates, ref.estimates)
    (pause,) = r.events["pauses"]
    assert pause["at_s"] == pytest.approx(k2 * 0.001) and 2.5 <= pause["wall_s"] <= 20, pause


def test_a_managed_node_waits_unconfigured_refuses_a_bad_configuration_in_one_line_and_takes_a_good_one(ros_env):
    p, lines = start("pd_controller", ros_env, {"autostart": False})
    lc = Lifecycle(ros_env)
    try:
        assert lc.state("pd_controller") == "unconfigured"
        (res,) = lc.set("pd_controller", dt=-1.0)  # read-only, but settable while unconfigured; out of range
        assert not res.successful and "dt" in res.reason
        (res,) = lc.set("pd_controller", dt=0.002)
        assert res.successful, res.reason
        assert lc.change("pd_controller", "configure") and lc.state("pd_controller") == "inactive"
        (res,) = lc.set("pd_controller", dt=0.005)
        assert not res.successful and "read-only while pd_controller is configured" in res.reason
        assert lc.change("pd_controller", "activate") and lc.state("pd_controller") == "active"
        assert lc.change("pd_controller", "deactivate") and lc.change("pd_controller", "cleanup")
        assert lc.state("pd_controller") == "unconfigured"
        (res,) = lc.set("pd_controller", dt=0.005)
        assert res.successful, res.reason
        (res,) = lc.set("pd_controller", kd=[10.0, -1.0])
        assert not res.successful  # a bad value never lands
        assert lc.change("pd_controller", "configure")
        assert lc.change("pd_controller", "shutdown")
        assert p.wait(timeout=30) == 0
    finally:
        lc.close()
        if p.poll() is None:
            p.kill()
    assert "Traceback" not in "".join(lines)


ROS2 = shutil.which("ros2", path=str(Path(sys.executable).parent))


@pytest.mark.skipif(ROS2 is None, reason="no ros2 command beside this Python (bash scripts/build_ros2cli.sh)")
def test_ros2_lifecycle_lists_gets_and_sets_a_node(ros_env):
    import os

    env = {**ros_env, "AMENT_PREFIX_PATH": sys.prefix, "PATH": f"{os.path.dirname(sys.executable)}:{ros_env['PATH']}"}
    p, lines = start("trajectory_generator", env, {"autostart": False})
    try:
        def ros2(*args):
            return subprocess.run([ROS2, *args], env=env, capture_output=True, text=True, timeout=60)
        deadline = time.monotonic() + 60
        while "/trajectory_generator" not in ros2("lifecycle", "nodes").stdout:
            assert time.monotonic() < deadline, "ros2 lifecycle nodes never listed it"
            time.sleep(0.5)
        assert ros2("lifecycle", "get", "/trajectory_generator").stdout.startswith("unconfigured")
        assert "configure" in ros2("lifecycle", "list", "/trajectory_generator").stdout
        assert "Transitioning successful" in ros2("lifecycle", "set", "/trajectory_generator", "configure").stdout
        assert ros2("lifecycle", "get", "/trajectory_generator").stdout.startswith("inactive")
        assert "Transitioning successful" in ros2("lifecycle", "set", "/trajectory_generator", "shutdown").stdout
        assert p.wait(timeout=30) == 0
    finally:
        if p.poll() is None:
            p.kill()
