"""`adaptive-pendulum run` off the happy path, driven from outside as users, CI runners and ROS tools do: real
signals to the real process (then the process table is checked), a node killed, a node paused, a live law switch
through the parameter service, runs repeated, errors."""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest

from adaptive_pendulum.app.bringup import STOP_S
from adaptive_pendulum.bag.reader import Bag
from run_harness import RunProcess, alive, run_pausing, wait_gone

pytestmark = pytest.mark.timeout(240)

FAST = ["--scenario", "paper_gas_compact", "-p", "dt:=0.001"]


def _independent_read(bag) -> int:
    """Every message of the bag through rosbags' own reader (strict CDR); returns the count."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    n = 0
    with Reader(bag) as r:
        for conn, _, raw in r.messages():
            ts.deserialize_cdr(raw, conn.msgtype)
            n += 1
    return n


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_a_signal_stops_every_node_and_keeps_a_complete_bag_and_metrics(ros_env, tmp_path, sig):
    out = tmp_path / "run"
    run = RunProcess(["run", *FAST, "--duration", "60", "--out", str(out)], ros_env)
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        children = run.children()
        assert len(children) >= 5, [c.cmdline() for c in children]  # recorder, generator, pd, feedforward, plant
        t0 = time.monotonic()
        run.popen.send_signal(sig)
        gone = wait_gone(children, 10)
        rc = run.wait(30)
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
    # every node ends on the SIGINT the bring-up sends it (within STOP_S; more is killed, and named), on a loaded
    # machine a little after the signal itself
    assert gone is not None and gone < STOP_S + 2.0, f"left after the signal: {[p.cmdline() for p in alive(children)]}"
    assert "did not stop within" not in run.text, run.text[-3000:]
    assert not alive(children), "orphans"
    assert rc == 128 + sig, run.text[-3000:]
    assert time.monotonic() - t0 < 20
    assert "Traceback" not in run.text and "Error occurred" not in run.text, run.text[-3000:]
    bag = Bag(out / "bag")
    assert bag.contents.complete and (out / "bag" / "metadata.yaml").is_file()
    assert _independent_read(out / "bag") == sum(t.count for t in bag.topics.values())
    m = json.loads((out / "metrics.json").read_text())
    stop = m["stopped_early"]
    assert sig.name in stop["reason"] and 0 < stop["at_s"] < 60 and m["diverged_at_s"] is None
    assert m["samples"] == round(stop["at_s"] / 0.001) + 1
    assert bag.topics["/joint_states"].count >= m["samples"]  # every sample up to the stop is in the bag
    stats = json.loads((out / "run_stats.json").read_text())
    assert stats["stopped_early"]["reason"] == stop["reason"] and not stats["completed"]


def test_a_killed_node_stops_the_run_named_and_its_bag_analyses_to_the_last_sample(ros_env, tmp_path):
    out = tmp_path / "run"
    run = RunProcess(["run", *FAST, "--duration", "60", "--out", str(out)], ros_env)
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        children = run.children()
        run.child("nodes.pd_controller").kill()
        t0 = time.monotonic()
        rc = run.wait(30)
        elapsed = time.monotonic() - t0
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
    # the bring-up stopped the run on the death (the plant's SIGINT), not the plant's step_timeout (10 s, "no
    # contribution"); the time also holds the recorder's drain and the analysis (CI, loaded: 11.2 s in all)
    assert rc == 1 and elapsed < 30, run.text[-3000:]
    assert "SIGINT received" in run.text and "no contribution" not in run.text, run.text[-3000:]
    assert "pd_controller" in run.text and "SIGKILL" in run.text and "Traceback" not in run.text
    assert not alive(children)
    m = json.loads((out / "metrics.json").read_text())
    assert "pd_controller" in m["stopped_early"]["reason"] and m["diverged_at_s"] is None
    from adaptive_pendulum.app import cli

    assert cli.main(["analyze", str(out / "bag")]) == 0


def test_a_paused_controller_is_a_stall_named_in_metrics(ros_env, tmp_path):
    """Whatever brakes the lockstep is named (#19): pd_controller frozen for 1.5 s is one stall, when, how long, for
    whom, in run_stats.json and metrics.json; the run completes and equals nothing less than the offline one. The
    frozen node is named; feedforward_controller may be named beside it (CI: the frozen process's shared-memory
    port can hold the plant's publish of the sample both controllers read, doc/running.md)."""
    out = tmp_path / "run"
    run, rc = run_pausing(["run", *FAST, "--duration", "4", "--out", str(out)], ros_env, "nodes.pd_controller", 1.5)
    assert rc == 0, run.text[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    stalls = m["events"]["stalls"]
    long = [s for s in stalls["stalls"] if s["wait_s"] >= 1.0]
    assert long and "pd_controller" in long[0]["waiting_for"] and long[0]["wait_s"] < 5.0, stalls
    assert set(long[0]["waiting_for"]) <= {"pd_controller", "feedforward_controller"}, stalls
    assert json.loads((out / "run_stats.json").read_text())["stalls"]["count"] == stalls["count"]


def test_composed_stops_on_sigint_within_2_s_with_a_complete_bag_and_metrics(ros_env, tmp_path):
    """The one-process graph yields to signals while stepping (#19): SIGINT ends it within 2 s, bag and metrics
    whole; it reports progress as the separate graph does."""
    out = tmp_path / "run"
    run = RunProcess(["run", *FAST, "--duration", "600", "--composed", "--out", str(out)], ros_env)
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        time.sleep(2.5)
        assert run.text.count("progress t =") >= 2, "composed: progress about once a second"
        children = run.children()
        t0 = time.monotonic()
        run.popen.send_signal(signal.SIGINT)
        gone = wait_gone(children, 10)
        rc = run.wait(30)
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
    # 2 s on a quiet machine (README, Real time); the bound leaves room for a loaded CI runner, and is far below the
    # 5 s after which the bring-up used to kill a composed graph that never saw the signal
    assert gone is not None and gone < 4.0, f"the composed graph took {gone} s to stop"
    assert rc == 130 and time.monotonic() - t0 < 10, run.text[-3000:]
    assert "did not stop" not in run.text and "truncated" not in run.text, run.text[-3000:]
    bag = Bag(out / "bag")
    assert bag.contents.complete and _independent_read(out / "bag") == sum(t.count for t in bag.topics.values())
    m = json.loads((out / "metrics.json").read_text())
    assert m["stopped_early"] and "SIGINT" in m["stopped_early"]["reason"]


def test_a_paused_controller_with_on_timeout_hold_is_counted_everywhere(ros_env, tmp_path, capsys):
    out = tmp_path / "run"
    run, rc = run_pausing(["run", *FAST, "--duration", "4", "-p", "on_timeout:=hold", "-p", "step_timeout:=0.3",
                           "--out", str(out)], ros_env, "nodes.pd_controller", 1.5)
    assert rc == 0, run.text[-3000:]
    held = json.loads((out / "run_stats.json").read_text())["held"]
    assert set(held) == {"pd/effort"} and held["pd/effort"] >= 2
    m = json.loads((out / "metrics.json").read_text())
    assert m["events"]["held"]["samples"] == held and m["stopped_early"] is None
    from adaptive_pendulum.app import cli

    capsys.readouterr()
    assert cli.main(["analyze", str(out / "bag")]) == 0
    assert "held" in capsys.readouterr().out


def test_a_live_law_switch_is_a_run_of_segments(ros_env, tmp_path, capsys):
    """gas_compact -> delta (the layout changes: 4 estimates -> 8 weights) -> craig, through the parameter service."""
    from graph_harness import Watcher

    out = tmp_path / "run"
    eta = "delta.eta:=[0.004, 0.004, 0.004, 0.004, 0.004, 0.004, 0.004, 0.004]"  # stable at 1 ms (paper-notes #17)
    run = RunProcess(["run", *FAST, "-p", eta, "--duration", "20", "--out", str(out)], ros_env)
    w = Watcher(ros_env, 1e-3, data="none")  # parameters and reports only
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        for law in ("delta", "craig"):
            assert w.set_params("feedforward_controller", {"learning_law": law})[0].successful
            assert w.wait_for(lambda: any(r.values.get("law") == law for r in list(w.reports)), 30), law
            time.sleep(1.0)
        rc = run.wait(120)
    finally:
        w.close()
        if run.popen.poll() is None:
            run.popen.kill()
    assert rc == 0, run.text[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    segs = m["segments"]
    assert [s["law"] for s in segs] == ["gas_compact", "delta", "craig"], segs
    assert segs[0]["start_s"] == 0.0 and segs[-1]["end_s"] == 20.0
    assert all(abs(a["end_s"] + 0.001 - b["start_s"]) < 1e-9 for a, b in zip(segs, segs[1:]))
    assert [len(s["labels"]) for s in segs] == [4, 8, 4] and segs[1]["gains"]["delta.eta"] == [0.004] * 8
    assert set(m["parameters"]) == {"I1", "I2", "b", "k"} and m["law"] == "gas_compact -> delta -> craig"
    from adaptive_pendulum.app import cli

    capsys.readouterr()
    assert cli.main(["analyze", str(out / "bag")]) == 0
    text = capsys.readouterr().out
    assert "gas_compact -> delta -> craig" in text and text.count("law delta") >= 1
    assert cli.main(["plot", str(out / "bag"), "--out", str(tmp_path / "fig")]) == 0
    from adaptive_pendulum.bag.analysis import load
    from adaptive_pendulum.bag.plots import title_of

    r = load(out / "bag")
    assert [x for x, _ in r.switches] == [segs[1]["start_s"], segs[2]["start_s"]]
    assert "delta rule" in title_of(r) and "Adaptive controller" in title_of(r)


def test_composed_records_its_scenario_and_prints_progress(ros_env, tmp_path):
    out = tmp_path / "run"
    run = RunProcess(["run", *FAST, "--duration", "2", "--composed", "--out", str(out)], ros_env)
    rc = run.wait(120)
    assert rc == 0, run.text[-3000:]
    assert "progress t =" in run.text
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "paper_gas_compact"
    assert Bag(out / "bag").scenario == "paper_gas_compact"


def test_runs_repeat_without_out_and_an_existing_out_needs_overwrite(ros_env, tmp_path):
    dirs = []
    for _ in range(2):
        run = RunProcess(["run", *FAST, "--duration", "0.05", "--composed"], ros_env, cwd=tmp_path)
        assert run.wait(120) == 0, run.text[-3000:]
        dirs = sorted((tmp_path / "runs").iterdir())
    assert len(dirs) == 2 and all(d.name.startswith("paper_gas_compact-") for d in dirs)
    assert all((d / "metrics.json").is_file() and (d / "bag" / "metadata.yaml").is_file() for d in dirs)
    again = RunProcess(["run", *FAST, "--duration", "0.05", "--composed", "--out", str(dirs[0])], ros_env)
    assert again.wait(60) == 2
    assert "exists already" in again.text and "--overwrite" in again.text and "Traceback" not in again.text
    assert len([x for x in "".join(again.err).splitlines() if x.strip()]) == 1
    over = RunProcess(["run", *FAST, "--duration", "0.05", "--composed", "--out", str(dirs[0]), "--overwrite"], ros_env)
    assert over.wait(120) == 0, over.text[-3000:]


def test_errors_bad_input_is_one_line_a_bug_is_a_traceback_a_closed_pipe_is_quiet(tmp_path, monkeypatch, capsys):
    import subprocess
    import sys

    from adaptive_pendulum.app import cli

    # every command is there, whatever imports
    p = cli.build_parser()
    names = set(next(a for a in p._actions if a.dest == "command").choices)
    assert {"simulate", "run", "paper", "analyze", "plot", "compare", "replay", "parameters"} <= names
    # bad input: exit 2, one line
    assert cli.main(["simulate", "--scenario", "nope", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope" in err
    assert cli.main(["simulate", "-p", "dt=0.001", "--out", str(tmp_path / "y")]) == 2
    assert "NAME:=VALUE" in capsys.readouterr().err
    # a bug: not hidden as bad input
    monkeypatch.setattr(cli.verb("parameters"), "main", lambda args: {}["missing"])
    with pytest.raises(KeyError):
        cli.main(["parameters"])
    monkeypatch.undo()
    # a closed pipe: no traceback, no "Broken pipe"
    sim = tmp_path / "sim"
    assert cli.main(["simulate", "--duration", "0.2", "--out", str(sim)]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "adaptive_pendulum", "analyze", str(sim / "bag"), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader is gone before a byte is written
    err = proc.stderr.read()
    assert (proc.wait(60) in (0, 141) and "Traceback" not in err and "Broken pipe" not in err
            and "Errno 32" not in err), err


def test_offline_runs_write_only_finite_json(tmp_path):
    """A diverging offline run: null where a value does not exist, never NaN (json.loads would accept NaN)."""
    from adaptive_pendulum.app import cli

    scenario = tmp_path / "delta_1ms.yaml"
    scenario.write_text("/**:\n  ros__parameters:\n    dt: 0.001\n    duration: 2.0\n    learning_law: delta\n")
    assert cli.main(["simulate", "--scenario", str(scenario), "--out", str(tmp_path / "out")]) == 1

    def no_nan(x):
        raise AssertionError(f"{x} in metrics.json")
    m = json.loads((tmp_path / "out" / "metrics.json").read_text(), parse_constant=no_nan)
    assert m["diverged_at_s"] is not None and m["samples"] == round(m["diverged_at_s"] / 0.001)
    assert np.isfinite(m["parameters"]["I1"]["final"])


@pytest.mark.parametrize("content, words", [
    (None, "no such file"),
    ('<?xml version="1.0"?>\n<dds><profiles><participant profile_name="p">\n', "not well-formed XML"),
    ("<profile/>\n", "root element <profile>"),
], ids=["missing", "truncated", "not-a-profile"])
def test_a_bad_fast_dds_profile_is_refused_in_one_line_before_any_process(ros_env, tmp_path, content, words):
    """Fast DDS itself logs a bad profile and carries on with its defaults: the lossy-link settings would be lost."""
    import subprocess
    import sys

    profile = tmp_path / "profile.xml"
    if content is not None:
        profile.write_text(content)
    env = {**ros_env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(profile)}
    run = RunProcess(["run", *FAST, "--duration", "0.05", "--out", str(tmp_path / "run")], env)
    rc = run.wait(60)
    lines = run.text.strip().splitlines()
    assert rc == 2 and len(lines) == 1, run.text
    assert f"FASTRTPS_DEFAULT_PROFILES_FILE={profile}" in lines[0] and words in lines[0], lines
    assert not (tmp_path / "run").exists()  # no process started, nothing written
    node = subprocess.run([sys.executable, "-m", "adaptive_pendulum.nodes.pd_controller"], env=env,
                          capture_output=True, text=True, timeout=60)  # a node started alone (ros2 run) too
    assert node.returncode == 2 and node.stdout == "", node
    assert node.stderr.strip().count("\n") == 0 and words in node.stderr, node.stderr
