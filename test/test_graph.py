"""The distributed graph (separate processes, lockstep by stamp) against the offline core, live sets, failures."""

from __future__ import annotations

import time

import numpy as np
import pytest

from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.laws.gas_neural import GasNeural
from adaptive_pendulum.core.model.pendulum import Pendulum, compact_to_weights
from adaptive_pendulum.core.model.trajectory import Schedule
from adaptive_pendulum.core.params.scenario import Scenario, resolve
from adaptive_pendulum.app.reference import NODE_TOPICS
from graph_harness import NODES, RECORDER, Watcher, bag_samples, start_node, start_recorder, stop
from adaptive_pendulum.nodes.qos import profile

pytestmark = pytest.mark.timeout(180)


def offline(scenario: str, overrides: dict) -> np.ndarray:
    return Experiment.from_scenario(Scenario.load(scenario, overrides)).run().estimates


def start_graph(f, env, overrides: dict, plant_params: dict | None = None, namespace: str = "",
                bag=None) -> dict:
    """The four nodes, and with `bag` the real recorder (a member: the plant and the controllers wait for it)."""
    waits = RECORDER if bag is not None else {}
    plant = {**waits, **(plant_params or {})}
    own = {n: plant if n == "pendulum_plant" else {} if n == "trajectory_generator" else waits for n in NODES}
    procs = {"mcap_recorder": start_recorder(bag, f, env, namespace)} if bag is not None else {}
    return {**procs, **{n: start_node(n, f, env, {**overrides, **own[n]}, namespace) for n in NODES}}


def finish(procs, timeout: float = 120.0) -> dict[str, str]:
    """Wait for the plant's end and the recorder's bag (it closes by itself once every last sample is in)."""
    procs["pendulum_plant"].wait(timeout=timeout)
    if "mcap_recorder" in procs:
        procs["mcap_recorder"].wait(timeout=30)
    return stop(procs)


def run_graph(scenario: str, overrides: dict, env: dict, bag):
    procs = start_graph(resolve(scenario), env, overrides, bag=bag)
    try:
        out = finish(procs)
    finally:
        stop(procs)
    return procs, out, bag_samples(bag)


@pytest.mark.parametrize("scenario,overrides", [
    ("paper_craig", {"duration": 0.05}),
    ("paper_gas_compact", {"duration": 0.05}),
    ("paper_gas_neural", {"duration": 0.05}),
    ("paper_delta", {"duration": 0.05}),
    ("paper_non_pe", {"duration": 0.4, "dt": 0.001, "learning_stop_time": 0.2,
                      "trajectory.starts": [0.0, 0.3]}),
    ("paper_craig", {"duration": 0.5, "dt": 0.001}),
    ("paper_gas_compact", {"duration": 0.5, "dt": 0.001, "ff_lead": 0.5}),  # the hold-delay compensation (#17)
])
def test_graph_equals_offline_core(scenario, overrides, ros_env, tmp_path):
    procs, out, (estimates, states, _) = run_graph(scenario, overrides, ros_env, tmp_path / "bag")
    assert procs["pendulum_plant"].returncode == 0, out
    assert "run complete" in out["pendulum_plant"]
    ref = offline(scenario, overrides)
    assert sorted(estimates) == list(range(len(ref))), f"every sample's estimates in the bag ({len(states)} states)"
    got = np.array([estimates[k][1] for k in range(len(ref))])
    assert np.max(np.abs(got - ref)) <= 1e-9
    assert np.any(np.abs(got[-1] - got[0]) > 1e-6) or "non_pe" in scenario, "the estimates moved"


def test_live_law_switch_learning_off_and_rejected_sets(ros_env, tmp_path):
    """Sets through the feedforward's services while the graph runs; each takes effect at the sample its
    configuration report names, which the bag shows exactly (the watcher only tells how far the graph is at least)."""
    f = resolve("paper_gas_compact")
    w = Watcher(ros_env, 1e-3)
    procs = start_graph(f, ros_env, {"duration": 30.0, "dt": 0.001}, bag=tmp_path / "bag")

    def segment(**want) -> int | None:
        """The first sample of the newest segment the feedforward reported with these values."""
        got = [r.values["sample"] for r in list(w.reports) if r.kind == "configuration"
               and r.node == "feedforward_controller" and all(r.values.get(k) == v for k, v in want.items())]
        return got[-1] if got else None

    def past(k: int, timeout: float = 60) -> None:  # the watcher saw sample k: the graph is at least there
        assert w.wait_for(lambda: max(w.estimates, default=-1) > k, timeout), f"the graph stalled before {k}"

    try:
        past(200)
        # the live graph has exactly the documented topics of each node
        assert w.wait_for(lambda: set(NODE_TOPICS) <= set(w.node.get_node_names()), 30), w.node.get_node_names()
        for node, (pubs, subs) in NODE_TOPICS.items():
            pubs_all = {t for t, _ in w.node.get_publisher_names_and_types_by_node(node, "/")}
            assert f"/{node}/transition_event" in pubs_all, (node, pubs_all)  # a managed node (lifecycle_msgs)
            got_pubs = pubs_all - {"/rosout", "/parameter_events", f"/{node}/transition_event"}
            got_subs = ({t for t, _ in w.node.get_subscriber_names_and_types_by_node(node, "/")}
                        - {"/parameter_events", "/clock"})
            assert got_pubs == {"/" + t for t in pubs} | {"/diagnostics"}, (node, got_pubs)  # every node reports
            # and every managed node follows the plant's reports (end_with_run; the feedforward: pd_controller's gains)
            assert got_subs == ({"/" + t for t in subs} - {"/clock"}) | {"/diagnostics"}, (node, got_subs)
        # bad sets are rejected with a reason, nothing changes
        for values, word in [({"learning_law": "bogus"}, "learning_law"),
                             ({"gas_compact.gamma": [2.0, -1.0, 4.0, 20.0]}, "gas_compact.gamma"),
                             ({"dt": 0.01}, "read-only"), ({"kp": [25.0]}, "kp")]:
            res = w.set_parameters("feedforward_controller", values)
            assert not res[0].successful and word in res[0].reason, (values, res[0].reason)
        # live switch: compact -> 8 weights through (37)
        res = w.set_parameters("feedforward_controller", {"learning_law": "gas_neural"})
        assert res[0].successful, res[0].reason
        assert w.wait_for(lambda: segment(law="gas_neural") is not None, 30), "no report of the switch"
        switch = segment(law="gas_neural")
        past(switch + 10)
        # learning off, for at least 600 samples; then on again
        assert w.set_parameters("feedforward_controller", {"learning_enabled": False})[0].successful
        assert w.wait_for(lambda: segment(learning=False) is not None, 30), "no report of learning off"
        off = segment(learning=False)
        past(off + 600)
        assert w.set_parameters("feedforward_controller", {"learning_enabled": True})[0].successful
        assert w.wait_for(lambda: (segment(learning=True) or 0) > off, 30), "no report of learning on"
        on = segment(learning=True)
        past(on + 300)
    finally:
        out = stop(procs)  # the plant stops; the recorder drains to its last sample and closes the bag
        w.close()
    assert "Traceback" not in "".join(out.values())
    est, states, _ = bag_samples(tmp_path / "bag")
    assert est[switch - 1][0] == "t,I1,I2,b,k" and est[switch][0].startswith("t,w11")
    # the first 8-weight sample is (37) of the last compact estimates, adapted once with that sample's signal
    law = GasNeural(Pendulum(), 0.001)
    law.estimates[:] = compact_to_weights(est[switch - 1][1], 1.0, 9.81)
    law.adapt(Schedule().samples(switch, 1, 0.001)[0], states[switch])
    assert np.max(np.abs(est[switch][1] - law.estimates)) < 1e-9
    # frozen from the segment's first sample to the one before learning came back on, moving on both sides
    assert on - off >= 600
    assert all(np.array_equal(est[k][1], est[off][1]) for k in range(off, on)), "the estimates moved, learning off"
    assert not np.array_equal(est[off - 2][1], est[off - 1][1]), "learning was on up to the set"
    assert not np.array_equal(est[on][1], est[on - 1][1]), "learning on again: they move"


def test_two_namespaced_experiments_in_one_domain(ros_env, tmp_path):
    """-r __ns:=/exp1 and /exp2 side by side: each equals its own offline run (no cross-talk)."""
    runs = {"/exp1": ("paper_gas_neural", {"duration": 0.3, "dt": 0.001}),
            "/exp2": ("paper_craig", {"duration": 0.3, "dt": 0.001})}
    procs = {ns: start_graph(resolve(sc), ros_env, ov, namespace=ns, bag=tmp_path / ns.strip("/"))
             for ns, (sc, ov) in runs.items()}
    try:
        outs = {ns: finish(p) for ns, p in procs.items()}
    finally:
        for p in procs.values():
            stop(p)
    for ns, (sc, ov) in runs.items():
        assert procs[ns]["pendulum_plant"].returncode == 0, outs[ns]
        ref = offline(sc, ov)
        est, _, _ = bag_samples(tmp_path / ns.strip("/"))
        assert sorted(est) == list(range(len(ref)))
        assert np.max(np.abs(np.array([est[k][1] for k in range(len(ref))]) - ref)) <= 1e-9


def test_killed_controller_detected_within_timeout(ros_env):
    f = resolve("paper_gas_compact")
    w = Watcher(ros_env, 1e-3)
    procs = start_graph(f, ros_env, {"duration": 60.0, "dt": 0.001}, {"step_timeout": 1.0})
    try:
        assert w.wait_for(lambda: len(w.estimates) > 200, 60), "graph did not start"
        procs["feedforward_controller"].kill()
        t0 = time.monotonic()
        procs["pendulum_plant"].wait(timeout=30)
        elapsed = time.monotonic() - t0
    finally:
        out = stop(procs)
        w.close()
    assert procs["pendulum_plant"].returncode == 1
    assert elapsed < 10.0
    assert "feedforward/effort" in out["pendulum_plant"] and "Traceback" not in out["pendulum_plant"]


@pytest.mark.parametrize("node,params,words", [
    ("feedforward_controller", {"learning_law": "bogus"}, ("learning_law", "bogus")),
    ("feedforward_controller", {"gas_neural.gamma": [1.0, 2.0]}, ("gas_neural.gamma", "8 values")),
    ("pendulum_plant", {"duration": -1.0}, ("duration", "-1")),
    ("pd_controller", {"kd": [10.0, -1.0]}, ("kd", ">= 0")),
])
def test_bad_parameter_is_one_line_error(ros_env, node, params, words):
    p = start_node(node, resolve("paper_gas_compact"), ros_env, params)
    text = p.communicate(timeout=60)[0]
    assert p.returncode == 2
    assert all(w in text for w in words) and "Traceback" not in text, text


def test_malformed_params_file_is_one_line_error(ros_env, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    kp: [1, 2\n")
    p = start_node("pd_controller", bad, ros_env)
    text = p.communicate(timeout=60)[0]
    assert p.returncode == 2
    assert "pd_controller: error:" in text and "bad.yaml" in text and "Traceback" not in text


def test_malformed_message_stops_the_node_with_one_error_line(ros_env):
    """A JointState without positions: the node reports it and exits 1 (no crash of the EventsExecutor)."""
    from sensor_msgs.msg import JointState

    from adaptive_pendulum.wire import qos

    DATA_QOS = profile(qos.DATA)

    w = Watcher(ros_env, 1e-4)
    p = start_node("pd_controller", resolve("paper_gas_compact"), ros_env)
    try:
        pub = w.node.create_publisher(JointState, "joint_states", DATA_QOS)
        subscribed = lambda: any(i.node_name == "pd_controller"  # noqa: E731
                                 for i in w.node.get_subscriptions_info_by_topic("/joint_states"))
        assert w.wait_for(lambda: subscribed() and pub.get_subscription_count() >= 1, 60), (
            "pd_controller did not subscribe")
        time.sleep(0.3)
        pub.publish(JointState())
        try:
            p.wait(timeout=30)
        except Exception:  # noqa: BLE001 - reported below with the node's output
            pass
    finally:
        text = stop({"pd": p})["pd"]
        w.close()
    assert p.returncode == 1, text
    assert "joint_states callback" in text and "0 positions" in text
    assert "Segmentation" not in text and "Traceback" not in text
