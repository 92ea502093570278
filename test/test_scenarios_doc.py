"""doc/scenarios.md runs as written: its scenario files are the ones in config/, every YAML block loads, and the
figures it states hold: example 1 (one sinusoid) is not persistently exciting and its estimates end wrong, example 2
(two frequencies per joint) is and they converge; (50) says so beforehand; train-then-test shows the consequence."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from adaptive_pendulum.core.analysis import metrics
from adaptive_pendulum.core.analysis.excitation import excitation
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.graph import TRAJECTORY_GENERATOR
from adaptive_pendulum.core.params.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "doc" / "scenarios.md").read_text()
BLOCKS = re.findall(r"```yaml\n(.*?)```", DOC, re.S)
NAMED = {b.splitlines()[0].split()[1].rstrip(":"): b for b in BLOCKS if b.startswith("# ")}


def test_the_documents_scenario_files_are_config_files_and_load(tmp_path):
    assert {"config/example_single_sine.yaml", "config/example_two_sines.yaml", "sines_then_hold.yaml",
            "train_then_test.yaml"} <= set(NAMED)
    for name, text in NAMED.items():
        if name.startswith("config/"):
            assert (ROOT / name).read_text() == text, f"doc/scenarios.md's copy of {name} differs from the file"
        (tmp_path / Path(name).name).write_text(text)
        if "ros__parameters" in text:
            Scenario.load(str(tmp_path / Path(name).name))
    sc = Scenario.load(str(tmp_path / "sines_then_hold.yaml"))
    assert Experiment.from_scenario(sc).schedule.discontinuities() == []  # as the guide says: a smooth join


def simulate(env, tmp_path, scenario: str) -> dict:
    out = tmp_path / scenario
    r = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "simulate", "--scenario", scenario, "--no-bag",
                        "--out", str(out)], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "metrics.json").read_text())


def test_example_1_is_not_persistently_exciting_and_ends_wrong(ros_env, tmp_path):
    m = simulate(ros_env, tmp_path, "example_single_sine")
    err = {k: v["rel_error"] for k, v in m["parameters"].items()}
    assert err["I1"]["20.0"] < -0.10 and err["I2"]["20.0"] < -0.10, err  # the guide: -14.77 %, -19.18 %
    assert all(abs(v["20.0"]) > 0.10 for k, v in err.items() if k.startswith("k")), err
    assert abs(err["I1"]["20.0"] - err["I1"]["8.0"]) < 0.005  # settled there: more time does not help
    assert abs(err["b"]["20.0"]) < 0.01  # the excited direction converges
    assert m["tracking_rms"]["18.0-20.0"]["norm"] < 1e-4  # the tracking error still goes to zero
    assert m["trajectory"][0]["type"] == "sines"
    for group in excitation(Experiment.from_scenario(Scenario.load("example_single_sine")), 0.0, 2 * math.pi):
        assert (group["rank"], group["of"]) == (2, 4), group


def test_example_2_is_persistently_exciting_and_converges(ros_env, tmp_path):
    m = simulate(ros_env, tmp_path, "example_two_sines")
    assert all(abs(v["rel_error"]["20.0"]) < 0.01 for v in m["weights"].values()), m["weights"]  # guide: 0.34 %
    assert all(v["settle_2pct_s"] is not None and v["settle_2pct_s"] < 16.0 for v in m["parameters"].values())
    groups = excitation(Experiment.from_scenario(Scenario.load("example_two_sines")), 0.0, 2 * math.pi)
    assert [(g["rank"], round(g["alpha"], 2)) for g in groups] == [(4, 3.46), (4, 2.0)], groups


def test_excitation_command_and_the_papers_own_cases(ros_env):
    r = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "excitation", "--scenario", "paper_non_pe",
                        "--to", "5", "--json"], env=ros_env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    found = json.loads(r.stdout)
    # Fig. 8's training pair: DC and one frequency, three lines for four parameters per neuron
    assert [(g["parameters"], g["rank"], g["of"]) for g in found["groups"]] == [("neuron 1", 3, 4), ("neuron 2", 3, 4)]
    assert all(g["rank"] == 4 for g in excitation(Experiment.from_scenario(Scenario.load("paper_gas_neural"))))
    # the compact law (44): joints in phase leave one direction unexcited, a quarter period apart excite all four
    compact = {"learning_law": "gas_compact"}
    one = excitation(Experiment.from_scenario(Scenario.load("example_single_sine", compact)))
    shifted = excitation(Experiment.from_scenario(Scenario.load(
        "example_single_sine", {**compact, "trajectory.segment1.joint2.phases": [0.0]})))
    assert (one[0]["rank"], shifted[0]["rank"]) == (3, 4)
    assert [g["rank"] for g in excitation(Experiment.from_scenario(Scenario.load(
        "example_single_sine", {"trajectory.segment1.joint2.phases": [0.0]})))] == [2, 2]


def test_train_then_test(tmp_path):
    (tmp_path / "t.yaml").write_text(NAMED["train_then_test.yaml"])
    pe = Scenario.load("example_two_sines").node_values(TRAJECTORY_GENERATOR)
    trained_on_pe = {k: v for k, v in pe.items() if k.startswith("trajectory.segment1.")}
    trained_on_pe["trajectory.segment2.angles"] = [0.0, 0.5]
    rms = []
    for overrides in ({}, trained_on_pe):
        ex = Experiment.from_scenario(Scenario.load(str(tmp_path / "t.yaml"), overrides))
        assert len(ex.schedule.discontinuities()) == 1  # into (47)/(48); the rest is continuous
        m = metrics.of_run(ex.run())
        rms.append([m["tracking_rms"][w]["norm"] for w in ("12.566-14.137", "18.0-20.0")])
    (rest_non_pe, novel_non_pe), (rest_pe, novel_pe) = rms
    assert novel_non_pe > 0.1 and rest_non_pe > 0.03, rms  # the guide: 0.164 and 6.4e-2 rad
    assert novel_non_pe / novel_pe > 50 and rest_non_pe / rest_pe > 50, rms
    assert np.isfinite(rms).all()


def test_two_frequencies_in_phase_are_not_enough():
    """The README: cosines only on both joints leave theta_1d, theta_2d and their accelerations in the span of
    cos 3t and cos 7t: rank 3 of 4 per neuron, though each joint has two frequencies."""
    seg = "trajectory.segment1."
    cosines = {seg + "joint1.amplitudes": [1.5, 0.5], seg + "joint1.phases": [math.pi / 2] * 2,
               seg + "joint2.amplitudes": [1.0, -0.5], seg + "joint2.frequencies": [3.0, 7.0],
               seg + "joint2.phases": [math.pi / 2] * 2}
    found = excitation(Experiment.from_scenario(Scenario.load("example_two_sines", cosines)))
    assert [(g["rank"], g["of"]) for g in found] == [(3, 4), (3, 4)], found
