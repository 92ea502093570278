"""core/feedforward.py: the feedforward node's stepper runs exactly the offline loop's sequence, switches laws
through (37) between samples, keeps segments, and warm_up() leaves no kernel to compile on the hot path."""

from __future__ import annotations

import numpy as np
import pytest

from adaptive_pendulum.core.sim import feedforward
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.graph import FEEDFORWARD_CONTROLLER
from adaptive_pendulum.core.model.pendulum import compact_to_weights
from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.wire import codecs


def stepped(scenario: str, overrides: dict):
    """The offline run, and the stepper fed the run's own samples as the node receives them (decoded messages)."""
    sc = Scenario.load(scenario, overrides)
    run = Experiment.from_scenario(sc).run()
    ff = feedforward.Feedforward(sc.node_values(FEEDFORWARD_CONTROLLER))
    dt = ff.dt
    des = codecs.Desired(dt)
    k0, rows = des.decode(des.encode(0, run.desired))  # the desired rows as the node holds them
    states = codecs.JointStates(dt)
    est, uff = [], []
    for k in range(run.t.size):
        _, x = states.decode(states.encode(k, run.state[k], np.zeros(2)))
        need = ff.waiting_for()
        uff.append(ff.step(k, rows[k], x, None if need is None else run.acceleration[need]).copy())
        est.append(ff.law.estimates.copy())
    return run, ff, np.array(est), np.array(uff)


@pytest.mark.parametrize("scenario,overrides", [
    ("paper_craig", {"duration": 0.3}), ("paper_gas_compact", {"duration": 0.3}),
    ("paper_gas_neural", {"duration": 0.3}), ("paper_delta", {"duration": 0.3}),
    ("paper_non_pe", {"duration": 0.4, "dt": 0.001, "learning_stop_time": 0.2, "trajectory.starts": [0.0, 0.3]}),
])
def test_the_stepper_runs_the_offline_loops_sequence(scenario, overrides):
    run, ff, est, uff = stepped(scenario, overrides)
    assert np.array_equal(est, run.estimates), "estimates differ from the offline loop's (bit for bit)"
    assert np.array_equal(uff, run.ff_torque), "u_FF differs from the offline loop's (bit for bit)"
    offline = [(s.law, s.start_k, s.learning) for s in run.experiment.segments()]
    assert [(s.law, s.start_k, s.learning) for s in ff.segments] == offline


@pytest.mark.parametrize("scenario", ["paper_craig", "paper_gas_neural"])
def test_the_monitors_only_observe(scenario):
    """Monitors on (every block of 10 samples, V every sample) or off: the same estimates and torques bit for bit,
    and the offline loop's."""
    on = stepped(scenario, {"duration": 0.3, "excitation.rate": 1000.0, "lyapunov.rate": 1e4})
    off = stepped(scenario, {"duration": 0.3, "excitation.rate": 0.0, "lyapunov.rate": 0.0})
    assert np.array_equal(on[2], off[2]) and np.array_equal(on[3], off[3])
    assert np.array_equal(on[2], on[0].estimates)
    assert on[1].monitors.excitation is not None and off[1].monitors.excitation is None


def test_a_switch_applies_between_samples_through_37():
    sc = Scenario.load("paper_gas_compact", {"duration": 0.1})
    values = sc.node_values(FEEDFORWARD_CONTROLLER)
    ff = feedforward.Feedforward(values)
    d, x = np.array([0.1, 0.9, 0.2, -0.1, 0.0, 0.3]), np.array([0.0, 1.0, 0.0, 0.0])
    for k in range(5):
        ff.step(k, d, x)
    before = ff.law.estimates.copy()
    ff.request({**values, "learning_law": "delta", "learning_enabled": False})
    assert ff.law.name == "gas_compact", "a request waits for the next step"
    ff.step(5, d, x)
    assert ff.law.name == "delta" and ff.switches == [(5, "gas_compact", "delta")]
    assert np.allclose(ff.law.estimates, compact_to_weights(before, 1.0, 9.81))  # learning off: (37) only
    assert [(s.law, s.start_k, s.end_k, s.learning) for s in ff.segments] == [
        ("gas_compact", 0, 4, True), ("delta", 5, None, False)]
    assert [s.start_k for s in ff.unannounced()] == [0, 5] and ff.unannounced() == []


def test_warm_up_compiles_every_signature_the_node_uses():
    feedforward.warm_up()
    before = {f: len(f.signatures) for f in (feedforward.output, feedforward.after)}
    for scenario in ("paper_craig", "paper_gas_neural"):
        stepped(scenario, {"duration": 0.01})
    assert {f: len(f.signatures) for f in before} == before, "a sample compiled a new kernel signature"
