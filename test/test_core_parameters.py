"""The parameter table (parameters.py): every default valid, bad values rejected with a reason naming the parameter."""

import pytest

from adaptive_pendulum.core.laws import LAWS
from adaptive_pendulum.core.params.table import BY_NAME, SPECS, defaults, specs_for
from adaptive_pendulum.graph import FEEDFORWARD_CONTROLLER, PD_CONTROLLER, PENDULUM_PLANT, TRAJECTORY_GENERATOR


def test_every_default_passes_its_own_check():
    for spec in SPECS:
        if spec.required:  # no default: unset is refused, naming the parameter
            assert spec.segment_types and spec.name in spec.check(None) and "not set" in spec.check(None)
        else:
            assert spec.check(spec.default) is None, spec.name
        assert spec.description and spec.nodes, spec.name
    assert len(BY_NAME) == len(SPECS)  # each name once


def test_law_gain_parameters_match_the_laws():
    """The table is the one home of every default (#21): the laws take their gains from it, the monitors their
    rates, and the table names exactly the laws there are."""
    from adaptive_pendulum.core.analysis import excitation, lyapunov
    from adaptive_pendulum.core.params.table import LAW_NAMES

    assert tuple(LAWS) == LAW_NAMES and BY_NAME["learning_law"].choices == LAW_NAMES
    for cls in LAWS.values():
        spec = BY_NAME[f"{cls.name}.{cls.gain_name}"]
        assert spec.default == list(cls.default_gains)
        assert spec.length == len(cls.default_gains)
    assert (excitation.DEFAULT_RHO, excitation.DEFAULT_RATE, lyapunov.DEFAULT_RATE) == (
        BY_NAME["excitation.rho"].default, BY_NAME["excitation.rate"].default, BY_NAME["lyapunov.rate"].default)


def test_paper_defaults():
    d = defaults()
    assert d["dt"] == 1e-4 and d["duration"] == 12.0
    assert d["kp"] == [25.0, 25.0] and d["kd"] == [10.0, 10.0] and d["psi"] == [1.0, 1.0]
    assert d["initial_estimates"] == [1.0, 1.0, 0.8, 0.8]
    assert d["craig.gamma"] == [1.0, 1.0, 2.0, 15.0] and d["gas_compact.gamma"] == [2.0, 2.0, 4.0, 20.0]
    assert d["gas_neural.gamma"] == [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0]
    assert d["delta.eta"] == [0.1] * 8
    assert d["pendulum.inertia"] == [1.33, 1.33] and d["pendulum.gravity"] == 9.81


@pytest.mark.parametrize("name,value,words", [
    ("craig.gamma", [1.0, -1.0, 2.0, 15.0], ["craig.gamma", ">= 0"]),
    ("kp", [-25.0, 25.0], ["kp", "-25"]),
    ("learning_law", "hebb", ["learning_law", "hebb", "gas_neural"]),
    ("integrator", "euler", ["integrator", "euler"]),
    ("gas_neural.gamma", [1.0, 5.0, 100.0, 50.0], ["gas_neural.gamma", "8", "4"]),
    ("kd", [10.0, 10.0, 10.0], ["kd", "2", "3"]),
    ("initial_estimates", [1.0, 1.0, 0.8], ["initial_estimates", "4"]),
    ("dt", 0.0, ["dt"]),
    ("duration", 0.0, ["duration", "> 0"]),
    ("dt", [1e-4], ["dt", "single value"]),
    ("psi", 1.0, ["psi", "array"]),
    ("learning_enabled", 1, ["learning_enabled", "true or false"]),
    ("kp", [25.0, "x"], ["kp", "number"]),
    ("kp", [25.0, float("nan")], ["kp", "finite"]),
    ("rk4_substeps", 2.5, ["rk4_substeps", "integer"]),
    ("craig.inertia_min", 0.0, ["craig.inertia_min"]),
    ("trajectory.types", ["circle"], ["trajectory.types", "circle"]),
    ("trajectory.types", [], ["trajectory.types", "empty"]),
])
def test_bad_values_are_rejected_with_a_reason(name, value, words):
    reason = BY_NAME[name].check(value)
    assert reason is not None
    assert "\n" not in reason
    for w in words:
        assert w in reason


@pytest.mark.parametrize("name,value", [
    ("craig.gamma", [0.0, 0.0, 0.0, 0.0]), ("kp", [0.0, 100.0]), ("dt", 1e-3), ("learning_law", "delta"),
    ("learning_stop_time", 5.0), ("learning_stop_time", -1.0), ("rk4_substeps", 4),
])
def test_good_values_pass(name, value):
    assert BY_NAME[name].check(value) is None


def test_coerce_makes_yaml_ints_doubles():
    assert BY_NAME["kp"].coerce([25, 25]) == [25.0, 25.0] and isinstance(BY_NAME["kp"].coerce([25, 25])[0], float)
    assert isinstance(BY_NAME["duration"].coerce(3), float)
    assert BY_NAME["rk4_substeps"].coerce(4) == 4 and isinstance(BY_NAME["rk4_substeps"].coerce(4), int)
    assert BY_NAME["learning_enabled"].coerce(True) is True


def test_owning_nodes():
    names = {n: {s.name for s in specs_for(n)}
             for n in (TRAJECTORY_GENERATOR, PENDULUM_PLANT, PD_CONTROLLER, FEEDFORWARD_CONTROLLER)}
    assert {"kp", "kd"} <= names[PD_CONTROLLER] and "learning_law" not in names[PD_CONTROLLER]
    assert "learning_law" in names[FEEDFORWARD_CONTROLLER] and "psi" in names[FEEDFORWARD_CONTROLLER]
    assert all("dt" in names[n] for n in (TRAJECTORY_GENERATOR, PENDULUM_PLANT, FEEDFORWARD_CONTROLLER))
    assert "pendulum.damping" in names[PENDULUM_PLANT]


def test_the_feedforward_reads_true_b_and_k_only_for_the_lyapunov_diagnostic():
    """b and k are the unknowns: the feedforward controller declares them for V of (20) only; its torques and
    estimates do not depend on them (only V does)."""
    import numpy as np

    from adaptive_pendulum.core.sim.feedforward import Feedforward
    from adaptive_pendulum.core.params.table import defaults

    d, x = np.array([0.1, 1.0, 0.5, -0.2, 3.0, -1.0]), np.array([0.09, 1.01, 0.4, -0.1])
    outs = []
    for b in (1.0, 3.0):
        values = {**{s.name: s.default for s in specs_for(FEEDFORWARD_CONTROLLER)}, "pendulum.damping": b,
                  "pendulum.stiffness": 2 * b,
                  "learning_law": "gas_neural", "lyapunov.rate": 1e4}
        ff = Feedforward(values)
        u = [ff.step(k, d, x).copy() for k in range(3)]
        outs.append((u, ff.law.estimates.copy(), ff.lyapunov[1][0]))
    assert all(np.array_equal(a, b) for a, b in zip(outs[0][0], outs[1][0]))
    assert np.array_equal(outs[0][1], outs[1][1])
    assert outs[0][2] != outs[1][2]
    assert set(defaults()) >= {"excitation.rho", "excitation.rate", "lyapunov.rate"}


def test_each_node_has_a_typed_view_of_its_parameters():
    """core/params/views.py (#21): one frozen dataclass per node, a field per parameter, values coerced."""
    import dataclasses

    from adaptive_pendulum.core.params.views import view
    from adaptive_pendulum.graph import NODES

    for node in NODES:
        specs = [s for s in specs_for(node) if not s.template]
        v = view(node, {s.name: s.default for s in specs})
        assert {f.name for f in dataclasses.fields(v)} == {s.name.replace(".", "_") for s in specs}, node
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(v, dataclasses.fields(v)[0].name, None)
    v = view(PENDULUM_PLANT, {**{s.name: s.default for s in specs_for(PENDULUM_PLANT) if not s.template},
                              "duration": 2})
    assert v.duration == 2.0 and isinstance(v.duration, float)
    assert v.pendulum_length == BY_NAME["pendulum.length"].default
