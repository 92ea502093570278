"""Bags of the ROS graph: `adaptive-pendulum run` records everything and analyses to simulate's numbers; replay."""

from __future__ import annotations

import json
import math
import subprocess
import sys

from test_bag_recorder import _recorder, _stop, _wait_ready

from adaptive_pendulum.bag.analysis import metrics_from_bag
from adaptive_pendulum.bag.reader import Bag
from adaptive_pendulum.wire import status
from run_harness import how_it_ran

PY = sys.executable


def _cli(env, *args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "adaptive_pendulum", *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_graph_run_bag_has_every_message_and_analyses_like_simulate(ros_env, tmp_path):
    from adaptive_pendulum.core.params.scenario import Scenario

    r = _cli(ros_env, "run", "--scenario", "paper_craig", "--duration", "0.3", "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr[-2000:]
    s = _cli(ros_env, "simulate", "--scenario", "paper_craig", "--duration", "0.3", "--out", str(tmp_path / "sim"))
    assert s.returncode == 0, s.stderr
    sc = Scenario.load("paper_craig", {"duration": 0.3})
    n = 3001
    block, every = sc.node_values("trajectory_generator")["block_size"], sc.node_values("pendulum_plant")["clock_every"]
    bag = Bag(tmp_path / "run" / "bag")
    counts = {k: t.count for k, t in bag.topics.items()}
    # the reports: progress about once a wall second, so their number varies; the end-of-run report is the last
    ends = [r for r in bag.reports() if r.kind == "run" and r.values["state"] != "running"]
    assert [(r.node, r.values["state"], r.values["completed"]) for r in ends] == [("pendulum_plant", "complete", n)]
    assert {k: v for k, v in counts.items() if k not in ("/parameter_events", "/diagnostics")
            and (v or k != "/feedforward/lyapunov")} == {
        "/joint_states": n, "/pd/effort": n, "/feedforward/effort": n, "/feedforward/estimates": n,
        "/joint_accelerations": n, "/desired": math.ceil(n / block), "/clock": math.ceil(n / every),
        "/feedforward/excitation": n // 1000}  # (50) at 10 Hz, Craig's W (42); Craig has no V of (20)
    from adaptive_pendulum.bag.analysis import load

    live, sim = load(tmp_path / "run" / "bag"), load(tmp_path / "sim" / "bag")
    k, rows, labels = live.monitored["feedforward/excitation"]
    assert labels == ("min_eigenvalue", "I1", "I2", "b", "k") and k.tolist() == [999, 1999, 2999]
    assert (rows == sim.monitored["feedforward/excitation"][1]).all()  # the node's rows are the offline ones
    graph = metrics_from_bag(tmp_path / "run" / "bag")
    offline = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    assert how_it_ran(graph)["sync"] == "lockstep"  # how the graph ran; the offline loop has no such thing
    assert {**graph, "scenario": offline["scenario"]} == offline
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["parameters"] == offline["parameters"]


def test_replay_feeds_a_subscriber_the_recorded_messages(ros_env, tmp_path):
    s = _cli(ros_env, "simulate", "--scenario", "paper_gas_neural", "--duration", "0.1", "--out", str(tmp_path / "sim"))
    assert s.returncode == 0, s.stderr
    src = Bag(tmp_path / "sim" / "bag")
    # everything, as fast as possible, into the recorder
    out = tmp_path / "again"
    rec = _recorder(ros_env, out)
    _wait_ready(rec, out)
    p = _cli(ros_env, "replay", str(tmp_path / "sim" / "bag"), "--rate", "0", "--wait-for-subscribers", "1",
             timeout=120)
    assert p.returncode == 0, p.stderr
    _, err = _stop(rec)
    assert rec.returncode == 0, err
    again = Bag(out)
    for name, t in src.topics.items():
        if name == "/parameter_events":
            continue
        got = again.topics[name]
        mine = [(t_ns, bytes(m)) for t_ns, m in zip(got.log_ns.tolist(), (m for _, m in got.messages()))]
        if name == "/diagnostics":  # beside the replayed reports: the player's and the recorder's own (lifecycle)
            mine = [(t_ns, m) for t_ns, m in mine
                    if not {r.node for r in status.decode(m)} & {"bag_player", "mcap_recorder"}]
        assert len(mine) == t.count, name
        assert [m for _, m in mine] == [bytes(m) for _, m in t.messages()], name
        assert [t_ns for t_ns, _ in mine] == t.log_ns.tolist(), name
    assert metrics_from_bag(out)["parameters"] == metrics_from_bag(tmp_path / "sim" / "bag")["parameters"]
    # a selection from an offset at a rate: only those messages, and a /clock synthesised from the log times
    out2 = tmp_path / "part"
    rec = _recorder(ros_env, out2, "-p", 'topics:=["joint_states", "/clock"]')
    _wait_ready(rec, out2)
    p = _cli(ros_env, "replay", str(tmp_path / "sim" / "bag"), "--rate", "2", "--topics", "/joint_states",
             "--start-offset", "0.05", "--wait-for-subscribers", "1", timeout=120)
    assert p.returncode == 0, p.stderr
    _stop(rec)
    part = Bag(out2)
    want = [t for t in src.topics["/joint_states"].log_ns.tolist() if t >= 50_000_000]
    assert part.topics["/joint_states"].log_ns.tolist() == want
    assert sorted(part.topics["/clock"].log_ns.tolist()) == want


def test_replay_bad_input(ros_env, tmp_path):
    p = _cli(ros_env, "replay", str(tmp_path / "missing"), "--rate", "0")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "does not exist" in p.stderr, p.stderr
    s = _cli(ros_env, "simulate", "--scenario", "paper_craig", "--duration", "0.01", "--out", str(tmp_path / "sim"))
    assert s.returncode == 0
    p = _cli(ros_env, "replay", str(tmp_path / "sim" / "bag"), "--topics", "/nothing_here")
    assert p.returncode == 2 and "none of the topics /nothing_here" in p.stderr, p.stderr


def test_player_qos_never_overwrites_an_unacknowledged_sample():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from adaptive_pendulum.bag.writer import qos_entry
    from adaptive_pendulum.nodes.bag_player import player_qos as _qos

    stream = _qos([qos_entry(history="keep_last", depth=1000)])
    assert (stream.reliability, stream.durability, stream.history) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_ALL)
    latched = _qos([qos_entry(durability="transient_local", depth=36)])
    assert ((latched.durability, latched.history, latched.depth)
            == (DurabilityPolicy.TRANSIENT_LOCAL, HistoryPolicy.KEEP_LAST, 1000))
    lossy = _qos([qos_entry(reliability="best_effort"), qos_entry()])
    assert (lossy.reliability, lossy.history) == (ReliabilityPolicy.BEST_EFFORT, HistoryPolicy.KEEP_LAST)
