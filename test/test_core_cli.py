"""`adaptive-pendulum simulate` as a subprocess: DIR/metrics.json with the documented schema, the table, exit codes."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest


def cli() -> list[str]:
    exe = Path(sys.executable).with_name("adaptive-pendulum")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("adaptive-pendulum")
    return [found] if found else [sys.executable, "-m", "adaptive_pendulum"]


ROOT = Path(__file__).resolve().parents[1]
# this checkout's package, whatever the working directory (the venv may hold an older installed copy)
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": os.pathsep.join(
    [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}


def simulate(*args, cwd=None):
    return subprocess.run(cli() + ["simulate", *args], capture_output=True, text=True, timeout=120, cwd=cwd, env=ENV)


ENTRY_KEYS = {"true", "final", "rel_error", "settle_2pct_s", "settle_5pct_s"}


def test_simulate_writes_metrics_json(tmp_path):
    out = tmp_path / "run"
    r = simulate("--scenario", "paper_gas_compact", "--duration", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario"] == "paper_gas_compact" and m["law"] == "gas_compact"
    assert m["dt"] == 1e-4 and m["duration"] == 1.0
    assert set(m["parameters"]) == {"I1", "I2", "b", "k"}
    for name, e in m["parameters"].items():
        assert ENTRY_KEYS <= set(e), name
        assert isinstance(e["rel_error"], dict)
        for key in ("settle_2pct_s", "settle_5pct_s"):
            assert e[key] is None or 0.0 <= e[key] <= 1.0
    assert m["parameters"]["I1"]["true"] == 1.33 and m["parameters"]["k"]["true"] == 1.0
    assert m["parameters"]["I1"]["final"] != 1.0  # it adapted
    assert "weights" not in m  # compact law
    assert list(m["tracking_rms"]) == ["0.0-1.0"]
    assert set(m["tracking_rms"]["0.0-1.0"]) == {"E1", "E2", "norm"}
    # the table on stdout
    assert "paper_gas_compact" in r.stdout and "RMS tracking error" in r.stdout
    rows = {line.split()[0] for line in r.stdout.splitlines() if line.strip()}
    assert {"I1", "I2", "b", "k"} <= rows
    assert f"{m['parameters']['I1']['final']:.5f}" in r.stdout


@pytest.mark.parametrize("scenario,words", [
    ("no_such_scenario", ["unknown scenario", "no_such_scenario"]),
    ("BAD_FILE", ["malformed YAML"]),
])
def test_bad_scenario_exits_2_with_one_line(tmp_path, scenario, words):
    if scenario == "BAD_FILE":
        scenario = str(tmp_path / "bad.yaml")
        Path(scenario).write_text("/**:\n  ros__parameters:\n    kp: [1.0, 2.0\n")
    r = simulate("--scenario", scenario, "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0]
    assert not (tmp_path / "out" / "metrics.json").exists()


def test_bad_duration_exits_2(tmp_path):
    r = simulate("--scenario", "paper_craig", "--duration", "-3", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "duration" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


SINES_SCENARIO = """/**:
  ros__parameters:
    dt: 0.001
    duration: 0.5
    trajectory:
      types: [sines]
      starts: [0.0]
      segment1:
        joint1: {amplitudes: [1.0, 0.5], frequencies: [3.0, 7.0], phases: [0.0, 0.0]}
        joint2: {amplitudes: [1.0], frequencies: [2.0], phases: [1.5707963267948966]}
"""


@pytest.mark.parametrize("command", ["simulate", "run"])
@pytest.mark.parametrize("params,words", [
    (["trajectory.types:=[circle]"], ["trajectory.types", "'circle'"]),
    (["trajectory.segment1.joint1.phases:=[0.0]"],
     ["trajectory.segment1.joint1.phases has 1", "trajectory.segment1.joint1.amplitudes has 2"]),
    (["trajectory.segment1.joint2.frequencies:=[-2.0]"], ["trajectory.segment1.joint2.frequencies", ">= 0"]),
    (["trajectory.types:=[sines, samples]", "trajectory.starts:=[0.0, 0.2]", "trajectory.segment2.file:=gone.csv"],
     ["trajectory.segment2.file", "no such file gone.csv"]),
])
def test_bad_trajectory_parameter_exits_2_with_one_line(tmp_path, command, params, words):
    """simulate and run refuse it before anything runs (run: before any node process starts)."""
    (tmp_path / "s.yaml").write_text(SINES_SCENARIO)
    args = [command, "--scenario", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out")]
    r = subprocess.run(cli() + args + [x for p in params for x in ("-p", p)], capture_output=True, text=True,
                       timeout=60, cwd=tmp_path, env=ENV)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr and not r.stdout, r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert not (tmp_path / "out" / "bag").exists()


def test_simulate_warns_about_a_discontinuous_join(tmp_path):
    r = simulate("--scenario", "paper_non_pe", "--duration", "6.5", "-p", "dt:=0.001", "--no-bag",
                 "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    warned = [line for line in r.stderr.splitlines() if line.startswith("warning: trajectory join")]
    assert len(warned) == 1 and "t = 6.28319 s" in warned[0] and "angle by [0, +1] rad" in warned[0], r.stderr
    r = simulate("--scenario", "paper_gas_compact", "--duration", "0.1", "--no-bag", "--out", str(tmp_path / "b"))
    assert r.returncode == 0 and "warning" not in r.stderr
