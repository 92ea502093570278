"""`adaptive-pendulum run`: the bring-up's exit codes, outputs, composed mode and divergence handling."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
from run_harness import how_it_ran

pytestmark = pytest.mark.timeout(240)


def cli(args, env, timeout=200):
    return subprocess.run([sys.executable, "-m", "adaptive_pendulum", *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def close(a, b, path="") -> list[str]:
    """Paths where two metrics dicts differ (numbers beyond 1e-9)."""
    if isinstance(a, dict):
        if set(a) != set(b):
            return [f"{path}: keys {sorted(set(a) ^ set(b))}"]
        return [d for k in a for d in close(a[k], b[k], f"{path}/{k}")]
    if isinstance(a, float) and isinstance(b, float):
        return [] if math.isclose(a, b, rel_tol=0, abs_tol=1e-9) else [f"{path}: {a} != {b}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def test_composed_run_with_recorder_equals_simulate(ros_env, tmp_path):
    args = ["--scenario", "paper_craig", "--duration", "0.2"]
    r = cli(["run", *args, "--composed", "--out", str(tmp_path / "graph")], ros_env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "run complete" in r.stderr and "samples/s" in r.stderr
    s = cli(["simulate", *args, "--out", str(tmp_path / "offline")], ros_env)
    assert s.returncode == 0, s.stderr
    graph = json.loads((tmp_path / "graph" / "metrics.json").read_text())
    offline = json.loads((tmp_path / "offline" / "metrics.json").read_text())
    graph.pop("scenario"), offline.pop("scenario")
    assert how_it_ran(graph)["ticks"] == 2001  # how the graph ran (lockstep samples); the offline loop has none
    assert close(graph, offline) == []
    stats = json.loads((tmp_path / "graph" / "run_stats.json").read_text())
    assert stats["completed"] and stats["samples"] == 2001 and stats["processes"]["composed"]["exit_code"] == 0


def test_diverging_run_stops_with_a_clear_message(ros_env, tmp_path):
    """notes 17: the delta rule with Table II's eta diverges at a 1 ms period; the plant stops, run exits 1."""
    scenario = tmp_path / "delta_1ms.yaml"
    scenario.write_text("/**:\n  ros__parameters:\n    dt: 0.001\n    duration: 2.0\n    learning_law: delta\n")
    r = cli(["run", "--scenario", str(scenario), "--no-record", "--out", str(tmp_path / "out")], ros_env)
    assert r.returncode == 1
    assert "diverged at t =" in r.stderr and "state_bound" in r.stderr and "Traceback" not in r.stderr
    assert not json.loads((tmp_path / "out" / "run_stats.json").read_text())["completed"]


def test_bad_scenario_is_one_line_error(ros_env, tmp_path):
    r = cli(["run", "--scenario", "no_such_scenario", "--out", str(tmp_path)], ros_env)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no_such_scenario" in r.stderr


def test_a_final_report_the_watcher_missed_is_read_from_the_bag(ros_env, tmp_path):
    """A short composed run can end before the bring-up's watcher has matched the plant's diagnostics: the run's end
    then comes from the plant's report in the bag (the recorder waits for it), not 'stopped early'."""
    from adaptive_pendulum.app.bringup import Bringup
    from adaptive_pendulum.app.processes import Proc
    from adaptive_pendulum.app.results import finish
    from adaptive_pendulum.core.params.scenario import Scenario

    sc = Scenario.load("paper_gas_compact", {"duration": 0.05, "dt": 0.001})
    assert cli(["simulate", "--scenario", "paper_gas_compact", "--duration", "0.05", "-p", "dt:=0.001",
                "--out", str(tmp_path)], ros_env).returncode == 0  # a bag with the plant's final report

    class Missed:  # a watcher that heard nothing
        foreign: dict = {}

        def final(self):
            return None

        def refused(self):
            return []

    b = Bringup(sc, tmp_path, record=True, composed=True, quiet=True)
    plant = Proc("composed", None, returncode=0)
    b.procs = [plant]
    assert finish(b, plant, Missed(), 1.0) == 0
    stats = json.loads((tmp_path / "run_stats.json").read_text())
    assert stats["completed"] and stats["state"] == "complete" and stats["stopped_early"] is None, stats
    assert json.loads((tmp_path / "metrics.json").read_text())["stopped_early"] is None
    b.record = False  # without a bag nothing can stand in: the run is not known to have completed
    assert finish(b, plant, Missed(), 1.0) == 1


def test_paper_through_the_graph_equals_paper_offline(ros_env, tmp_path):
    """`adaptive-pendulum paper` (doc/running.md): each scenario through the node graph, its metrics and the claims
    table equal to `paper --offline`'s, its bag and figures written."""
    args = ["--duration", "1", "--scenarios", "paper_craig", "paper_non_pe"]
    r = cli(["paper", *args, "--out", str(tmp_path / "graph")], ros_env, timeout=220)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    s = cli(["paper", *args, "--offline", "--out", str(tmp_path / "offline")], ros_env)
    assert s.returncode == 0, s.stderr[-3000:]
    for name in ("paper_craig", "paper_non_pe"):
        graph = json.loads((tmp_path / "graph" / name / "metrics.json").read_text())
        offline = json.loads((tmp_path / "offline" / name / "metrics.json").read_text())
        graph.pop("scenario"), offline.pop("scenario")
        how_it_ran(graph)
        assert close(graph, offline) == [], (name, graph.get("events"))
        assert (tmp_path / "graph" / name / "bag").is_dir() and list((tmp_path / "graph" / name / "figures").iterdir())
    assert (json.loads((tmp_path / "graph" / "claims.json").read_text())
            == json.loads((tmp_path / "offline" / "claims.json").read_text()))
