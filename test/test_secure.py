"""#22: secure mode for real, on the security-enabled Fast DDS and rmw_fastrtps that scripts/build_secure.sh builds
(support/secure_env.py finds it; every test skips with one line without it). Keystores and enclaves are made by sros2's
own API from config/security/policy.xml (Enforce), in the test's ROS domain. Everything is measured from outside the
graph's processes: the run's outputs, the bag read with rosbags, /proc of the node processes, intruders and parameter
clients in processes of their own."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import secure_env
from adaptive_pendulum.deploy import security
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.graph import GRAPH, MCAP_RECORDER
from adaptive_pendulum.wire import topics as T
from foxglove_client import FoxgloveClient, port_of
from intruders import start_intruder, stop_intruder, up
from run_harness import how_it_ran, RunProcess

pytestmark = pytest.mark.timeout(300)

CRAIG = ["--scenario", "paper_craig", "--duration", "1.0"]  # 10001 samples at the paper's 0.1 ms
FAST = ["--scenario", "paper_gas_compact", "-p", "dt:=0.001"]


@pytest.fixture(scope="module")
def build() -> Path:
    return secure_env.require()


@pytest.fixture
def senv(ros_env, build) -> dict:
    """The test's environment on the secure build (no ROS_SECURITY_* yet: a participant of it has no enclave)."""
    return secure_env.environment(ros_env, build)


@pytest.fixture
def keystore(tmp_path, senv, build) -> Path:
    return secure_env.make_keystore(tmp_path / "keystore", senv, build)


def cli(args: list[str], env: dict, timeout: float = 200) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "adaptive_pendulum", *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def run(args: list[str], env: dict, timeout: float = 200) -> tuple[RunProcess, int]:
    p = RunProcess(["run", *args], env)
    try:
        return p, p.wait(timeout)
    finally:
        if p.popen.poll() is None:
            p.popen.kill()


def bag_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> [(log time, raw CDR)] with rosbags' own rosbag2 reader."""
    from rosbags.rosbag2 import Reader

    out: dict[str, list[tuple[int, bytes]]] = {}
    with Reader(bag) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, bytes(raw)))
    return out


def estimates(msgs: list[tuple[int, bytes]]) -> np.ndarray:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    return np.array([ts.deserialize_cdr(raw, T.MULTI_ARRAY_TYPE).data[1:] for _, raw in msgs])


def assert_equals_offline(out: Path, args: list[str], env: dict, tmp_path: Path) -> None:
    """metrics.json equal to `simulate`'s but for how the graph ran (timing), the bag complete, and every
    per-sample message of the bag the offline run's, byte for byte (rosbags); the estimates equal bit for bit."""
    ref = tmp_path / f"offline-{out.name}"
    s = cli(["simulate", *args, "--out", str(ref)], env)
    assert s.returncode == 0, s.stderr
    graph, offline = (json.loads((d / "metrics.json").read_text()) for d in (out, ref))
    how_it_ran(graph), graph.pop("scenario"), offline.pop("scenario")
    assert graph.get("events") is None, graph["events"]  # no held torque, no unexpected publisher, no refused input
    assert graph == offline  # exactly: no tolerance
    got, want = bag_messages(out / "bag"), bag_messages(ref / "bag")
    n = graph["samples"]
    for topic in ["/" + t for t in T.PER_SAMPLE]:
        assert len(got[topic]) == n, (topic, len(got[topic]), n)
        assert got[topic] == want[topic], topic
    sc = Scenario.load(args[args.index("--scenario") + 1], _overrides(args))
    assert np.array_equal(estimates(got["/feedforward/estimates"]), Experiment.from_scenario(sc).run().estimates)


def _overrides(args: list[str]) -> dict:
    out: dict = {}
    if "--duration" in args:
        out["duration"] = float(args[args.index("--duration") + 1])
    for i, a in enumerate(args):
        if a == "-p":
            k, v = args[i + 1].split(":=")
            out[k] = float(v)
    return out


def node_processes(r: RunProcess) -> dict[str, object]:
    """The run's node processes by node name (their module)."""
    procs = {}
    for p in r.children():
        cmd = p.cmdline()
        mod = next((c for c in cmd if c.startswith("adaptive_pendulum.nodes.")), None)
        if mod:
            procs[mod.rsplit(".", 1)[-1]] = p
    return procs


# --- the graph under Enforce ------------------------------------------------------------------------------------
def test_a_secure_run_loads_the_secure_build_and_equals_the_offline_run_bit_for_bit(tmp_path, senv, keystore, build):
    env = {**senv, "ROS_SECURITY_STRATEGY": "Permissive"}  # run --secure makes it Enforce for every process
    out = tmp_path / "graph"
    r = RunProcess(["run", *CRAIG, "--secure", str(keystore), "--out", str(out)], env)
    try:
        assert r.wait_for("progress t =", 120), r.text[-3000:]
        procs = node_processes(r)
        assert set(procs) == set(GRAPH) | {MCAP_RECORDER}, procs
        for name, p in procs.items():
            assert secure_env.secure_libraries(p.pid, build), (name, secure_env.loaded(p.pid))
            environ = p.environ()
            assert environ["ROS_SECURITY_STRATEGY"] == "Enforce" and environ["ROS_SECURITY_ENABLE"] == "true", name
            cmd = p.cmdline()
            assert cmd[cmd.index("--enclave") + 1] == security.enclave(name), cmd
        assert secure_env.secure_libraries(r.popen.pid, build)  # the bring-up's watcher: a participant too
        rc = r.wait(200)
    finally:
        if r.popen.poll() is None:
            r.popen.kill()
    assert rc == 0, r.text[-3000:]
    assert "Traceback" not in r.text and "run complete" in r.text
    stats = json.loads((out / "run_stats.json").read_text())
    assert stats["completed"] and stats["intruders"] == {} and stats["refused_parameters"] == []
    assert_equals_offline(out, CRAIG, senv, tmp_path)


def test_a_namespaced_secure_run_needs_the_policy_of_its_namespace(tmp_path, senv, keystore, build):
    args = [*FAST, "--duration", "0.5"]
    refused = cli(["run", *args, "--namespace", "/exp2", "--secure", str(keystore), "--out", str(tmp_path / "a")],
                  senv, timeout=60)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert "the permissions of trajectory_generator" in refused.stderr and "rt/exp2/desired" in refused.stderr
    assert "adaptive-pendulum policy --namespace /exp2" in refused.stderr and not (tmp_path / "a").exists()
    policy = tmp_path / "exp2.xml"
    assert cli(["policy", "--namespace", "/exp2", "-o", str(policy)], senv).returncode == 0
    ks = secure_env.make_keystore(tmp_path / "ks2", senv, build, policy)
    out = tmp_path / "b"
    r, rc = run([*args, "--namespace", "/exp2", "--secure", str(ks), "--out", str(out)], senv)
    assert rc == 0, r.text[-3000:]
    assert "/exp2/joint_states" in bag_messages(out / "bag")
    assert json.loads((out / "metrics.json").read_text())["samples"] == 501


def test_permissive_with_a_missing_enclave_is_refused_before_any_node(tmp_path, senv, keystore):
    import shutil

    shutil.rmtree(security.enclave_dir(keystore, "pd_controller"))
    env = {**senv, "ROS_SECURITY_STRATEGY": "Permissive"}
    t0 = time.monotonic()
    r = cli(["run", *FAST, "--duration", "1", "--secure", str(keystore), "--out", str(tmp_path / "out")], env, 60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "enclave /adaptive_pendulum/pd_controller lacks" in r.stderr and "Traceback" not in r.stderr
    assert time.monotonic() - t0 < 30 and not (tmp_path / "out").exists()


def test_an_enclave_the_middleware_refuses_is_named_with_its_node(tmp_path, senv, keystore, build):
    """The probe (its own enclave, every implicit endpoint of a node) is refused by Fast DDS itself when its
    permissions lack them: the line names the probe, not the plant (#22 item 1)."""
    bare = tmp_path / "bare.xml"  # the probe's profile without its services: ~/get_type_description is not allowed
    text = security.policy_xml()
    start = text.index(f'<enclave path="{security.enclave(security.PROBE)}">')
    end = text.index("</enclave>", start)
    probe = text[start:end]
    bare.write_text(text.replace(probe, probe[:probe.index("<services")] + "</profile>\n      </profiles>\n    "))
    secure_env.make_keystore(keystore, senv, build, bare)
    (security.enclave_dir(keystore, security.PROBE) / "permissions.xml").unlink()  # past the check of the xml
    r = cli(["run", *FAST, "--duration", "1", "--secure", str(keystore), "--out", str(tmp_path / "out")], senv, 90)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "refused the enclave /adaptive_pendulum/security_probe of the node security_probe" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


# --- attacks from outside ---------------------------------------------------------------------------------------
def test_an_intruder_without_an_enclave_is_not_even_matched(tmp_path, senv, keystore):
    out = tmp_path / "run"
    args = [*FAST, "--duration", "2"]
    intr = start_intruder(senv)  # the same secure libraries, no ROS_SECURITY_*: an unauthenticated participant
    try:
        assert up(intr)
        r, rc = run([*args, "--secure", str(keystore), "--out", str(out)], senv)
    finally:
        sent = stop_intruder(intr)
    assert rc == 0, r.text[-3000:]
    assert "unexpected publisher" not in r.text
    assert sent.strip().splitlines()[-1] == "intruder: sent 0", sent  # it never got a joint state to answer
    stats = json.loads((out / "run_stats.json").read_text())
    assert stats["intruders"] == {} and stats["intruders_first_s"] == {}  # the plant's GID gate never saw it
    assert "intruders" not in json.loads((out / "metrics.json").read_text()).get("events", {})
    assert_equals_offline(out, args, senv, tmp_path)


def _intruder_policy(path: Path) -> Path:
    """An enclave /intruder that may read joint_states and publish pd/decoy (and have a node's implicit endpoints),
    not pd/effort."""
    p = security.IMPLICIT
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<policy version="0.2.0">', "  <enclaves>",
             '    <enclave path="/intruder">', "      <profiles>", '        <profile ns="/" node="intruder">']
    for kind, tag, items in (("publish", "topics", p["publish"] + [DECOY]), ("subscribe", "topics",
                             p["subscribe"] + [T.JOINT_STATES]), ("reply", "services", p["reply"])):
        lines += [f'          <{tag} {kind}="ALLOW">', *[f"            <{tag[:-1]}>{x}</{tag[:-1]}>" for x in items],
                  f"          </{tag}>"]
    lines += ["        </profile>", "      </profiles>", "    </enclave>", "  </enclaves>", "</policy>"]
    path.write_text("\n".join(lines) + "\n")
    return path


DECOY = "pd/decoy"


def _refused(env: dict, **who) -> str:
    """An intruder that must not come up; what it said."""
    p = start_intruder(env, **who)
    text = p.communicate(timeout=60)[0]
    assert p.returncode != 0 and "intruder: up" not in text, text
    return text


def test_an_enclave_without_pd_effort_cannot_publish_there_and_a_taken_enclave_fails_for_another_node(
        tmp_path, senv, keystore, build):
    secure_env.make_keystore(keystore, senv, build, _intruder_policy(tmp_path / "intruder.xml"))
    env = {**senv, **security.environment(keystore)}
    ok = start_intruder(env, topic=DECOY, ros=["--enclave", "/intruder"])  # the enclave is good for what it grants
    try:
        assert up(ok)
    finally:
        stop_intruder(ok)
    text = _refused(env, ros=["--enclave", "/intruder"])  # Fast DDS refuses the writer on pd/effort
    assert "could not create data writer" in text or "create_publisher" in text, text
    # the pd_controller's own enclave taken by a node of another name: the ~/ services it makes are not granted
    text = _refused(env, ros=["--enclave", security.enclave("pd_controller")])
    assert "rq/intruder/describe_parametersRequest topic not found in allow rule" in text, text
    # the recorder's enclave, by a node named like the controller: not granted its node's services either
    _refused(env, name="pd_controller", ros=["--enclave", security.enclave(MCAP_RECORDER)])


_PARAM_CLIENT = """
import sys, time
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
rclpy.init()
node = rclpy.create_node("param_intruder")
client = AsyncParameterClient(node, sys.argv[1])
answered, deadline = 0, time.monotonic() + float(sys.argv[2])
print("param_intruder: up", flush=True)
while time.monotonic() < deadline:
    if client.wait_for_services(timeout_sec=0.2):
        fut = client.set_parameters([Parameter("kp", value=[99.0, 99.0])])
        rclpy.spin_until_future_complete(node, fut, timeout_sec=1.0)
        answered += fut.done()
    rclpy.spin_once(node, timeout_sec=0.05)
print(f"param_intruder: answered {answered}", flush=True)
"""


def outsider(env: dict, seconds: float) -> subprocess.Popen:
    """A participant without an enclave trying `ros2 param set /pd_controller kp` for `seconds`."""
    return subprocess.Popen([sys.executable, "-c", _PARAM_CLIENT, "/pd_controller", str(seconds)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_parameter_services_answer_only_inside_the_policy_and_the_live_view_works_there(tmp_path, senv, keystore):
    out = tmp_path / "run"
    r = RunProcess(["run", *FAST, "--duration", "8", "--secure", str(keystore), "--out", str(out), "--live",
                    "--live-port", "0"], senv)
    intr = None
    try:
        client = FoxgloveClient(_port(r))
        assert r.wait_for("progress t =", 120), r.text[-3000:]
        intr = outsider(senv, 6)
        deadline, values = time.monotonic() + 30, {}
        while time.monotonic() < deadline and "/pd_controller.kp" not in values:
            client.subscribe_new()
            values = client.get_parameters([], f"all{time.monotonic()}")  # the live view asks the nodes' services
            time.sleep(0.3)
        assert values["/pd_controller.kp"] == [25.0, 25.0], values
        try:
            got = client.set_parameters({"/pd_controller.kp": [30.0, 30.0]}, "kp", timeout=30.0)
        except AssertionError as exc:  # what the live view said
            raise AssertionError(f"{exc}; statuses {client.statuses[-5:]}\n{r.text[-3000:]}") from None
        assert got == {"/pd_controller.kp": [30.0, 30.0]}, (got, client.statuses[-5:])
        client.subscribe_new()  # the graph's topics reach the viewer (after the live view's VIEWER_HOLD_S)
        served = client.wait_for(lambda: len(client.messages.get("/joint_states", [])) > 0, 60.0)
        client.close()
        said = intr.communicate(timeout=30)[0]
        rc = r.wait(200)
    finally:
        if r.popen.poll() is None:
            r.popen.kill()
        if intr is not None and intr.poll() is None:
            intr.kill()
    assert "param_intruder: up" in said and "param_intruder: answered 0" in said, said
    assert rc == 0, r.text[-3000:]
    assert served, (sorted(client.messages), r.text[-3000:])  # the live view served the secure graph's data
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    kp: dict[str, list] = {}
    for _, raw in bag_messages(out / "bag")["/parameter_events"]:
        event = ts.deserialize_cdr(raw, T.PARAMETER_EVENT_TYPE)
        kp.setdefault(event.node, []).extend(p.value.double_array_value.tolist() for p in event.changed_parameters
                                             if p.name == "kp")
    # the live view's set, and never the outsider's 99 (the feedforward follows pd_controller's gains: the same)
    assert kp.get("/pd_controller") == [[30.0, 30.0]], kp
    assert kp.get("/feedforward_controller", []) in ([], [[30.0, 30.0]]), kp
    # the same outsider against the same node without security: answered (the client works; the policy kept it out)
    from graph_harness import start_node, stop

    node = {"pd_controller": start_node("pd_controller", Scenario.load("paper_gas_compact", {}).path, senv)}
    try:
        said = outsider(senv, 8).communicate(timeout=60)[0]
    finally:
        stop(node)
    assert "param_intruder: answered 0" not in said and "param_intruder: answered" in said, said


def _port(r: RunProcess, timeout: float = 90.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        port = port_of(r.text)
        if port:
            return port
        assert r.popen.poll() is None, r.text[-3000:]
        time.sleep(0.05)
    raise AssertionError(f"the live view did not say where it serves:\n{r.text[-3000:]}")


def test_the_launch_file_runs_the_secure_graph(tmp_path, senv, keystore):
    pytest.importorskip("launch_ros", reason="no launch_ros here (the PyPI wheels): the launch file is not run")
    import shutil

    if not shutil.which("ros2"):
        pytest.skip("no ros2 command here: the launch file is not run")
    out = tmp_path / "launch"
    p = subprocess.Popen(["ros2", "launch", "adaptive_pendulum", "experiment.launch.py", "scenario:=paper_craig",
                          "duration:=0.2", f"out:={out}", f"keystore:={keystore}"], env=senv,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        text = p.communicate(timeout=200)[0]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, text[-3000:]
    a = cli(["analyze", "--json", str(out / "bag")], senv)  # the launch writes the bag only
    assert a.returncode == 0, a.stderr
    (out / "metrics.json").write_text(a.stdout)
    assert_equals_offline(out, ["--scenario", "paper_craig", "--duration", "0.2"], senv, tmp_path)
