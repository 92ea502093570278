"""Real conditions in the plant (core/model/conditions.py, noise.py; doc/robustness.md): off they are the paper's
plant bit for bit; the noise is a function of (seed, sample) checked against an independent integer implementation
of SplitMix64 and for its statistics; the node's per-sample path (PlantConditions) gives the offline loop's numbers;
the nonlinear plant's RK4 against scipy's DOP853; saturation, the filtered acceleration, and the refusals."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats
from scipy.integrate import solve_ivp

from adaptive_pendulum.core.errors import BadInput
from adaptive_pendulum.core.model import noise
from adaptive_pendulum.core.model.conditions import Conditions, PlantConditions, advance
from adaptive_pendulum.core.model.pendulum import Pendulum
from adaptive_pendulum.core.model.plant import Plant
from adaptive_pendulum.core.params import build
from adaptive_pendulum.core.params.scenario import Scenario, parse_override
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.graph import PENDULUM_PLANT

MASK = (1 << 64) - 1


def splitmix_reference(seed: int, counter: int) -> float:
    """SplitMix64 (Steele, Lea & Flood 2014) in Python integers: the key is mix(seed), output i mix(key + (i+1) g)."""
    def mix(z):
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)
    z = mix((mix(seed) + (counter + 1) * 0x9E3779B97F4A7C15) & MASK)
    return ((z >> 11) + 1) * 2.0**-53


def test_noise_is_splitmix_box_muller_per_sample_index():
    for seed, k in [(0, 0), (7, 5), (123456789, 10**6), (2**62, 3)]:
        u = [splitmix_reference(seed, 4 * k + j) for j in range(4)]
        want = []
        for a, b in ((u[0], u[1]), (u[2], u[3])):
            r = math.sqrt(-2.0 * math.log(a))
            want += [r * math.cos(2 * math.pi * b), r * math.sin(2 * math.pi * b)]
        np.testing.assert_allclose(noise.draws(seed, k, 1)[0], want, rtol=1e-14, atol=1e-15)
    # sample k's noise does not depend on who draws it, nor on what was drawn before
    block = noise.draws(3, 0, 1000)
    assert np.array_equal(noise.draws(3, 500, 10), block[500:510])
    assert not np.array_equal(noise.draws(4, 0, 1000), block)


def test_noise_statistics():
    d = noise.draws(11, 0, 100_000)
    assert np.all(np.abs(d.mean(axis=0)) < 0.02) and np.all(np.abs(d.std(axis=0) - 1.0) < 0.02)
    assert all(stats.kstest(d[:, j], "norm").pvalue > 1e-3 for j in range(4))
    c = np.corrcoef(np.hstack([d[1:], d[:-1]]).T)  # channels and successive samples uncorrelated
    assert np.max(np.abs(c - np.eye(8))) < 0.02


def _kernel_args(plant: Plant, cond: Conditions):
    return cond.pack(plant), noise.key_of(cond.seed)


def test_off_is_the_papers_plant_bit_for_bit():
    plant = Plant(Pendulum(), 1e-4)
    c, key = _kernel_args(plant, Conditions())
    rng = np.random.default_rng(1)
    for _ in range(50):
        x, u = rng.normal(size=4), rng.normal(scale=50.0, size=2)
        xn, yn, acc, ua = np.empty(4), np.empty(4), np.empty(2), np.empty(2)
        advance(3, x, x.copy(), u, c, key, plant.ad, plant.bd, plant.minv, plant.dmat, plant.kmat, np.zeros(3), xn,
                yn, acc, ua)
        assert np.array_equal(xn, plant.step(x, u)) and np.array_equal(acc, plant.acceleration(x, u))
        assert np.array_equal(yn, xn) and np.array_equal(ua, u)
    assert not Conditions().active and "ideal" in Conditions().describe()


def _run(overrides: dict, duration: float = 0.5, scenario: str = "paper_craig"):
    return Experiment.from_scenario(Scenario.load(scenario, {"duration": duration, **overrides})).run()


def test_measured_state_is_the_true_one_plus_the_seeded_noise():
    run = _run({"noise.angle_std": 1e-3, "noise.velocity_std": 2e-3, "noise.seed": 5})
    n = noise.draws(5, 0, run.t.size)
    np.testing.assert_allclose(run.state - run.true_state, n * [1e-3, 1e-3, 2e-3, 2e-3], rtol=1e-9, atol=1e-15)
    again = _run({"noise.angle_std": 1e-3, "noise.velocity_std": 2e-3, "noise.seed": 5})
    other = _run({"noise.angle_std": 1e-3, "noise.velocity_std": 2e-3, "noise.seed": 6})
    assert np.array_equal(again.estimates, run.estimates) and not np.array_equal(other.estimates, run.estimates)


@pytest.mark.parametrize("overrides", [
    {"noise.angle_std": 1e-3, "noise.velocity_std": 1e-3, "saturation.torque": [40.0, 60.0]},
    {"pendulum.gravity_model": "sine", "friction.coulomb": [0.5, 1.0], "disturbance.amplitude": [2.0, 1.0],
     "disturbance.frequency": [6.0, 3.0], "noise.angle_std": 1e-4},
])
def test_the_nodes_per_sample_path_gives_the_offline_numbers(overrides):
    """PlantConditions (what the plant node calls) fed the offline run's torques, sample by sample: the same true
    states, measurements, accelerations and applied torques, bit for bit."""
    run = _run(overrides, duration=0.2)
    ex = run.experiment
    pc = PlantConditions(ex.conditions, ex.plant)
    x = run.true_state[0].copy()
    assert np.array_equal(pc.start(x), run.state[0])
    for k in range(run.t.size - 1):
        s = pc.step(k, x, run.torque[k])
        assert np.array_equal(s.acceleration, run.acceleration[k]) and np.array_equal(s.applied,
                                                                                     run.applied_torque[k])
        assert np.array_equal(s.state, run.true_state[k + 1]) and np.array_equal(s.measured, run.state[k + 1])
        x = s.state


def test_saturation_clips_the_applied_torque_per_joint():
    run = _run({"saturation.torque": [40.0, 60.0]}, duration=1.0)
    assert np.max(np.abs(run.applied_torque[:, 0])) == 40.0 and np.max(np.abs(run.applied_torque[:, 1])) == 60.0
    assert np.max(np.abs(run.torque[:, 1])) > 60.0  # the controllers asked for more
    np.testing.assert_array_equal(run.applied_torque, np.clip(run.torque, [-40.0, -60.0], [40.0, 60.0]))
    assert np.array_equal(run.state, run.true_state)  # no noise: what is measured is the state


def _ode(p: Pendulum, cond: Conditions, ua):
    """The nonlinear plant written out from its equation (conditions.py docstring), for scipy."""
    minv = 1.0 / np.asarray(p.inertia)
    mgl, bl, kl = p.mgl, p.damping * p.length**2, p.stiffness * p.length**2

    def f(t, s):
        q, w = s[:2], s[2:]
        tau = (ua + np.asarray(cond.disturbance_amplitude) * np.sin(np.asarray(cond.disturbance_frequency) * t)
               - np.asarray(cond.coulomb) * np.sign(w) - bl * np.array([w[0] - w[1], w[1] - w[0]])
               - kl * np.array([q[0] - q[1], q[1] - q[0]]) - mgl * np.sin(q))
        return np.concatenate([w, minv * tau])
    return f


def test_nonlinear_plant_rk4_against_dop853():
    p = Pendulum(length=1.2, inertia=(1.33, 1.1))
    cond = Conditions(gravity_model="sine", coulomb=(0.7, 0.4), disturbance_amplitude=(2.0, 1.5),
                      disturbance_frequency=(6.0, 2.0), substeps=10)
    plant = Plant(p, 1e-4)
    c, key = _kernel_args(plant, cond)
    x = np.array([2.5, -1.0, 3.0, 1.5])  # large angles, velocities away from 0 (sign() smooth over the run)
    ua = np.array([20.0, -35.0])
    t0, n = 0.3, 200
    sol = solve_ivp(_ode(p, cond, ua), (t0, t0 + n * 1e-4), x, method="DOP853", rtol=1e-13, atol=1e-13)
    xn = x.copy()
    for k in range(n):
        out = np.empty(4)
        advance(3000 + k, xn, xn, ua, c, key, plant.ad, plant.bd, plant.minv, plant.dmat, plant.kmat, np.zeros(3),
                out, np.empty(4), np.empty(2), np.empty(2))
        xn = out
    assert np.max(np.abs(xn - sol.y[:, -1])) < 1e-11
    # the acceleration of the sample is the equation's at its start
    acc = np.empty(2)
    advance(3000, x, x, ua, c, key, plant.ad, plant.bd, plant.minv, plant.dmat, plant.kmat, np.zeros(3), np.empty(4),
            np.empty(4), acc, np.empty(2))
    np.testing.assert_allclose(acc, _ode(p, cond, ua)(t0, x)[2:], rtol=1e-13)


def test_sine_gravity_is_the_linear_plant_at_small_angles():
    small = {"trajectory.segment1.joint1.amplitudes": [1e-3], "trajectory.segment1.joint2.amplitudes": [5e-4]}
    a = _run({**small, "learning_enabled": False}, 1.0, "example_single_sine")
    b = _run({**small, "learning_enabled": False, "pendulum.gravity_model": "sine"}, 1.0, "example_single_sine")
    assert np.max(np.abs(a.state - b.state)) < 1e-9 < np.max(np.abs(a.state))  # theta - sin(theta) ~ 1e-10
    assert a.true_state is None and b.true_state is not None


def test_filtered_acceleration_is_the_low_passed_velocity_difference():
    run = _run({"noise.acceleration": "filtered", "noise.acceleration_cutoff": 20.0}, 0.5)
    dt = run.experiment.dt
    alpha = 1.0 - math.exp(-2.0 * math.pi * 20.0 * dt)
    raw = np.diff(run.state[:, 2:4], axis=0) / dt
    want = np.empty_like(raw)
    want[0] = raw[0]
    for k in range(1, raw.shape[0]):
        want[k] = want[k - 1] + alpha * (raw[k] - want[k - 1])
    np.testing.assert_allclose(run.acceleration[:-1], want, rtol=1e-10, atol=1e-9)
    true = _run({}, 0.5)
    lag = np.max(np.abs(run.acceleration[2000:] - true.acceleration[2000:]))
    assert 0.1 < lag < 20.0  # a 20 Hz filter lags the true acceleration by about 8 ms


def test_auto_takes_the_filtered_acceleration_only_with_noise():
    assert Conditions(angle_std=1e-3).filtered_acceleration and not Conditions().filtered_acceleration
    assert not Conditions(angle_std=1e-3, acceleration="true").filtered_acceleration
    assert Conditions(acceleration="filtered").active


@pytest.mark.parametrize("text,words", [
    ("noise.angle_std:=-0.001", ("noise.angle_std", ">= 0")),
    ("noise.velocity_std:=.nan", ("noise.velocity_std", "finite")),
    ("saturation.torque:=[.nan, 1.0]", ("saturation.torque", "finite")),
    ("saturation.torque:=[1.0]", ("saturation.torque", "2 values")),
    ("pendulum.gravity_model:=cosine", ("pendulum.gravity_model", "linear, sine")),
    ("noise.acceleration:=measured", ("noise.acceleration", "auto, true, filtered")),
    ("noise.acceleration_cutoff:=0.0", ("noise.acceleration_cutoff", "> 0")),
    ("noise.seed:=-3", ("noise.seed", ">= 0")),
    ("friction.coulomb:=[-1.0, 0.0]", ("friction.coulomb", ">= 0")),
    ("disturbance.frequency:=[1.0, .inf]", ("disturbance.frequency", "finite")),
])
def test_bad_values_are_refused_in_one_line_naming_the_parameter(text, words):
    with pytest.raises(BadInput) as e:
        parse_override(text)
    assert all(w in str(e.value) for w in words) and "\n" not in str(e.value), str(e.value)


def test_simulate_refuses_a_bad_condition_with_exit_code_2(ros_env):
    r = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "simulate", "-p", "noise.angle_std:=-1.0",
                        "--no-bag", "--out", "/nonexistent/never"], env=ros_env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "noise.angle_std must be >= 0" in r.stderr, r.stderr


def test_conditions_from_the_plants_values():
    values = Scenario.load("paper_craig", {"noise.angle_std": 1e-3, "saturation.torque": [10.0, 0.0]}).node_values(
        PENDULUM_PLANT)
    c = build.conditions_from(values)
    assert (c.angle_std, c.velocity_std, c.torque_limit, c.substeps) == (1e-3, 0.0, (10.0, 0.0), 10)
    assert build.conditions_from({}) == Conditions()  # a bag of an older run: the ideal plant
