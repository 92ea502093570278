"""Parameters through the nodes' own services, from another process, with rclpy's AsyncParameterClient (the path
`ros2 param set|get|load` takes): valid arrays are accepted, read back equal and take effect at the next sample
(seen in the torques and the estimates); bad values are refused with a reason naming the parameter and the bound,
and every refusal is reported on diagnostics."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml

from adaptive_pendulum.core.laws import LAWS
from adaptive_pendulum.core.model.pendulum import Pendulum
from adaptive_pendulum.core.params.scenario import resolve
from adaptive_pendulum.core.model.trajectory import Schedule
from graph_harness import NODES, Watcher, start_node, stop

pytestmark = pytest.mark.timeout(300)

DT = 1e-3
ARRAYS = {  # every live array parameter, with a valid new value, its length and its upper bound
    ("pd_controller", "kp"): [30.0, 28.0],
    ("pd_controller", "kd"): [11.0, 9.0],
    ("feedforward_controller", "psi"): [1.5, 0.5],
    ("feedforward_controller", "gas_compact.gamma"): [4.0, 4.0, 8.0, 40.0],
    ("feedforward_controller", "gas_neural.gamma"): [2.0, 5.0, 100.0, 50.0, 2.0, 5.0, 50.0, 100.0],
    ("feedforward_controller", "delta.eta"): [0.004] * 8,
    ("feedforward_controller", "craig.gamma"): [2.0, 2.0, 4.0, 30.0],
}


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """The graph at dt = 1 ms for two minutes of simulated time. The test's watcher is a member, as the recorder is
    (#19): the plant stays within its window of it, so the checks below see every sample on any machine."""
    import os

    from conftest import _domains

    env = {**os.environ, "ROS_DOMAIN_ID": str(next(_domains)), "PYTHONUNBUFFERED": "1"}
    f = resolve("paper_gas_compact")
    w = Watcher(env, DT, data="all", member=True)
    procs = {n: start_node(n, f, env, {"duration": 120.0, "dt": DT,
                                       **({"wait_for_nodes": ["test_watcher"]} if n == "pendulum_plant" else {})})
             for n in NODES}
    try:
        assert w.wait_for(lambda: len(w.estimates) > 300, 90), "the graph did not start"
        yield w, procs
    finally:
        out = stop(procs)
        w.close()
        for name, text in out.items():
            print(f"--- {name}\n{text[-3000:]}")
            assert "Traceback" not in text, (name, text)


def desired(k: int) -> np.ndarray:
    return Schedule().samples(k, 1, DT)[0]


def wait_samples(w: Watcher, n: int) -> int:
    k0 = max(w.estimates)
    assert w.wait_for(lambda: max(w.estimates) > k0 + n and max(w.states) > k0 + n, 60), "the graph stalled"
    return k0


def effect_window(w: Watcher, store: dict, ok_new, k0: int, settle: int = 200) -> list[int]:
    """The samples from k0 - settle on whose check can be computed (the watcher has what it needs: it may miss
    samples), once the new value has held for the last `settle` of them (the watcher may lag the graph: the set
    lands at a sample it has not seen yet)."""
    def known():
        return [k for k in sorted(list(store)) if k >= k0 - settle and ok_new(k) is not None]

    def settled():
        ks = known()
        return len(ks) > 2 * settle and all(ok_new(k) for k in ks[-settle:])
    assert w.wait_for(settled, 60), "the new value never took effect"
    return known()


def switch_point(ok_old, ok_new, ks: list[int]) -> int:
    """The one sample from which ok_new holds for every later k and ok_old for every earlier one (of the samples
    whose checks can be computed)."""
    first = next((k for k in ks if ok_new(k) and all(ok_new(j) for j in ks if j >= k)), None)
    assert first is not None, "the new value never took effect"
    assert first > ks[0], "the new value held before it was set"
    bad = [j for j in ks if j < first and not ok_old(j)]
    assert not bad, f"the old value did not hold up to the switch at {first}: samples {bad[:5]} of {ks[0]}..{ks[-1]}"
    return first


def pd_ok(w, kp, kd):
    def ok(k):
        if k not in w.states or k not in w.efforts["pd/effort"]:
            return None  # the watcher missed this sample
        d, x = desired(k), w.states[k]
        want = np.asarray(kp) * (d[0:2] - x[0:2]) + np.asarray(kd) * (d[2:4] - x[2:4])
        return np.allclose(w.efforts["pd/effort"][k], want, rtol=1e-12, atol=1e-12)
    return ok


def law_ok(w, law: str, **settings):
    """Does the estimate at k follow from the one at k-1 under `law` with these settings? (Craig adapts k-1 at k.)"""
    cls = LAWS[law]

    def ok(k):
        prev, cur = w.estimates.get(k - 1), w.estimates.get(k)
        j = k if cls.adapt_first else k - 1
        if prev is None or cur is None or j not in w.states or (cls.needs_acceleration and j not in w.accelerations):
            return None  # the watcher missed one of the samples the check needs
        if prev[0] != cur[0] or len(cur[1]) != len(cls.labels):
            return False
        m = cls(Pendulum(), DT, **settings)
        m.estimates[:] = prev[1]
        m.adapt(desired(j), w.states[j], w.accelerations.get(j))
        return np.allclose(m.estimates, cur[1], rtol=1e-10, atol=1e-12)
    return ok


BAD = [  # (value maker, words of the reason)
    (lambda v: [math.nan] + v[1:], ("must be finite",)),
    (lambda v: [math.inf] + v[1:], ("must be finite",)),
    (lambda v: v + [1.0], ("needs", "values")),
    (lambda v: [-1.0] + v[1:], (">= 0",)),
    (lambda v: [2e9] + v[1:], ("<= 1e+09",)),
]


def test_bad_arrays_are_refused_with_the_parameter_and_the_bound(graph):
    w, _ = graph
    for (node, name), good in ARRAYS.items():
        before = w.get_params(node, [name])[name]
        for make, words in BAD:
            (res,) = w.set_params(node, {name: make(good)})
            assert not res.successful, (node, name, make(good))
            assert name in res.reason and all(x in res.reason for x in words), (node, name, res.reason)
        assert w.get_params(node, [name])[name] == before, "a refused set changed the value"
    # one owner per gain (#20): the feedforward's kp and kd follow pd_controller's, a set there is refused
    for name in ("kp", "kd"):
        (res,) = w.set_params("feedforward_controller", {name: [20.0, 20.0]})
        assert not res.successful and "belongs to pd_controller" in res.reason, res.reason
    # scalars through rclpy's own range checks and ours; read-only parameters
    for node, name, value, words in [("pendulum_plant", "state_bound", math.nan, ("state_bound",)),
                                     ("pendulum_plant", "step_timeout", -1.0, ("step_timeout",)),
                                     ("pendulum_plant", "on_timeout", "later", ("on_timeout", "stop", "hold")),
                                     ("feedforward_controller", "learning_law", "bogus", ("learning_law", "craig")),
                                     ("feedforward_controller", "dt", 0.01, ("dt", "read-only"))]:
        (res,) = w.set_params(node, {name: value})
        assert not res.successful and all(x in res.reason for x in words), (node, name, res.reason)
    # every refusal is reported as data on diagnostics, with the parameter and the reason
    assert w.wait_for(lambda: len([r for r in w.reports if r.kind == "parameters"]) >= len(ARRAYS) * len(BAD) + 5, 10)
    refused = {(r.node, r.values["name"]) for r in w.reports if r.kind == "parameters"}
    assert set(ARRAYS) <= refused and ("feedforward_controller", "dt") in refused


def test_valid_arrays_are_accepted_read_back_equal_and_take_effect_at_the_next_sample(graph):
    w, _ = graph
    # the PD torques: kp, then kd, each from the sample pd_controller announces; the feedforward follows (#20)
    kp, kd = [25.0, 25.0], [10.0, 10.0]
    for name in ("kp", "kd"):
        new = ARRAYS[("pd_controller", name)]
        k0 = max(w.efforts["pd/effort"])  # before the set: the graph is past it when the set lands
        (res,) = w.set_params("pd_controller", {name: new})
        assert res.successful, res.reason
        assert w.get_params("pd_controller", [name])[name] == new
        announced = lambda: [r.values["sample"] for r in list(w.reports) if r.kind == "configuration"  # noqa: E731
                             and r.node == "pd_controller" and r.values.get(name) == new]
        assert w.wait_for(announced, 30), f"pd_controller did not announce {name}"
        old_kp, old_kd = kp, kd
        kp, kd = (new, kd) if name == "kp" else (kp, new)
        ks = effect_window(w, w.efforts["pd/effort"], pd_ok(w, kp, kd), k0)
        assert switch_point(pd_ok(w, old_kp, old_kd), pd_ok(w, kp, kd), ks) == announced()[0]
        assert w.wait_for(lambda: w.get_params("feedforward_controller", [name])[name] == new, 30), \
            "the feedforward did not follow pd_controller's gain"
        ff_seg = lambda: [r.values["sample"] for r in list(w.reports) if r.kind == "configuration"  # noqa: E731
                          and r.node == "feedforward_controller" and r.values.get("gains", {}).get(name) == new]
        assert w.wait_for(ff_seg, 30) and ff_seg()[0] == announced()[0], "the feedforward's segment starts elsewhere"
    # the feedforward: each law's gains, kp, kd and psi, each seen in the estimates' update
    ff = {"kp": kp, "kd": kd, "psi": [1.0, 1.0]}  # the feedforward follows pd_controller's gains
    gains = {law: list(cls.default_gains) for law, cls in LAWS.items()}
    for law, names in [("gas_compact", ("gas_compact.gamma", "psi")), ("gas_neural", ("gas_neural.gamma",)),
                       ("delta", ("delta.eta",)), ("craig", ("craig.gamma",))]:
        if law == "delta":  # Table II's eta diverges at dt = 1 ms (doc/paper-notes.md#17): a smaller one first
            gains["delta"] = [0.01] * 8
            assert w.set_params("feedforward_controller", {"delta.eta": gains["delta"]})[0].successful
        if law != "gas_compact":
            (res,) = w.set_params("feedforward_controller", {"learning_law": law})
            assert res.successful, res.reason
            # the node reports the new segment (law, from which sample) on diagnostics: wait until the watcher is
            # past it
            switched = lambda: [r.values["sample"] for r in list(w.reports) if r.kind == "configuration"  # noqa: E731
                                and r.values.get("law") == law]
            assert w.wait_for(switched, 60), f"no configuration report for {law}"
            assert w.wait_for(lambda: max(w.estimates) > switched()[0] + 250, 60), "the graph stalled"
        for name in names:
            new = ARRAYS[("feedforward_controller", name)]
            before = dict(ff, gains=gains[law])
            if name.startswith(law):
                gains[law] = new
            else:
                ff[name] = new
            k0 = max(w.estimates)  # before the set: the graph is past it when the set lands
            (res,) = w.set_params("feedforward_controller", {name: new})
            assert res.successful, (name, res.reason)
            assert w.get_params("feedforward_controller", [name])[name] == new
            try:
                ks = effect_window(w, w.estimates, law_ok(w, law, **ff, gains=gains[law]), k0)
                switch_point(law_ok(w, law, **before), law_ok(w, law, **ff, gains=gains[law]), ks)
            except AssertionError as exc:
                raise AssertionError(f"{law} {name}: {exc}") from None


def test_ros2_param_load_sets_every_live_parameter_and_refuses_only_read_only_ones(graph, tmp_path):
    w, _ = graph
    files = {
        "pd_controller": {"kp": [24.0, 24.0], "kd": [9.5, 9.5]},
        "feedforward_controller": {"psi": [1.0, 1.0],
                                   "learning_law": "gas_neural", "learning_enabled": True, "learning_stop_time": -1.0,
                                   "lump_inertia": False, "craig.inertia_min": 0.05,
                                   "craig.gamma": [1.0, 1.0, 2.0, 15.0], "gas_compact.gamma": [2.0, 2.0, 4.0, 20.0],
                                   "gas_neural.gamma": [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0],
                                   "delta.eta": [0.1] * 8},
        "pendulum_plant": {"state_bound": 500.0, "step_timeout": 3.0, "on_timeout": "stop", "clock_every": 10,
                           "startup_timeout": 60.0},
    }
    for node, values in files.items():
        path = tmp_path / f"{node}.yaml"
        # as ros2 param dump
        path.write_text(yaml.safe_dump({f"/{node}": {"ros__parameters": values}}, sort_keys=False))
        results = w.load_params(node, path)
        assert len(results) == len(values) and all(r.successful for r in results), [r.reason for r in results]
        assert w.get_params(node, list(values)) == values
    # a dump of every parameter: the live ones load, each read-only one is refused as such
    dump = {"dt": DT, "psi": [1.0, 1.0], "kp": [25.0, 25.0], "initial_estimates": [1.0, 1.0, 0.8, 0.8]}
    path = tmp_path / "dump.yaml"
    path.write_text(yaml.safe_dump({"/feedforward_controller": {"ros__parameters": dump}}, sort_keys=False))
    results = dict(zip(dump, w.load_params("feedforward_controller", path)))
    assert results["psi"].successful
    assert not results["kp"].successful and "belongs to pd_controller" in results["kp"].reason
    assert not results["dt"].successful and "read-only" in results["dt"].reason
    assert not results["initial_estimates"].successful and "read-only" in results["initial_estimates"].reason
    time.sleep(0.1)
