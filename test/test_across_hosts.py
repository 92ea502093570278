"""The graph on two hosts (network namespaces made by the test, joined by a veth pair): plant, trajectory generator
and recorder on A, the controllers on B, each side started by `adaptive-pendulum run --nodes`, as README "Across
machines" says, with the project's Fast DDS profile for lossy links. Packet loss is nftables on the link.
Rates against the loss-free run are measured in bench/ (tests do not time things); here: the run completes, its
estimates equal the offline run, and the bag holds every message up to the last, with its parameter snapshot."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from adaptive_pendulum.bag.reader import Bag
from netns_harness import Hosts, unavailable

WHY = unavailable()
pytestmark = [pytest.mark.timeout(300), pytest.mark.skipif(WHY is not None, reason=f"two hosts: {WHY}")]
ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "config" / "fastdds_lossy.xml"
ARGS = ["--scenario", "paper_gas_compact", "-p", "dt:=0.001"]
A_NODES = "trajectory_generator,pendulum_plant,mcap_recorder"
B_NODES = "pd_controller,feedforward_controller"


def two_host_run(ros_env, tmp_path, tag: int, *, duration: float, loss: float = 0.0, cut_at_t: float | None = None):
    """Both sides of one run; returns (A's output, B's output, A's out dir)."""
    env = {**ros_env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    cli = [sys.executable, "-m", "adaptive_pendulum", "run", *ARGS, "--duration", str(duration)]
    with Hosts(tag) as h:
        if loss:
            h.loss(loss)
        procs = {}
        for host, nodes, peer in (("B", B_NODES, "A"), ("A", A_NODES, "B")):
            procs[host] = subprocess.Popen(
                h.command(host, [*cli, "--nodes", nodes, "--out", str(tmp_path / host)]),
                env={**env, "ROS_STATIC_PEERS": h.addr[peer]}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True, start_new_session=True)
        lines: list[str] = []
        if cut_at_t is not None:  # wait until the run is under way, then take the link down for 2 s
            for line in procs["A"].stdout:
                lines.append(line)
                if "progress t =" in line and float(line.split("t = ")[1].split("/")[0]) >= cut_at_t:
                    break
            h.cut(0.0, 2.0).join()
        try:
            out_a = "".join(lines) + procs["A"].communicate(timeout=240)[0]
            out_b = procs["B"].communicate(timeout=60)[0]
        finally:
            for p in procs.values():
                if p.poll() is None:
                    os.killpg(p.pid, 9)
    assert procs["A"].returncode == 0, out_a[-3000:]
    assert procs["B"].returncode == 0, out_b[-3000:]
    return out_a, out_b, tmp_path / "A"


def offline(tmp_path, duration: float) -> dict:
    from adaptive_pendulum.app import cli

    assert cli.main(["simulate", *ARGS, "--duration", str(duration), "--out", str(tmp_path / "sim"), "--no-bag"]) == 0
    return json.loads((tmp_path / "sim" / "metrics.json").read_text())


def complete_bag(out: Path, n: int) -> None:
    """Every per-sample topic holds all n samples, the recorder lacked nothing, the snapshot is in."""
    bag = Bag(out / "bag")
    counts = {k.lstrip("/"): t.count for k, t in bag.topics.items()}
    for topic in ("joint_states", "pd/effort", "feedforward/effort", "feedforward/estimates", "joint_accelerations"):
        assert counts[topic] == n, (topic, counts)
    assert "lacks" not in (bag.metadata or {}).get("custom_data", {}), bag.metadata["custom_data"]
    params = bag.parameters()
    assert {"/pendulum_plant", "/feedforward_controller", "/pd_controller", "/trajectory_generator"} <= set(params)


@pytest.mark.parametrize("loss", [0.0, 5.0, 20.0])
def test_lockstep_across_a_lossy_link_completes_equal_to_the_offline_run(ros_env, tmp_path, loss):
    duration = 1.0 if loss >= 20 else 2.0
    out_a, out_b, out = two_host_run(ros_env, tmp_path, 40 + int(loss), duration=duration, loss=loss)
    m = json.loads((out / "metrics.json").read_text())
    ref = offline(tmp_path, duration)
    assert m["parameters"] == ref["parameters"] and m["stopped_early"] is None
    complete_bag(out, round(duration / 0.001) + 1)
    stats_b = json.loads((tmp_path / "B" / "run_stats.json").read_text())
    assert stats_b["completed"] and stats_b["nodes"] == B_NODES.split(",")  # B ended on A's end-of-run report


def test_a_two_second_link_cut_pauses_the_run_and_it_resumes(ros_env, tmp_path):
    out_a, _, out = two_host_run(ros_env, tmp_path, 60, duration=6.0, cut_at_t=1.0)
    warned = [line for line in out_a.splitlines() if "waiting" in line and "for sample" in line]
    assert warned and all("/pd/effort" in w or "/feedforward/effort" in w for w in warned), out_a[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["parameters"] == offline(tmp_path, 6.0)["parameters"] and m["stopped_early"] is None
    complete_bag(out, 6001)
    time.sleep(0.1)
