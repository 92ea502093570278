"""The robust modifications are live parameters of feedforward_controller (doc/robustness.md): set from another
process through the node's parameter services (AsyncParameterClient, the path of `ros2 param set`), refused with a
reason naming the parameter, and in force from the next sample: each estimate update of the running graph follows
the modified law, through core/sim/feedforward.py's request path."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from adaptive_pendulum.core.laws.robust import Robust
from adaptive_pendulum.core.params.scenario import resolve
from graph_harness import NODES, Watcher, start_node, stop
from test_params_service import DT, law_ok, switch_point

pytestmark = pytest.mark.timeout(300)
FF = "feedforward_controller"


@pytest.fixture(scope="module")
def graph():
    from conftest import _domains

    env = {**os.environ, "ROS_DOMAIN_ID": str(next(_domains)), "PYTHONUNBUFFERED": "1"}
    w = Watcher(env, DT, data="all")
    procs = {n: start_node(n, resolve("paper_craig"), env, {"duration": 120.0, "dt": DT,
                                                            **({"wait_for_nodes": ["test_watcher"]}
                                                               if n == "pendulum_plant" else {})})
             for n in NODES}
    try:
        assert w.wait_for(lambda: len(w.estimates) > 300, 90), "the graph did not start"
        yield w
    finally:
        out = stop(procs)
        w.close()
        for name, text in out.items():
            assert "Traceback" not in text, (name, text[-3000:])


def effect_window(w: Watcher, ok_new, k0: int, settle: int = 200, wait: float = 240.0) -> list[int]:
    """test_params_service's window, with a longer wait: the samples from k0 - settle on, once the new value has
    held for the last `settle` samples the watcher has (a loaded machine runs the graph slowly)."""
    def settled():
        ks = sorted(k for k in list(w.estimates) if k >= k0 - settle and k in w.states)
        return len(ks) > 2 * settle and all(ok_new(k) for k in ks[-settle:])
    assert w.wait_for(settled, wait), "the new value never took effect"
    return sorted(k for k in list(w.estimates) if k >= k0 - settle and k in w.states)


def test_bad_robust_values_are_refused_naming_the_parameter(graph):
    w = graph
    for name, value, words in [("robust.modification", "leak", ("robust.modification", "sigma", "dead_zone")),
                               ("robust.sigma", -1.0, ("robust.sigma", "0")),  # rclpy's range check, or ours
                               ("robust.nu", math.nan, ("robust.nu",)),
                               ("robust.lower", [0.5, 0.5, 0.5], ("robust.lower", "4 values"))]:
        before = w.get_params(FF, [name])[name]
        (res,) = w.set_params(FF, {name: value})
        assert not res.successful and all(x in res.reason for x in words), (name, res.reason)
        assert w.get_params(FF, [name])[name] == before


def test_a_modification_set_live_is_in_force_from_the_next_sample(graph):
    w = graph
    pure = law_ok(w, "craig")
    for settings in ({"robust.sigma": 3.0, "robust.modification": "sigma"},
                     {"robust.nu": 40.0, "robust.modification": "e_mod"},
                     {"robust.dead_zone": 1e3, "robust.modification": "dead_zone"}):
        # k0 before the set: the graph is past it when the set lands (taken after, a fast graph may have run more
        # than the window's margin past the switch while the set and the get were answered)
        k0 = max(w.estimates)
        results = w.set_params(FF, settings)
        assert all(r.successful for r in results), [r.reason for r in results]
        assert w.get_params(FF, list(settings)) == settings
        robust = Robust.of(settings)
        modified = law_ok(w, "craig", robust=robust)
        try:
            switch_point(pure, modified, effect_window(w, modified, k0))
            k0 = max(w.estimates)
            (res,) = w.set_params(FF, {"robust.modification": "none"})  # back to the paper's law
            assert res.successful
            switch_point(modified, pure, effect_window(w, pure, k0))
        except AssertionError as exc:
            raise AssertionError(f"{settings}: {exc}") from None
    # the dead zone of 1e3 rad/s held the estimates still while it was in force
    frozen = law_ok(w, "craig", robust=Robust(modification="dead_zone", dead_zone=1e3))
    assert any(frozen(k) and np.array_equal(w.estimates[k][1], w.estimates[k - 1][1]) for k in list(w.estimates)
               if k - 1 in w.estimates)
