"""A graph started by hand, as the README shows (one process per node, `ros2 run` style), in a namespace and with
remapped topics, driven from outside (#20): every node ends with its plant (process table), a PD gain set through
pd_controller's services with integers stays a double array and the feedforward follows it from the sample
pd_controller announces, a delete is refused with ROS's reason, the bag analyses with its remapped topics and holds
no parameters of the temporary node that set them, the plant logs at debug level when asked, and in the namespace
every node reads the plant's clock."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import pytest

from adaptive_pendulum.core.params.scenario import resolve
from graph_harness import NODES
from run_harness import alive, wait_gone

pytestmark = [pytest.mark.graph, pytest.mark.timeout(240)]
NS = "/exp3"
REMAPS = ["-r", "joint_states:=measured", "-r", "pd/effort:=pd/torque"]


def by_hand(node: str, env: dict, params: dict, extra: list[str] | None = None) -> subprocess.Popen:
    """`ros2 run adaptive_pendulum NODE --ros-args --params-file F -r __ns:=/exp3 <remaps> -p ...`."""
    cmd = [sys.executable, "-m", f"adaptive_pendulum.nodes.{node}", "--ros-args", "--params-file",
           str(resolve("paper_gas_compact")), "-p", "use_sim_time:=true", "-r", f"__ns:={NS}", *REMAPS]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={json.dumps(v) if isinstance(v, list) else v}"]
    return subprocess.Popen(cmd + (extra or []), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_a_graph_by_hand_ends_with_its_plant_follows_one_owner_per_gain_and_analyses_remapped(ros_env, tmp_path):
    import psutil
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    bag = tmp_path / "bag"
    run = {"duration": 8.0, "dt": 0.001}
    waits = {"wait_for_nodes": ["mcap_recorder"]}
    procs = {"mcap_recorder": by_hand("mcap_recorder", ros_env, {"output": str(bag)})}
    for n in NODES:
        procs[n] = by_hand(n, ros_env, {**run, **(waits if n != "trajectory_generator" else {})},
                           ["--log-level", "exp3.pendulum_plant:=debug"] if n == "pendulum_plant" else None)
    lines = {n: [] for n in procs}
    for n, p in procs.items():  # read every output as it comes (a full pipe would block the node)
        threading.Thread(target=lambda p=p, out=lines[n]: [out.append(x) for x in p.stdout], daemon=True).start()
    children = [psutil.Process(p.pid) for p in procs.values()]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    cli = Node("_ros2cli_4242", namespace=NS, context=ctx)  # a hidden node, as `ros2 param` makes
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(cli)

    def wait(fut, timeout=20.0):
        t0 = time.monotonic()
        while not fut.done() and time.monotonic() - t0 < timeout:
            ex.spin_once(timeout_sec=0.05)
        assert fut.done(), "no answer"
        return fut.result()

    try:
        pd = AsyncParameterClient(cli, f"{NS}/pd_controller")
        assert pd.wait_for_services(timeout_sec=60), "no parameter services of pd_controller"
        (res,) = wait(pd.set_parameters([Parameter("kp", Parameter.Type.INTEGER_ARRAY, [30, 30])])).results
        assert res.successful, res.reason
        types = wait(pd.get_parameter_types(["kp"])).types
        assert list(types) == [Parameter.Type.DOUBLE_ARRAY.value], "the declared type drifted"
        assert list(wait(pd.get_parameters(["kp"])).values[0].double_array_value) == [30.0, 30.0]
        (res,) = wait(pd.delete_parameters(["kp"])).results
        assert not res.successful and res.reason == "Static parameter cannot be undeclared", res.reason
        ff = AsyncParameterClient(cli, f"{NS}/feedforward_controller")
        assert ff.wait_for_services(timeout_sec=30)
        (res,) = wait(ff.set_parameters([Parameter("kp", value=[20.0, 20.0])])).results
        assert not res.successful and "belongs to pd_controller" in res.reason
        subs = dict(cli.get_subscriber_names_and_types_by_node("pd_controller", NS))
        assert f"{NS}/clock" in subs and "/clock" not in subs, subs  # the plant's clock, in the namespace
        procs["pendulum_plant"].wait(timeout=180)
        gone = wait_gone(children, 20)
    finally:
        ex.shutdown(timeout_sec=0.1)
        cli.destroy_node()
        rclpy.try_shutdown(context=ctx)
        outs = {}
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.wait()
        time.sleep(0.3)  # the reading threads get to the end
        for name in procs:
            outs[name] = "".join(lines[name])
            print(f"--- {name}\n{outs[name][-2000:]}")  # shown when the test fails
    assert gone is not None, f"left running after the plant: {[p.cmdline()[2] for p in alive(children)]}"
    assert all(p.returncode == 0 for p in procs.values()), {n: (p.returncode, outs[n][-500:]) for n, p in procs.items()}
    assert "run complete" in outs["pendulum_plant"] and "[DEBUG]" in outs["pendulum_plant"]
    assert "the run ended (complete): stopping (end_with_run)" in outs["pd_controller"]
    assert "Traceback" not in "".join(outs.values())
    a = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "analyze", str(bag), "--json"], env=ros_env,
                       capture_output=True, text=True, timeout=120)
    assert a.returncode == 0, a.stderr
    m = json.loads(a.stdout)
    kps = [s["gains"]["kp"] for s in m["segments"]]
    assert kps[0] == [25.0, 25.0] and kps[-1] == [30.0, 30.0], m["segments"]
    text = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "analyze", str(bag)], env=ros_env,
                          capture_output=True, text=True, timeout=120).stdout
    assert f"topics used: joint_states = {NS}/measured" in text and f"pd/effort = {NS}/pd/torque" in text, text
    assert "_ros2cli_4242" not in text, "the bag stored the parameters of the temporary node"
