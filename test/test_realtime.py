"""sync realtime: the plant ticks on absolute wall-clock deadlines, applies the newest contributions (zero-order
hold), never waits, and counts late and missed contributions (timing in metrics.json, run_stats.json, the bag)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from adaptive_pendulum.app import cli
from adaptive_pendulum.core.params import build as config
from adaptive_pendulum.core.params.scenario import Scenario
from run_harness import RunProcess, run_pausing

pytestmark = pytest.mark.timeout(240)


def test_realtime_with_every_contribution_on_time_gives_the_lockstep_numbers(ros_env, tmp_path):
    args = ["--scenario", "paper_gas_compact", "-p", "dt:=0.02", "--duration", "2.0"]  # 50 Hz: latency << dt
    run = RunProcess(["run", *args, "--sync", "realtime", "--out", str(tmp_path / "rt")], ros_env)
    assert run.wait(120) == 0, run.text[-3000:]
    m = json.loads((tmp_path / "rt" / "metrics.json").read_text())
    t = m["timing"]
    assert t["sync"] == "realtime" and t["ticks"] == 101 and m["samples"] == 101
    stats = json.loads((tmp_path / "rt" / "run_stats.json").read_text())
    assert abs(stats["real_time_factor"] - 1.0) < 0.05, stats["real_time_factor"]  # ticks on the wall clock
    assert stats["timing"] == t
    # whatever the load: each tick integrated exactly the torque it applied (joint_states k+1 carries it)
    x, u = states_and_held_torques(tmp_path / "rt" / "bag")
    plant = config.plant_from(Scenario.load("paper_gas_compact", {"dt": 0.02}).node_values("pendulum_plant"))
    assert np.allclose(x[1:], x[:-1] @ plant.ad.T + u[1:] @ plant.bd.T, rtol=0, atol=1e-10)
    missed = sum(t["missed"].values())
    assert missed <= 0.1 * 2 * t["ticks"], t  # 50 Hz leaves 20 ms for each reply: a miss takes a stall (busy machine)
    if missed == 0:  # every contribution on time: the lockstep numbers, exactly
        assert cli.main(["simulate", *args, "--out", str(tmp_path / "sim"), "--no-bag"]) == 0
        assert m["parameters"] == json.loads((tmp_path / "sim" / "metrics.json").read_text())["parameters"]


def states_and_held_torques(bag_dir):
    """joint_states of a bag in sample order: the states x_k and the torque u held over [t_{k-1}, t_k)."""
    from adaptive_pendulum.bag.reader import Bag
    from adaptive_pendulum.wire import cdr

    js = Bag(bag_dir).topics["/joint_states"]
    d = cdr.decode_joint_states(js.sizes, js.blob, js.name)
    order = np.argsort(d.stamp_ns)
    x = np.hstack([d.arrays["position"], d.arrays["velocity"]])[order]
    return x, d.arrays["effort"][order]


def test_realtime_never_waits_for_a_paused_controller_and_counts_what_it_missed(ros_env, tmp_path):
    args = ["--scenario", "paper_gas_compact", "-p", "dt:=0.01", "--duration", "4.0", "--sync", "realtime",
            "-p", "on_overload:=warn"]  # half a second without pd: overload (#19), here warned about and recorded
    run, rc = run_pausing(["run", *args, "--out", str(tmp_path / "rt")], ros_env, "nodes.pd_controller", 0.5,
                          after=0.5)
    assert rc == 0, run.text[-3000:]
    assert "overload at t =" in run.text and "going on (on_overload warn)" in run.text, run.text[-3000:]
    m = json.loads((tmp_path / "rt" / "metrics.json").read_text())
    t = m["timing"]
    assert t["ticks"] == 401 and m["samples"] == 401 and m["stopped_early"] is None
    assert t["missed"]["pd/effort"] >= 30 and t["late"]["pd/effort"] >= 30, t  # 0.5 s at 10 ms: about 50 ticks
    assert t["age_max"] >= 30 and t["missed"]["feedforward/effort"] < t["missed"]["pd/effort"], t
    stats = json.loads((tmp_path / "rt" / "run_stats.json").read_text())
    assert abs(stats["real_time_factor"] - 1.0) < 0.05, stats  # the plant did not wait


def test_overload_is_named_and_stops_the_run_by_default(ros_env, tmp_path, capsys):
    """A controller frozen for a second in realtime: most ticks apply no fresh torque. The run does not pass for a
    result (#19): one line names the overload and its likely cause, run_stats and metrics.json record it, analyze
    prints it, exit 1."""
    out = tmp_path / "rt"
    args = ["--scenario", "paper_gas_compact", "-p", "dt:=0.01", "--duration", "6.0", "--sync", "realtime"]
    run, rc = run_pausing(["run", *args, "--out", str(out)], ros_env, "nodes.pd_controller", 1.5, after=0.5)
    assert rc == 1, run.text[-3000:]
    assert "overload at t =" in run.text and "CPU busy? realtime_priority" in run.text, run.text[-3000:]
    stats = json.loads((out / "run_stats.json").read_text())
    assert stats["state"] == "failed" and stats["overload"]["seconds"] == 1, stats
    m = json.loads((out / "metrics.json").read_text())
    assert m["events"]["overload"]["worst_late_fraction"] > 0.2 and "overload" in m["stopped_early"]["reason"]
    capsys.readouterr()
    cli.main(["analyze", str(out / "bag")])
    assert "OVERLOAD" in capsys.readouterr().out


def test_realtime_runs_the_plant_and_controllers_at_sched_fifo_and_the_recorder_not(ros_env, tmp_path):
    """realtime_priority (default 50): every thread of the plant and the controllers at SCHED_FIFO where the OS
    permits (a warning where not), the recorder at normal priority (#19); the 1 kHz run completes."""
    import os

    run = RunProcess(["run", "--scenario", "paper_gas_compact", "-p", "dt:=0.001", "--duration", "3.0", "--sync",
                      "realtime", "-p", "on_overload:=warn", "--out", str(tmp_path / "rt")], ros_env)
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        policies = {}
        for p in run.children():
            name = next((m for m in ("pendulum_plant", "pd_controller", "feedforward_controller", "mcap_recorder")
                         if m in " ".join(p.cmdline())), None)
            if name:
                policies[name] = {os.sched_getscheduler(t.id) for t in p.threads()}
        assert run.wait(120) == 0, run.text[-3000:]
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
    if "the OS refused" in run.text:
        pytest.skip("SCHED_FIFO not permitted here (the nodes said so in one line)")
    for name in ("pendulum_plant", "pd_controller", "feedforward_controller"):
        assert policies[name] == {os.SCHED_FIFO}, (name, policies)
    assert os.SCHED_FIFO not in policies["mcap_recorder"], policies


def test_realtime_bad_input_is_one_line(ros_env, tmp_path, capsys):
    r = RunProcess(["run", "--scenario", "paper_craig", "-p", "dt:=0.00005", "--sync", "realtime",
                    "--out", str(tmp_path / "x")], ros_env)
    assert r.wait(60) == 2 and "sync realtime" in r.text and "Traceback" not in r.text
    assert len([x for x in "".join(r.err).splitlines() if x.strip()]) == 1
    assert cli.main(["simulate", "-p", "sync:=realtime", "--out", str(tmp_path / "y")]) == 2
    assert "lockstep" in capsys.readouterr().err
    assert cli.main(["simulate", "-p", "sync:=sometimes", "--out", str(tmp_path / "z")]) == 2
    assert "lockstep, realtime" in capsys.readouterr().err
