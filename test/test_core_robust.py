"""The robust modifications (core/laws/robust.py, kernels/robust.py; doc/robustness.md): each law's step with each
modification against the equation written out in NumPy here; a live change through the feedforward stepper's
request path; batched modifications equal single runs; what the Lyapunov monitor (20) says under each; refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_pendulum.core.analysis import metrics
from adaptive_pendulum.core.analysis.monitors import Live
from adaptive_pendulum.core.errors import BadInput
from adaptive_pendulum.core.laws import LAWS
from adaptive_pendulum.core.laws.robust import MODIFICATIONS, Robust
from adaptive_pendulum.core.model.pendulum import Pendulum, compact_to_weights
from adaptive_pendulum.core.params.scenario import Scenario, ScenarioError
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.sim.feedforward import Feedforward
from adaptive_pendulum.core.sim.sweep import batch_inputs
from adaptive_pendulum.graph import FEEDFORWARD_CONTROLLER

P = Pendulum()
DT = 1e-4
INIT = np.array([1.0, 1.0, 0.8, 0.8])


def sample(rng):
    d = np.array([0.3, 1.2, 0.5, -0.4, 3.0, -2.0]) + rng.normal(scale=0.1, size=6)
    x = d[:4] + rng.normal(scale=0.05, size=4)
    return d, x, rng.normal(scale=2.0, size=2)


def pure_step(law, d, x, acc) -> np.ndarray:
    """The pure law's increment of one sample, as the law itself computes it."""
    before = law.estimates.copy()
    law.adapt(d, x, acc)
    step = law.estimates - before
    law.estimates[:] = before
    return step


def ef_norm(d, x) -> float:
    e = (d[2:4] - x[2:4]) + (d[0:2] - x[0:2])  # (43) with psi = 1
    return float(np.hypot(*e))


@pytest.mark.parametrize("name", list(LAWS))
def test_each_modification_is_its_equation(name):
    rng = np.random.default_rng(2)
    for _ in range(5):
        d, x, acc = sample(rng)
        pure = LAWS[name](P, DT)
        pure.estimates *= 1.0 + rng.normal(scale=0.1, size=pure.estimates.size)
        est = pure.estimates.copy()
        step = pure_step(pure, d, x, acc)
        prior = INIT if est.size == 4 else compact_to_weights(INIT, P.length, P.mgl)
        for m in MODIFICATIONS:
            r = Robust(modification=m, sigma=0.3, nu=4.0, dead_zone=0.5 * ef_norm(d, x),
                       lower=(1.2, 1.2, 0.9, 0.9), upper=(1.4, 1.4, 1.1, 1.1))
            law = LAWS[name](P, DT, robust=r)
            law.estimates[:] = est
            law.adapt(d, x, acc)
            if m == "none":
                want = est + step
            elif m == "sigma":
                want = est + step - DT * 0.3 * (est - prior)
            elif m == "e_mod":
                want = est + step - DT * 4.0 * ef_norm(d, x) * (est - prior)
            elif m == "dead_zone":
                want = est + 0.5 * step  # |E_f| is twice the width: the signal halved
            else:
                lo, hi = r.bounds(est.size, P.length, P.mgl)
                want = np.clip(est + step, lo, hi)
            if name == "craig":
                want[:2] = np.maximum(want[:2], law.inertia_min)
            np.testing.assert_allclose(law.estimates, want, rtol=1e-13, atol=1e-15, err_msg=f"{name} {m}")
            if m == "none":
                assert np.array_equal(law.estimates, est + step)  # the paper's step, bit for bit


def test_dead_zone_stops_learning_inside_the_zone():
    d, x, acc = sample(np.random.default_rng(3))
    for cls in LAWS.values():
        law = cls(P, DT, robust=Robust(modification="dead_zone", dead_zone=1.01 * ef_norm(d, x)))
        before = law.estimates.copy()
        law.adapt(d, x, acc)
        assert np.array_equal(law.estimates, before), cls.name


def test_projection_box_maps_through_37_for_the_weights():
    lo, hi = Robust(lower=(1.0, 1.1, 0.5, 0.6), upper=(2.0, 2.1, 1.5, 1.6)).bounds(8, 2.0, 9.81)
    np.testing.assert_allclose(lo, [1.0, 2.0, 9.81 + 2.4, -6.4, 1.1, -6.0, -6.4, 9.81 + 2.4])
    np.testing.assert_allclose(hi, [2.0, 6.0, 9.81 + 6.4, -2.4, 2.1, -2.0, -2.4, 9.81 + 6.4])


def test_a_live_change_applies_at_the_next_sample_and_starts_a_segment():
    """The node's request path (core/sim/feedforward.Feedforward.request): sample k+1 adapts with the new
    modification, and the segment records it."""
    values = Scenario.load("paper_gas_compact").node_values(FEEDFORWARD_CONTROLLER)
    ff = Feedforward(values)
    rng = np.random.default_rng(4)
    for k in range(3):
        ff.step(k, *sample(rng)[:2])
    ff.request({**values, "robust.modification": "sigma", "robust.sigma": 2.0})
    d, x, _ = sample(rng)
    ref = LAWS["gas_compact"](P, DT, robust=Robust(modification="sigma", sigma=2.0))
    ref.estimates[:] = ff.law.estimates
    ref.adapt(d, x)
    ff.step(3, d, x)
    assert np.array_equal(ff.law.estimates, ref.estimates)
    assert [s.gains.get("robust.modification") for s in ff.segments] == [None, "sigma"]
    assert ff.segments[1].start_k == 3 and ff.segments[1].gains["robust.sigma"] == 2.0


def test_batched_modifications_equal_single_runs():
    sc = Scenario.load("paper_craig", {"duration": 0.3, "noise.angle_std": 1e-3, "noise.velocity_std": 1e-3})
    ex = Experiment.from_scenario(sc)
    rs = [Robust(modification=m) for m in MODIFICATIONS]
    runs = ex.run_batch(*batch_inputs(ex, robust=rs))
    for m, run in zip(MODIFICATIONS, runs):
        single = Experiment.from_scenario(Scenario.load("paper_craig", {**sc.overrides, "robust.modification": m}))
        assert np.array_equal(single.run().estimates, run.estimates), m
    ends = {m: r.estimates[-1].tobytes() for m, r in zip(MODIFICATIONS, runs)}
    assert ends["projection"] == ends["none"]  # the default box (0.05..10) is never reached
    assert len(set(ends.values())) == len(MODIFICATIONS) - 1


def test_what_the_lyapunov_monitor_says_under_each_modification():
    for m in MODIFICATIONS:
        ex = Experiment.from_scenario(Scenario.load("paper_gas_neural", {"duration": 0.5, "robust.modification": m}))
        lv = metrics.of_run(ex.run())["lyapunov"]
        live = Live(ex.law, P, {"lyapunov.rate": 100.0}, DT)
        if m == "dead_zone":  # (26) does not hold: no V, and the live monitor publishes none
            assert lv is None and live.v is None
            continue
        assert live.v is not None and lv["increases"] >= 0
        assert ("statement" in lv) == (m != "none")
        if m in ("sigma", "e_mod"):
            assert "ultimately bounded" in lv["statement"]
    # projection with the true parameters outside the box: (26) is not guaranteed, V is not defined
    out = Experiment.from_scenario(Scenario.load("paper_gas_neural", {
        "duration": 0.2, "robust.modification": "projection", "robust.upper": [1.2, 2.0, 2.0, 2.0]}))
    assert metrics.of_run(out.run())["lyapunov"] is None


def test_crossed_bounds_and_bad_values_are_refused_in_one_line():
    Scenario.load("paper_craig", {"robust.lower": [0.5, 0.5, 3.0, 0.5]})  # below the default upper 10: fine
    with pytest.raises(ScenarioError) as e:
        Scenario.load("paper_craig", {"robust.lower": [0.5, 0.5, 3.0, 0.5], "robust.upper": [2.0, 2.0, 2.0, 2.0]})
    assert "robust.lower[2] = 3 is above robust.upper[2] = 2" in str(e.value) and "\n" not in str(e.value)
    for name, value, words in [("robust.modification", "leak", "none, sigma, e_mod, projection, dead_zone"),
                               ("robust.sigma", -1.0, ">= 0"), ("robust.dead_zone", math.nan, "finite"),
                               ("robust.upper", [1.0, 2.0], "4 values")]:
        with pytest.raises(ScenarioError) as e:
            Scenario.load("paper_craig", {name: value})
        assert name in str(e.value) and words in str(e.value), str(e.value)
    with pytest.raises(BadInput):
        Robust(modification="leak")
