"""`adaptive-pendulum tune` and `sweep` as a user runs them (the CLI in a subprocess), and the sweep on a real Dask
cluster: a scheduler and two worker processes on loopback, and a LocalCluster."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from adaptive_pendulum.core.analysis import metrics
from adaptive_pendulum.core.sim import sweep
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.params.scenario import Scenario

PY = sys.executable


def _cli(env, *args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "adaptive_pendulum", *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


def _one_line_error(p: subprocess.CompletedProcess, *words: str) -> None:
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr and p.stderr.strip().count("\n") == 0, p.stderr
    for w in words:
        assert w in p.stderr, p.stderr


def _rows(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def _num(v: str):
    return None if v == "" else float(v)


# --- tune -----------------------------------------------------------------------------------------------------

def test_tune_writes_a_scenario_that_meets_the_target(ros_env, tmp_path):
    """Craig's law on (47)/(48): Table II misses the 2x spread (t90 of I1 0.90 s, of k 2.79 s); the tuned gains meet
    every parameter within 2 % by 4 s with slowest t90 <= 2x the fastest, and tuned.yaml runs as a scenario."""
    p = _cli(ros_env, "tune", "--scenario", "paper_craig", "--generations", "6", "--out", str(tmp_path / "t"))
    assert p.returncode == 0, p.stderr[-2000:]
    doc = json.loads((tmp_path / "t" / "tuning.json").read_text())
    assert doc["before"]["target_met"] is False and doc["before"]["spread"] > 3.0
    assert doc["after"]["target_met"] is True
    assert "| k |" in (tmp_path / "t" / "tuning.md").read_text() and "target met" in p.stdout
    tuned = yaml.safe_load((tmp_path / "t" / "tuned.yaml").read_text())
    assert tuned["/**"]["ros__parameters"]["craig"]["gamma"] == pytest.approx(doc["after"]["gains"])
    m = metrics.of_run(Experiment.from_scenario(Scenario.load(str(tmp_path / "t" / "tuned.yaml"))).run())
    settle = {n: e["settle_2pct_s"] for n, e in m["parameters"].items()}
    assert all(v is not None and v <= 4.0 for v in settle.values()), settle
    assert settle == doc["after"]["settle_2pct_s"]


def test_tune_refuses_a_non_pe_training_trajectory_naming_the_direction(ros_env, tmp_path):
    p = _cli(ros_env, "tune", "--scenario", "paper_non_pe", "--out", str(tmp_path / "t"))
    _one_line_error(p, "not persistently exciting", "w41 +0.873", "w42 +0.970")


# --- sweep, in process --------------------------------------------------------------------------------------

def test_sweep_in_process_rows_are_the_single_runs_and_a_diverging_point_is_a_row(ros_env, tmp_path):
    """paper_delta over dt: at 1 ms eta = 0.1 per sample diverges (doc/paper-notes.md#17), a row like the others."""
    p = _cli(ros_env, "sweep", "--scenario", "paper_delta", "--duration", "1.0", "--grid", "dt=0.0001,0.001",
             "--out", str(tmp_path / "s"))
    assert p.returncode == 0, p.stderr[-2000:]
    assert "2 points in" in p.stdout and "1 diverged" in p.stdout  # the summary line (the tqdm bar is silent off a tty)
    rows = _rows(tmp_path / "s" / "results.csv")
    head = list(rows[0])
    assert head[0] == "dt" and head[-1] == "diverged_at_s" and "I1.settle_2pct_s" in head
    assert "w31.rel_error.1.0" in head and "excitation.windows.0.0-1.0.min_eigenvalue" in head
    assert [r["dt"] for r in rows] == ["0.0001", "0.001"]
    assert rows[0]["diverged_at_s"] == "" and 0.4 < float(rows[1]["diverged_at_s"]) < 0.6
    for r, dt in zip(rows, (1e-4, 1e-3)):
        single = sweep.flatten(metrics.of_run(Experiment.from_scenario(
            Scenario.load("paper_delta", {"duration": 1.0, "dt": dt})).run()))
        for key in ("I1.settle_2pct_s", "w21.final", "tracking_rms.0.0-1.0.norm", "diverged_at_s"):
            want = single.get(key)  # None: the diverged run did not reach the window
            assert (r[key] == "") if want is None else math.isclose(float(r[key]), want, rel_tol=1e-12), key
    assert "tracking_rms.0.0-1.0" not in head  # the diverged run's null window is the empty sub-columns
    assert (tmp_path / "s" / "sweep.png").stat().st_size > 10_000


def test_sweep_bad_input_is_one_line(ros_env, tmp_path):
    out = str(tmp_path / "s")
    _one_line_error(_cli(ros_env, "sweep", "--grid", "bogus=1,2", "--out", out), "bogus", "unknown parameter")
    _one_line_error(_cli(ros_env, "sweep", "--grid", "kp[5]=1,2", "--out", out), "kp has 2 elements")
    _one_line_error(_cli(ros_env, "sweep", "--grid", "dt[0]=1,2", "--out", out), "dt is not an array")
    _one_line_error(_cli(ros_env, "sweep", "--scenario", "paper_gas_neural", "--grid", "gas_neural.gamma[7]=5,-1",
                         "--out", out), "sweep point gas_neural.gamma[7]=-1", "must be >= 0")
    _one_line_error(_cli(ros_env, "sweep", "--grid", "dt=0.001", "--workers", "0", "--out", out), "--workers")
    _one_line_error(_cli(ros_env, "sweep", "--grid", "dt=0.001", "--scheduler", "tcp://127.0.0.1:9",
                         "--out", out), "cannot reach a Dask scheduler")


def test_parse_axis_and_grid_points():
    a = sweep.parse_axis("gas_neural.gamma[7]=25,50,1e2")
    assert (a.name, a.index, a.values, a.label) == ("gas_neural.gamma", 7, (25, 50, 100.0), "gas_neural.gamma[7]")
    assert sweep.parse_axis("kp=[25, 25],[30, 30]").values == ([25, 25], [30, 30])
    sc = Scenario.load("paper_gas_neural", {"dt": 1e-3})
    pts = sweep.grid_points(sc, [a, sweep.parse_axis("psi=[1.0, 1.0],[2.0, 2.0]")])
    assert len(pts) == 6 and pts[0]["grid"] == {"gas_neural.gamma[7]": 25, "psi": [1.0, 1.0]}
    assert pts[5]["overrides"] == {"dt": 1e-3, "gas_neural.gamma": [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0],
                                   "psi": [2.0, 2.0]}
    assert pts[0]["overrides"]["gas_neural.gamma"][7] == 25.0 and pts[0]["overrides"]["dt"] == 1e-3


# --- sweep on Dask ----------------------------------------------------------------------------------------------

def _dask(env, *args) -> subprocess.Popen:
    dask = Path(PY).with_name("dask")
    return subprocess.Popen([str(dask), *args], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.mark.timeout(240)
def test_sweep_on_a_dask_scheduler_with_two_workers_and_a_local_cluster(ros_env, tmp_path):
    pytest.importorskip("distributed")
    grid = ["--scenario", "paper_gas_neural", "-p", "dt:=0.001", "--duration", "2.0",
            "--grid", "gas_neural.gamma[1]=2.5,5,10", "--grid", "gas_neural.gamma[3]=25,50"]
    ref = _cli(ros_env, "sweep", *grid, "--out", str(tmp_path / "in"))
    assert ref.returncode == 0, ref.stderr[-2000:]
    want = _rows(tmp_path / "in" / "results.csv")
    assert len(want) == 6
    sched_file = tmp_path / "scheduler.json"
    procs = [_dask(ros_env, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                   "--scheduler-file", str(sched_file))]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert sched_file.exists(), procs[0].stderr.read() if procs[0].poll() is not None else "no scheduler file"
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):  # two worker processes
            procs.append(_dask(ros_env, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                               "--host", "127.0.0.1"))
        p = _cli(ros_env, "sweep", *grid, "--scheduler", address, "--out", str(tmp_path / "sched"), timeout=180)
        assert p.returncode == 0, p.stderr[-3000:]
        assert _rows(tmp_path / "sched" / "results.csv") == want
        from distributed import Client

        with Client(address, timeout="10s") as c:
            assert len(c.scheduler_info()["workers"]) == 2
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
    p = _cli(ros_env, "sweep", *grid, "--workers", "2", "--out", str(tmp_path / "local"), timeout=180)
    assert p.returncode == 0, p.stderr[-3000:]
    assert _rows(tmp_path / "local" / "results.csv") == want
    assert "Dask LocalCluster of 2 processes" in p.stderr


def test_sweep_through_the_graph_gives_the_in_process_rows_from_one_graph(ros_env, tmp_path):
    """sweep --graph (#25): every point an experiment of one running graph (its own bag and metrics.json), the rows
    equal to the in-process sweep's; the node processes start once for all points."""
    grid = ["--scenario", "paper_gas_compact", "--duration", "0.2", "-p", "dt:=0.001",
            "--grid", "gas_compact.gamma[0]=1,5"]
    g = _cli(ros_env, "sweep", *grid, "--graph", "--out", str(tmp_path / "g"), timeout=400)
    assert g.returncode == 0, g.stderr[-3000:]
    assert "through the node graph" in g.stderr
    p = _cli(ros_env, "sweep", *grid, "--out", str(tmp_path / "p"))
    assert p.returncode == 0, p.stderr[-3000:]
    assert _rows(tmp_path / "g" / "results.csv") == _rows(tmp_path / "p" / "results.csv")
    stats = [json.loads((tmp_path / "g" / f"point_{i:03d}" / "run_stats.json").read_text()) for i in range(2)]
    assert all(s["completed"] for s in stats)
    assert stats[0]["run_id"] != stats[1]["run_id"]
    pids = [{n: s.get("pid") for n, s in st["processes"].items()} for st in stats]
    assert pids[0] == pids[1]  # one graph: the same processes ran both points
    _one_line_error(_cli(ros_env, "sweep", *grid, "--graph", "--workers", "2", "--out", str(tmp_path / "x")),
                    "--graph", "--workers")


def test_only_cluster_py_imports_dask():
    """The core (and everything but the Dask engine) runs without dask installed."""
    import ast

    root = Path(__file__).resolve().parents[1] / "adaptive_pendulum"
    users = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n.split(".")[0] in ("dask", "distributed") for n in names):
                users.add(path.relative_to(root).as_posix())
    assert users == {"core/sim/cluster.py"}
