"""sweep(): a batched sweep gives, run for run, the metrics of single runs configured through the scenario."""

import math

import pytest

from adaptive_pendulum.core.analysis import metrics
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.core.sim.sweep import chunk_size, sweep

SHORT = {"duration": 0.5}


def _close(a, b, path=""):
    """Recursive equality of two metrics dicts, floats to 1e-12 relative."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15) or (math.isnan(a) and math.isnan(b)), (path, a, b)
    else:
        assert a == b, path


@pytest.mark.parametrize("scenario, law, gains", [
    ("paper_gas_compact", "gas_compact", [[2.0, 2.0, 4.0, 20.0], [8.0, 1.0, 0.5, 40.0], [0.5, 3.0, 10.0, 5.0]]),
    ("paper_gas_neural", "gas_neural",
     [[1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0], [3.0] * 8, [0.2, 9.0, 20.0, 80.0] * 2]),
])
def test_sweep_equals_single_runs(scenario, law, gains):
    inits = [[1.0, 1.0, 0.8, 0.8], [2.0, 0.5, 1.5, 0.2], [1.33, 1.33, 1.0, 1.0]]
    ex = Experiment.from_scenario(Scenario.load(scenario, SHORT))
    own = ex.law.estimates.copy()
    # memory_mb this small forces one run per run_batch call for one of the cases: chunking must not matter
    for memory_mb in (256.0, 0.001):
        batch = sweep(ex, gains=gains, initial_estimates=inits, memory_mb=memory_mb)
        assert len(batch) == len(gains)
        for g, pi, m in zip(gains, inits, batch):
            single = Experiment.from_scenario(Scenario.load(scenario, {**SHORT, f"{law}.gamma": g,
                                                                       "initial_estimates": pi})).run()
            assert m.pop("sweep") == {"gains": g, "initial_estimates": pi}
            _close(metrics.of_run(single), m)
    assert (ex.law.estimates == own).all()  # the experiment's own law is untouched
    assert chunk_size(ex, 0.001) == 1


def test_sweep_runs_differ_and_bad_input_is_named():
    ex = Experiment.from_scenario(Scenario.load("paper_gas_compact", SHORT))
    a, b = sweep(ex, initial_estimates=[[1.0, 1.0, 0.8, 0.8], [2.0, 2.0, 0.1, 0.1]])
    assert a["parameters"]["I1"]["final"] != b["parameters"]["I1"]["final"]
    with pytest.raises(ValueError, match="2 gain sets but 1 initial"):
        sweep(ex, gains=[[1.0] * 4, [2.0] * 4], initial_estimates=[[1.0] * 4])
    with pytest.raises(ValueError, match="needs 4 values"):
        sweep(ex, gains=[[1.0] * 3])
