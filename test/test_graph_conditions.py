"""The plant node under real conditions (issue 24): `adaptive-pendulum run`, in separate processes and --composed,
records what `simulate` computes, sample for sample, with sensor noise, the filtered-difference acceleration, torque
saturation, Coulomb friction, the nonlinear pendulum and a disturbance torque all on (config/robust_real_plant.yaml
and two overrides)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.core.sim.experiment import Experiment
from run_harness import how_it_ran

pytestmark = pytest.mark.timeout(300)

SCENARIO = "robust_real_plant"
OVERRIDES = {"duration": 0.5, "dt": 0.001, "pendulum.gravity_model": "sine", "disturbance.amplitude": [0.5, 0.3],
             "disturbance.frequency": [20.0, 30.0]}
ARGS = ["--scenario", SCENARIO, "--duration", "0.5", "-p", "dt:=0.001", "-p", "pendulum.gravity_model:=sine",
        "-p", "disturbance.amplitude:=[0.5, 0.3]", "-p", "disturbance.frequency:=[20.0, 30.0]"]


def _cli(env, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "adaptive_pendulum", *args], env=env, capture_output=True, text=True,
                          timeout=240)


def _joint_states(bag) -> dict[int, np.ndarray]:
    """joint_states of a bag, read with rosbags: {stamp ns: [th1, th2, dth1, dth2, effort1, effort2]}."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(bag) as r:
        for conn, _, raw in r.messages([c for c in r.connections if c.topic.endswith("/joint_states")]):
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            out[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = np.concatenate(
                [msg.position, msg.velocity, msg.effort])
    return out


@pytest.fixture(scope="module")
def offline():
    ex = Experiment.from_scenario(Scenario.load(SCENARIO, OVERRIDES))
    assert ex.conditions.noisy and ex.conditions.filtered_acceleration and ex.conditions.nonlinear
    return ex.run()


@pytest.mark.parametrize("mode", ["separate", "composed"])
def test_run_under_real_conditions_equals_simulate(mode, offline, ros_env, tmp_path):
    s = _cli(ros_env, "simulate", *ARGS, "--no-bag", "--out", str(tmp_path / "sim"))
    assert s.returncode == 0, s.stderr[-2000:]
    r = _cli(ros_env, "run", *ARGS, *(["--composed"] if mode == "composed" else []), "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr[-2000:]

    sim = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    run = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert how_it_ran(run)["sync"] == "lockstep"
    assert sim.pop("tracking_rms_true")  # only the offline loop knows the true state; the bag has the measured one
    assert run == sim

    # the bag, by an independent reader: joint_states k is the measured y_k and the applied (saturated) u_{k-1}
    states = _joint_states(tmp_path / "run" / "bag")
    n = offline.samples
    assert len(states) == n
    dt_ns = 1_000_000
    got = np.array([states[k * dt_ns] for k in range(n)])
    assert np.max(np.abs(got[:, :4] - offline.state)) <= 1e-12
    assert np.mean(np.abs(got[:, :4] - offline.true_state)) > 1e-4, "the published state has the sensor noise"
    applied, commanded = offline.applied_torque[:-1], offline.torque[:-1]
    assert np.max(np.abs(got[1:, 4:] - applied)) <= 1e-12
    clipped = np.abs(commanded[:, 0]) > 80.0
    assert clipped.any() and np.all(np.abs(got[1:, 4][clipped]) == 80.0), "joint 1's torque saturated at 80 N m"

    # and the conditions made a difference: the ideal plant's estimates are elsewhere
    ideal = Experiment.from_scenario(Scenario.load(SCENARIO, {
        **OVERRIDES, "pendulum.gravity_model": "linear", "disturbance.amplitude": [0.0, 0.0],
        "noise.angle_std": 0.0, "noise.velocity_std": 0.0, "saturation.torque": [0.0, 0.0],
        "friction.coulomb": [0.0, 0.0]})).run()
    assert np.max(np.abs(ideal.estimates[-1] - offline.estimates[-1])) > 1e-2
