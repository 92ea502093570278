"""Scenario files: ROS 2 parameter YAML read without ROS; every problem is a one-line ScenarioError naming it."""

from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.graph import FEEDFORWARD_CONTROLLER, PD_CONTROLLER, PENDULUM_PLANT, TRAJECTORY_GENERATOR
from adaptive_pendulum.core.params.scenario import Scenario, ScenarioError, scenario_names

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
        assert ex.law.name == sc.node_values(FEEDFORWARD_CONTROLLER)["learning_law"]
        assert ex.dt == sc.node_values(PENDULUM_PLANT)["dt"] == sc.node_values(TRAJECTORY_GENERATOR)["dt"] \
            == sc.node_values(FEEDFORWARD_CONTROLLER)["dt"]


def test_paper_non_pe_is_fig_8():
    sc = Scenario.load("paper_non_pe")
    ff, tr = sc.node_values(FEEDFORWARD_CONTROLLER), sc.node_values(TRAJECTORY_GENERATOR)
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
    ("/**:\n  ros__parameters:\n    kp: [25.0, 25]\n", ["kp", "mixes integers and doubles", "1.0"]),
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
    duration = sc.node_values(PENDULUM_PLANT)["duration"]
    assert duration == 2.0 and isinstance(duration, float)
    assert sc.node_values(PD_CONTROLLER)["kp"] == [30.0, 30.0]


def test_section_precedence(tmp_path):
    """Defaults, then /**, then the node's own section (any namespace), then overrides."""
    text = ("/**:\n  ros__parameters:\n    wait_for_nodes: [a]\n    learning_law: delta\n"
            "/pendulum/pd_controller:\n  ros__parameters:\n    wait_for_nodes: [b]\n"
            "feedforward_controller:\n  ros__parameters:\n    learning_law: craig\n")
    sc = Scenario.load(write(tmp_path, text))
    assert sc.node_values(PD_CONTROLLER)["wait_for_nodes"] == ["b"]
    assert sc.node_values(FEEDFORWARD_CONTROLLER)["wait_for_nodes"] == ["a"]
    assert sc.node_values(FEEDFORWARD_CONTROLLER)["learning_law"] == "craig"
    assert sc.node_values(FEEDFORWARD_CONTROLLER)["psi"] == [1.0, 1.0]  # default
    assert "learning_law" not in sc.node_values(PD_CONTROLLER)  # only what the node declares
    over = Scenario.load(write(tmp_path, text, "t.yaml"), {"kp": [50.0, 50.0]})
    assert over.node_values(PD_CONTROLLER)["kp"] == [50.0, 50.0] and over.ros_overrides() == {"kp": [50.0, 50.0]}
    assert over.node_values(FEEDFORWARD_CONTROLLER)["kp"] == [50.0, 50.0]


def test_pd_gains_have_one_owner(tmp_path):
    """A file that gives the feedforward other PD gains than pd_controller's is refused in one line (#20)."""
    text = ("/**:\n  ros__parameters:\n    kp: [30.0, 30.0]\n"
            "/pendulum/pd_controller:\n  ros__parameters:\n    kp: [40.0, 40.0]\n")
    with pytest.raises(ScenarioError, match=r"kp of feedforward_controller \(\[30.0, 30.0\]\) differs from "
                       r"pd_controller's \(\[40.0, 40.0\]\)"):
        Scenario.load(write(tmp_path, text))


# --- trajectory segments: every bad input is one line naming the parameter (doc/scenarios.md) ----------------------

SINES = """      segment1:
        offsets: [0.0, 0.0]
        joint1: {amplitudes: [1.0, 0.5], frequencies: [3.0, 7.0], phases: [0.0, 0.0]}
        joint2: {amplitudes: [1.0], frequencies: [2.0], phases: [0.0]}
"""


def trajectory_file(tmp_path, types: str, body: str) -> str:
    return write(tmp_path, "/**:\n  ros__parameters:\n    duration: 2.0\n    trajectory:\n"
                 f"      types: {types}\n      starts: [0.0]\n" + body)


def csv(tmp_path, text: str) -> str:
    p = tmp_path / "traj.csv"
    p.write_text(text)
    return str(p)


GOOD_ROWS = "".join(f"{0.5 * k},{0.1 * k},0.0\n" for k in range(5))  # t = 0 .. 2 s


@pytest.mark.parametrize("types,body,words", [
    ("[circle]", "", ["trajectory.types", "circle"]),
    ("[sines]", SINES.replace("phases: [0.0, 0.0]", "phases: [0.0]"),
     ["trajectory.segment1.joint1.phases has 1", "trajectory.segment1.joint1.amplitudes has 2", "unequal"]),
    ("[sines]", SINES.replace("frequencies: [2.0]", "frequencies: [-2.0]"),
     ["trajectory.segment1.joint2.frequencies", ">= 0", "-2"]),
    ("[sines]", SINES.replace("        joint2: {amplitudes: [1.0], frequencies: [2.0], phases: [0.0]}\n", ""),
     ["trajectory.segment1.joint2.amplitudes is not set", "sines"]),
    ("[sines]", SINES.replace("joint2:", "joint3:"), ["unknown parameter", "trajectory.segment1.joint3.amplitudes"]),
    ("[sines]", SINES + "      segment2:\n        angles: [0.0, 0.0]\n",
     ["trajectory.segment2.angles", "there is no segment 2"]),
    ("[sines]", SINES + "        file: x.csv\n", ["trajectory.segment1.file", "segment 1 is sines, not samples"]),
    ("[hold]", "      segment1:\n        angles: [0.0]\n", ["trajectory.segment1.angles", "2 values"]),
    ("[hold]", "      segment1:\n        angles: [0.0, .nan]\n", ["trajectory.segment1.angles", "finite"]),
    ("[samples]", "", ["trajectory.segment1.file is not set"]),
    ("[samples]", "      segment1:\n        file: /no/such/file.csv\n",
     ["trajectory.segment1.file", "no such file", "/no/such/file.csv"]),
    ("[samples]", "      segment1:\n        file: missing.csv\n", ["trajectory.segment1.file", "relative to"]),
])
def test_bad_trajectory_parameters_are_one_line(tmp_path, types, body, words):
    msg = error_of(trajectory_file(tmp_path, types, body))
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("text,words", [
    ("t,th1,th2\n0,0,0\n0.5,0.1,0\n0.5,0.2,0\n1.0,0.3,0\n2.0,0.4,0\n", ["line 4", "t = 0.5 s after 0.5 s", "increase"]),
    ("0,0,0\n0.5,0.1,0\n1.0,,0\n1.5,0.3,0\n2.0,0.4,0\n", ["line 3", "a gap"]),
    ("0,0,0\n0.5,0.1,0\n1.0,0.2\n1.5,0.3,0\n2.0,0.4,0\n", ["line 3", "a gap"]),
    ("0,0,0\n0.1,0.1,0\n0.2,0.1,0\n0.3,0.1,0\n2.0,0.2,0\n", ["line 5", "jumps from 0.3 to 2", "a gap"]),
    ("0,0,0\n0.5,nan,0\n1.0,0.2,0\n1.5,0.3,0\n2.0,0.4,0\n", ["line 2", "th1", "nan", "finite"]),
    ("0,0,0\n0.5,0.1,x\n1.0,0.2,0\n1.5,0.3,0\n2.0,0.4,0\n", ["line 2", "th2", "'x'", "not a number"]),
    ("0,0\n0.5,0.1\n1.0,0.2\n1.5,0.3\n", ["line 1", "2 columns", "expected 3, 5 or 7"]),
    ("0,0,0\n1.0,0.1,0\n2.0,0.2,0\n", ["3 rows", "at least 4"]),
    ("0,0,0\n0.5,0.1,0\n1.0,0.2,0\n1.5,0.3,0\n", ["covers t = 0 .. 1.5 s", "runs 0 .. 2 s"]),
    ("# comments and blank lines are fine\n\nt, th1, th2\n" + GOOD_ROWS, []),
])
def test_bad_samples_files_are_one_line(tmp_path, text, words):
    path = trajectory_file(tmp_path, "[samples]", f"      segment1:\n        file: {csv(tmp_path, text)}\n")
    if not words:
        Scenario.load(path)  # loads
        return
    msg = error_of(path)
    for w in words + ["trajectory.segment1.file", "traj.csv"]:
        assert w in msg, msg


def test_segment_parameters_resolve_per_node_and_override(tmp_path):
    path = trajectory_file(tmp_path, "[sines]", SINES)
    sc = Scenario.load(path, {"trajectory.segment1.joint2.amplitudes": [0.5]})
    for node in (TRAJECTORY_GENERATOR, PENDULUM_PLANT):
        v = sc.node_values(node)
        assert v["trajectory.segment1.joint1.frequencies"] == [3.0, 7.0]
        assert v["trajectory.segment1.joint2.amplitudes"] == [0.5]
        assert v["trajectory.segment1.offsets"] == [0.0, 0.0]
    assert "trajectory.segment1.offsets" not in sc.node_values(FEEDFORWARD_CONTROLLER)
    with pytest.raises(ScenarioError, match="trajectory.segment1.joint2.frequencies"):
        Scenario.load(path, {"trajectory.segment1.joint2.frequencies": [-1.0]})
