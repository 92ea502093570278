"""Scenario files: ROS 2 parameter YAML read without ROS; every problem is a one-line ScenarioError naming it."""

from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.core.experiment import Experiment
from adaptive_pendulum.core.parameters import FF, PD, PLANT, TRAJ
from adaptive_pendulum.core.scenario import Scenario, ScenarioError, scenario_names

CONFIG = Path(__file__).resolve().parents[1] / "config"
FILES = sorted(CONFIG.glob("*.yaml"))


def test_the_five_paper_scenarios_exist():
    names = {f.stem for f in FILES}
    assert {"paper_craig", "paper_gas_compact", "paper_gas_neural", "paper_delta", "paper_non_pe"} <= names
    assert names <= set(scenario_names())


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_every_config_file_loads(path):
    for sc in (Scenario.load(path.stem), Scenario.load(str(path))):
        assert sc.name == path.stem
        ex = Experiment.from_scenario(sc)
        assert ex.law.name == sc.node_values(FF)["learning_law"]
        assert ex.dt == sc.node_values(PLANT)["dt"] == sc.node_values(TRAJ)["dt"] == sc.node_values(FF)["dt"]


def test_paper_non_pe_is_fig_8():
    sc = Scenario.load("paper_non_pe")
    ff, tr = sc.node_values(FF), sc.node_values(TRAJ)
    assert ff["learning_law"] == "delta" and ff["learning_stop_time"] == 5.0
    assert tr["trajectory.types"] == ["non_pe", "paper_pe"]
    assert tr["trajectory.starts"] == pytest.approx([0.0, 2 * np.pi], abs=1e-12)
    # Fig. 8 text: eta = 1e-5 for ddth_id, 5e-5 for dth1d - dth2d, 1e-3 for th1d and th2d, both neurons
    assert ff["delta.eta"] == [1e-5, 5e-5, 1e-3, 1e-3] * 2


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def error_of(arg, overrides=None) -> str:
    with pytest.raises(ScenarioError) as info:
        Scenario.load(arg, overrides)
    msg = str(info.value)
    assert "\n" not in msg and msg
    return msg


@pytest.mark.parametrize("text,words", [
    ("/**:\n  ros__parameters:\n    kp: [1.0, 2.0\n", ["malformed YAML", "line"]),
    ("/**:\n  ros__parameters:\n    kp: [25.0, 25.0]\n    gain: 3\n", ["unknown parameter", "'gain'"]),
    ("/**:\n  ros__parameters:\n    craig:\n      gama: [1, 1, 2, 15]\n", ["'craig.gama'"]),
    ("- dt\n- duration\n", ["not a ROS 2 parameter file"]),
    ("just text\n", ["not a ROS 2 parameter file"]),
    ("", ["not a ROS 2 parameter file"]),
    ("/**:\n  dt: 0.0001\n", ["'/**'", "ros__parameters"]),
    ("/**:\n  ros__parameters:\n    kp: [-1.0, 25.0]\n", ["kp", ">= 0"]),
    ("/**:\n  ros__parameters:\n    learning_law: hebb\n", ["learning_law", "hebb"]),
    ("/**:\n  ros__parameters:\n    gas_neural:\n      gamma: [1.0, 2.0]\n", ["gas_neural.gamma", "8"]),
])
def test_bad_files_give_one_line_errors(tmp_path, text, words):
    path = write(tmp_path, text)
    msg = error_of(path)
    for w in words:
        assert w in msg
    assert path in msg or "s.yaml" in msg


def test_missing_scenario_and_file(tmp_path):
    assert "paper_craig" in error_of("no_such_scenario")  # lists the known ones
    assert "does not exist" in error_of(str(tmp_path / "missing.yaml"))


def test_bad_override_is_named():
    assert "duration" in error_of("paper_craig", {"duration": -1.0})
    assert "'bogus'" in error_of("paper_craig", {"bogus": 1})


def test_int_values_become_doubles(tmp_path):
    sc = Scenario.load(write(tmp_path, "/**:\n  ros__parameters:\n    duration: 2\n    kp: [30, 30]\n"))
    assert sc.node_values(PLANT)["duration"] == 2.0 and isinstance(sc.node_values(PLANT)["duration"], float)
    assert sc.node_values(PD)["kp"] == [30.0, 30.0]


def test_section_precedence(tmp_path):
    """Defaults, then /**, then the node's own section (any namespace), then overrides."""
    text = ("/**:\n  ros__parameters:\n    kp: [30.0, 30.0]\n    learning_law: delta\n"
            "/pendulum/pd_controller:\n  ros__parameters:\n    kp: [40.0, 40.0]\n"
            "feedforward_controller:\n  ros__parameters:\n    learning_law: craig\n")
    sc = Scenario.load(write(tmp_path, text))
    assert sc.node_values(PD)["kp"] == [40.0, 40.0]
    assert sc.node_values(FF)["kp"] == [30.0, 30.0]
    assert sc.node_values(FF)["learning_law"] == "craig"
    assert sc.node_values(FF)["psi"] == [1.0, 1.0]  # default
    assert "learning_law" not in sc.node_values(PD)  # only what the node declares
    over = Scenario.load(write(tmp_path, text, "t.yaml"), {"kp": [50.0, 50.0]})
    assert over.node_values(PD)["kp"] == [50.0, 50.0] and over.ros_overrides() == {"kp": [50.0, 50.0]}
