"""The robustness study and its docs page (doc/robustness.md): the `robustness` command on the quick subset of the
grid (the same cells as the full study, a 40 s drift window) gives every documented finding; the page's scenario
files are config/'s and their figures hold; a noisy run's bag gives the offline metrics (drift included) to
`analyze` and `plot`."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.bag.analysis import load, metrics_of
from adaptive_pendulum.bag.offline import write_run
from adaptive_pendulum.bag.plots import plot_run
from adaptive_pendulum.core.analysis import metrics
from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.paper import robustness

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "doc" / "robustness.md").read_text()
BLOCKS = {b.splitlines()[0].split()[1]: b for b in re.findall(r"```yaml\n(.*?)```", DOC, re.S)}
pytestmark = pytest.mark.timeout(900)


def test_the_quick_study_gives_the_documented_findings(ros_env, tmp_path):
    out = tmp_path / "rq"
    r = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "robustness", "--quick", "--out", str(out)],
                       env=ros_env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    doc = json.loads((out / "robustness.json").read_text())
    assert len(doc["rows"]) == sum(len(s.points) for s in robustness.sections(quick=True))
    found = {f["id"]: f for f in doc["findings"]}
    ran = {k: f for k, f in found.items() if f["holds"] is not None}
    assert {k for k in found if k not in ran} == {"R.10", "R.11"}  # friction, disturbance: full study only
    assert all(f["holds"] == f["documented"] for f in ran.values()), [f for f in ran.values()
                                                                      if f["holds"] != f["documented"]]
    assert found["R.1"]["holds"] is False and found["R.4"]["holds"] and found["R.9"]["holds"]
    assert all(f"**{k.split()[0]} " in DOC for k in found), "a finding the page does not state"
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert len(figures) == 5 and all((out / "figures" / f).stat().st_size < 150_000 for f in figures)
    assert "| R.6 projection |" in (out / "robustness.md").read_text()
    row = robustness.cell(doc["rows"], "drift single sine", "craig", "noise 0.01")
    ideal = robustness.cell(doc["rows"], "drift single sine", "craig", "ideal")
    # k drifts down: 7.1e-4 /s over --quick's 40 s window (1.0e-3 over the full study's 120 s), the ideal plant's 3e-7
    assert row["drift_rate"] > 5 * robustness.DRIFT_RATE > 500 * ideal["drift_rate"] and row["final"]["k"] < -0.01


def test_the_pages_scenario_files_are_config_files():
    assert set(BLOCKS) == {"config/robust_real_plant.yaml", "config/robust_drift.yaml"}
    for name, text in BLOCKS.items():
        assert (ROOT / name).read_text() == text, f"doc/robustness.md's copy of {name} differs from the file"


def _run(name: str, **over):
    run = Experiment.from_scenario(Scenario.load(name, over or None)).run()
    return run, metrics.of_run(run)


def _errors(m: dict, t: str) -> dict:
    return {k: v["rel_error"][t] for k, v in m["parameters"].items()}


def test_scenario_1_a_real_plant():
    _, m = _run("robust_real_plant")
    err, rms = _errors(m, "12.0"), m["tracking_rms_true"]["10.0-12.0"]["norm"]
    assert -0.5 - 1e-9 <= err["k"] < -0.4 and 0.4 < err["b"] < 0.5 and 0.1 < err["I2"] < 0.2, err  # the page
    assert all(-0.5 - 1e-9 <= v <= 1.0 + 1e-9 for v in err.values())  # on the box [0.5, 2] of the nominal 1
    assert 0.03 < rms < 0.05, rms
    _, pure = _run("robust_real_plant", **{"robust.modification": "none"})
    assert pure["parameters"]["k"]["rel_error"]["12.0"] > 2.0 and pure["tracking_rms_true"]["10.0-12.0"]["norm"] > 0.1
    _, strong = _run("robust_real_plant", **{"saturation.torque": [95.0, 120.0]})
    assert all(abs(v) < 0.045 for v in _errors(strong, "12.0").values())
    assert strong["tracking_rms_true"]["10.0-12.0"]["norm"] < 4e-3


def test_scenario_2_drift_and_what_holds_it():
    run, m = _run("robust_drift")
    assert abs(m["drift"]["error_slope_per_s"]) < 1e-5 and m["drift"]["window"] == "60.0-120.0"
    assert all(abs(v) < 0.03 for v in _errors(m, "120.0").values()), _errors(m, "120.0")
    _, pure = _run("robust_drift", **{"robust.modification": "none"})
    k = pure["parameters"]["k"]["rel_error"]
    assert k["12.0"] > 0.02 and k["120.0"] < -0.2 and pure["drift"]["error_slope_per_s"] > 5e-4
    assert m["lyapunov"] is None  # Craig's law: (20) is the GAS laws'


def test_a_noisy_runs_bag_gives_the_offline_metrics_to_analyze_and_plot(ros_env, tmp_path):
    sc = Scenario.load("paper_gas_compact", {"duration": 1.0, "noise.angle_std": 1e-3, "noise.velocity_std": 1e-3,
                                             "saturation.torque": [60.0, 80.0], "robust.modification": "e_mod"})
    run = Experiment.from_scenario(sc).run()
    m = metrics.of_run(run)
    write_run(run, sc, tmp_path / "bag")
    b = metrics_of(load(tmp_path / "bag"))
    assert b["drift"] == m["drift"] and b["parameters"] == m["parameters"] and b["lyapunov"] == m["lyapunov"]
    assert b["tracking_rms"] == m["tracking_rms"] and "tracking_rms_true" not in b  # the bag holds the measured
    assert m["lyapunov"]["modification"] == "e_mod" and "ultimately bounded" in m["lyapunov"]["statement"]
    bag = load(tmp_path / "bag")
    assert np.array_equal(bag.state, run.state) and not np.array_equal(run.state, run.true_state)
    r = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "analyze", str(tmp_path / "bag")], env=ros_env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "drift over [0.5-1.0] s" in r.stdout, r.stdout + r.stderr
    assert tmp_path / "fig" / "drift.png" in plot_run(bag, tmp_path / "fig")
