"""Trajectory segments as data (sines, hold, samples) in every mode: the graph as separate processes and composed,
the recorded bag (analyze names the trajectory, plot draws it), the nodes' parameter services, and bad segment
parameters refused by a node process before it steps."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.params.scenario import Scenario
from graph_harness import NODES, RECORDER, Watcher, bag_samples, start_node, start_recorder, stop
from run_harness import how_it_ran

pytestmark = pytest.mark.timeout(240)
DT = 1e-3


def mixed_scenario(tmp_path, duration: float = 0.6) -> str:
    """sines (two frequencies per joint) -> hold -> a CSV of samples, GAS law (45), dt = 1 ms."""
    t = np.arange(0.0, duration + 0.051, 0.01) + 0.3
    np.savetxt(tmp_path / "late.csv", np.column_stack([t, 0.2 * np.sin(3 * t), 0.5 - 0.1 * np.cos(2 * t)]),
               delimiter=",", header="t,th1,th2", comments="")
    p = tmp_path / "mixed.yaml"
    p.write_text(f"""/**:
  ros__parameters:
    dt: {DT}
    duration: {duration}
    trajectory:
      types: [sines, hold, samples]
      starts: [0.0, 0.2, 0.4]
      segment1:
        offsets: [0.0, 0.5]
        joint1:
          amplitudes: [1.4, -0.6]
          frequencies: [3.0, 7.0]
          phases: [0.0, 0.0]
        joint2:
          amplitudes: [1.0, -0.5]
          frequencies: [2.0, 5.0]
          phases: [1.5707963267948966, 1.5707963267948966]
      segment2:
        angles: [0.3, 0.8]
      segment3:
        file: {tmp_path / "late.csv"}
    learning_law: gas_neural
""")
    return str(p)


def test_separate_processes_equal_simulate_and_serve_the_segment_parameters(ros_env, tmp_path):
    f = mixed_scenario(tmp_path)
    w = Watcher(ros_env, DT, data="none", ready=False)  # the plant starts once the questions below are asked
    procs = {"mcap_recorder": start_recorder(tmp_path / "bag", f, ros_env)}
    procs.update({n: start_node(n, f, ros_env, {"wait_for_nodes": ["mcap_recorder", "test_watcher"]}
                                if n == "pendulum_plant" else RECORDER if n != "trajectory_generator" else {})
                  for n in NODES})
    try:
        # the generator declared the segment parameters from the table (descriptors) with the file's values
        got = w.get_params("trajectory_generator", ["trajectory.segment1.joint1.frequencies",
                                                    "trajectory.segment2.angles", "trajectory.segment3.file"])
        assert got == {"trajectory.segment1.joint1.frequencies": [3.0, 7.0], "trajectory.segment2.angles": [0.3, 0.8],
                       "trajectory.segment3.file": str(tmp_path / "late.csv")}
        desc = w._wait(w.client("trajectory_generator").describe_parameters(
            ["trajectory.segment1.joint1.frequencies", "trajectory.segment3.file"]), 10, "describe").descriptors
        ro = "read-only while configured"  # managed (#25): settable again after cleanup, so not rclpy's read_only
        assert ro in desc[0].additional_constraints and "angular frequency" in desc[0].description
        assert ">= 0" in desc[0].additional_constraints and "required" in desc[0].additional_constraints
        assert ro in desc[1].additional_constraints and "CSV" in desc[1].description
        res = w.set_params("trajectory_generator", {"trajectory.segment2.angles": [0.0, 0.0]})
        assert not res[0].successful and "read-only" in res[0].reason
        w.send_ready()
        procs["pendulum_plant"].wait(timeout=120)
        procs["mcap_recorder"].wait(timeout=30)
    finally:
        out = stop(procs)
        w.close()
    assert procs["pendulum_plant"].returncode == 0, out
    ref = Experiment.from_scenario(Scenario.load(f)).run().estimates
    estimates, _, _ = bag_samples(tmp_path / "bag")
    assert sorted(estimates) == list(range(len(ref)))
    est = np.array([estimates[k][1] for k in range(len(ref))])
    assert np.max(np.abs(est - ref)) <= 1e-9 and np.any(np.abs(est[-1] - est[0]) > 1e-6)
    # the generator warned about both joins (sines -> hold at 0.2 s, hold -> file at 0.4 s), the plant did not
    warned = [line for line in out["trajectory_generator"].splitlines() if "trajectory join" in line]
    assert len(warned) == 2 and "t = 0.2 s" in warned[0] and "t = 0.4 s" in warned[1], out["trajectory_generator"]
    assert "WARN" in warned[0] and "trajectory join" not in out["pendulum_plant"]


def _cli(env, *args, timeout=240):
    return subprocess.run([sys.executable, "-m", "adaptive_pendulum", *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_composed_run_bag_names_the_trajectory_and_plots_it(ros_env, tmp_path):
    f = mixed_scenario(tmp_path)
    r = _cli(ros_env, "run", "--composed", "--scenario", f, "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stderr.count("trajectory join at") == 2, r.stderr  # the generator's warnings reach the user
    s = _cli(ros_env, "simulate", "--scenario", f, "--out", str(tmp_path / "sim"))
    assert s.returncode == 0, s.stderr
    graph, offline = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("run", "sim"))
    assert how_it_ran(graph)["sync"] == "lockstep"  # how the graph ran; the offline loop has no such thing
    assert graph == offline  # estimates, tracking and the trajectory itself
    assert [seg["type"] for seg in graph["trajectory"]] == ["sines", "hold", "samples"]
    assert graph["trajectory"][2]["parameters"] == {"file": str(tmp_path / "late.csv")}
    a = _cli(ros_env, "analyze", str(tmp_path / "run" / "bag"))
    assert a.returncode == 0, a.stderr
    lines = [line for line in a.stdout.splitlines() if line.startswith("trajectory")]
    assert lines[:3] == [
        "trajectory segment 1 from 0 s: sines: th1d = 1.4 sin(3 t) - 0.6 sin(7 t); "
        "th2d = 0.5 + sin(2 t + 1.571) - 0.5 sin(5 t + 1.571)",
        "trajectory segment 2 from 0.2 s: hold: th1d = 0.3; th2d = 0.8",
        f"trajectory segment 3 from 0.4 s: samples: file {tmp_path / 'late.csv'}"], a.stdout
    assert len(lines) == 5 and all("discontinuous" in x for x in lines[3:]), a.stdout
    p = _cli(ros_env, "plot", str(tmp_path / "run" / "bag"), "--out", str(tmp_path / "figs"))
    assert p.returncode == 0 and (tmp_path / "figs" / "angles.png").stat().st_size > 10_000, p.stderr


@pytest.mark.parametrize("node,params,words", [
    ("trajectory_generator", {"trajectory.segment1.joint2.frequencies": [-2.0]},
     ["trajectory.segment1.joint2.frequencies", ">= 0"]),
    ("pendulum_plant", {"trajectory.segment1.joint1.phases": [0.0]},
     ["trajectory.segment1.joint1.phases has 1", "trajectory.segment1.joint1.amplitudes has 2"]),
    ("pendulum_plant", {"trajectory.segment3.file": "gone.csv"}, ["trajectory.segment3.file", "no such file gone.csv"]),
    ("trajectory_generator", {"trajectory.types": ["sines", "circle", "samples"]}, ["trajectory.types", "circle"]),
    ("trajectory_generator", {"trajectory.types": ["sines", "sines", "samples"]},
     ["trajectory.segment2.joint1.amplitudes is not set"]),
])
def test_bad_segment_parameter_ends_the_node_before_it_steps(ros_env, tmp_path, node, params, words):
    p = start_node(node, mixed_scenario(tmp_path), ros_env, params)
    text = p.communicate(timeout=60)[0]
    assert p.returncode == 2, text
    errors = [line for line in text.splitlines() if "error" in line]
    assert len(errors) == 1 and all(w in errors[0] for w in words) and "Traceback" not in text, text
    assert "running" not in text and "samples of" not in text and "waiting for" not in text, text
