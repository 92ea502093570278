"""The node classes in this process: construct a node, feed it the raw messages its subscriptions receive, read what
it publishes (every publish goes through ParametrizedNode.send, captured here). Beside the subprocess tests, these
check each node's I/O against the offline core exactly, without a middleware in between."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

from adaptive_pendulum.core.analysis import monitors
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.nodes.params import ParametrizedNode, StartupError
from adaptive_pendulum.wire import codecs, status
from adaptive_pendulum.wire import topics as T

DT = 1e-3


@pytest.fixture(scope="module")
def ctx():
    c = rclpy.Context()
    rclpy.init(context=c)
    yield c
    rclpy.try_shutdown(context=c)


@pytest.fixture
def sent(monkeypatch):
    """Every message a node publishes: (topic, bytes), in order."""
    out: list[tuple[str, bytes]] = []
    monkeypatch.setattr(ParametrizedNode, "send",
                        lambda self, pub, data: out.append((pub.topic_name.lstrip("/"), data)))
    return out


def overrides(scenario: str, extra: dict | None = None) -> tuple[list[Parameter], object]:
    sc = Scenario.load(scenario, {"duration": 0.2, "dt": DT, **(extra or {})})
    values = {**sc.sections[0][1], **sc.overrides}
    return [Parameter(k, value=v) for k, v in values.items()], Experiment.from_scenario(sc).run()


def active(cls, **kwargs):
    """A managed node stepped to active as `autostart` does (configure, activate)."""
    node = cls(context=kwargs.pop("context"), **kwargs)
    why = node.autostart()
    if why:
        node.destroy_node()
        raise StartupError(why)
    return node


def of(sent, topic):
    return [data for t, data in sent if t == topic]


def test_pd_controller_publishes_8_and_takes_a_live_kp_lead_samples_after_the_set(ctx, sent):
    """A set is announced at once and in force `lead` samples on (core/sync/gains.py), in both controllers."""
    from adaptive_pendulum.nodes.pd_controller import PdController

    params, run = overrides("paper_gas_compact", {"duration": 1.0})
    node = active(PdController, context=ctx, parameter_overrides=params)
    try:
        node.started = True  # no recorder to wait for
        node.on_desired(codecs.Desired(DT).encode(0, run.desired))
        states = codecs.JointStates(DT)
        k_from, n = 24 + node.lead, 50 + node.lead
        for k in range(n):
            if k == 25:
                assert node.set_parameters([Parameter("kp", value=[30.0, 20.0])])[0].successful
                node.poll()  # what the executor's timer does between two samples
            node.on_state(states.encode(k, run.state[k], np.zeros(2)))
        got = [codecs.Effort(DT).decode(d) for d in of(sent, T.PD_EFFORT)]
        assert [k for k, _ in got] == list(range(n))
        e, de = run.desired[:n, 0:2] - run.state[:n, 0:2], run.desired[:n, 2:4] - run.state[:n, 2:4]
        kp = np.where(np.arange(n)[:, None] < k_from, [25.0, 25.0], [30.0, 20.0])
        assert np.array_equal(np.array([u for _, u in got]), kp * e + 10.0 * de)
    finally:
        node.destroy_node()


def test_feedforward_controller_publishes_the_offline_runs_estimates_for_every_law(ctx, sent):
    from adaptive_pendulum.nodes.feedforward_controller import FeedforwardController

    for scenario in ("paper_craig", "paper_gas_compact", "paper_gas_neural"):
        sent.clear()
        params, run = overrides(scenario)
        node = active(FeedforwardController, context=ctx, parameter_overrides=params)
        try:
            node.started = True
            node.on_desired(codecs.Desired(DT).encode(0, run.desired))
            states, acc = codecs.JointStates(DT), codecs.accelerations(DT)
            for k in range(run.t.size):  # the plant's order: joint_states k, then (after the efforts) acceleration k
                node.on_state(states.encode(k, run.state[k], np.zeros(2)))
                node.on_acceleration(acc.encode(k, run.acceleration[k]))
            rows = codecs.estimates(DT, run.experiment.law.labels)
            est = np.array([rows.decode(d)[1] for d in of(sent, T.ESTIMATES)])
            assert np.array_equal(est, run.estimates), scenario
            uff = np.array([codecs.Effort(DT).decode(d)[1] for d in of(sent, T.FF_EFFORT)])
            assert np.array_equal(uff, run.ff_torque), scenario  # the offline loop's own u_FF, bit for bit
            # the monitors: the rows the offline run's bag holds (core/monitors.published), bit for bit
            law = run.experiment.law
            exc, lyap = monitors.published(law, {}, DT, run.desired, run.state, run.estimates, run.acceleration)
            got = [codecs.excitation(DT, law.labels).decode(d) for d in of(sent, T.EXCITATION)]
            assert len(got) == 2 and [k for k, _ in got] == exc[0].tolist(), scenario  # 10 Hz: blocks of 100
            assert np.array_equal(np.array([v for _, v in got]), exc[1]), scenario
            got = [codecs.lyapunov(DT).decode(d) for d in of(sent, T.LYAPUNOV)]
            if lyap is None:
                assert scenario == "paper_craig" and not got
            else:  # 100 Hz: every 10 samples from k = 0
                assert [k for k, _ in got] == list(range(0, run.t.size, 10)) == lyap[0].tolist()
                assert np.array_equal(np.array([v for _, v in got]), lyap[1]), scenario
        finally:
            node.destroy_node()


def test_pendulum_plant_integrates_the_summed_contributions_like_the_offline_loop(ctx, sent):
    from adaptive_pendulum.nodes.pendulum_plant import PendulumPlant

    params, run = overrides("paper_gas_neural")
    node = active(PendulumPlant, context=ctx, parameter_overrides=params)
    reports = []
    node.status_pub.publish = lambda msg: reports.extend(status.reports_of(msg))
    try:
        node.loop.begin()  # sample 0 (no peers to wait for)
        effort = codecs.Effort(DT)
        for k in range(run.t.size):
            node.on_effort(1, effort.encode(k, run.ff_torque[k]))  # either order: matched by stamp
            node.on_effort(0, effort.encode(k, run.pd_torque[k]))
        states = [codecs.JointStates(DT).decode(d) for d in of(sent, T.JOINT_STATES)]
        assert [k for k, _ in states] == list(range(run.t.size))
        assert np.allclose(np.array([x for _, x in states]), run.state, rtol=0, atol=1e-12)
        acc = np.array([codecs.accelerations(DT).decode(d)[1] for d in of(sent, T.ACCELERATION)])
        assert np.allclose(acc, run.acceleration, rtol=0, atol=1e-9)
        assert len(of(sent, T.CLOCK)) == len(range(0, run.t.size, 10))
        end = [r.values for r in reports if r.kind == status.RUN and r.values["state"] == status.COMPLETE]
        assert len(end) == 1 and end[0]["completed"] == run.t.size and end[0]["last"]["joint_states"] == run.t.size - 1
    finally:
        node.destroy_node()


def test_trajectory_generator_publishes_blocks_ahead_of_the_clock(ctx, sent):
    from adaptive_pendulum.nodes.trajectory_generator import TrajectoryGenerator

    params, run = overrides("paper_non_pe", {"trajectory.starts": [0.0, 0.1], "learning_stop_time": 0.05})
    node = active(TrajectoryGenerator, context=ctx, parameter_overrides=params + [Parameter("block_size", value=20),
                                                                          Parameter("lookahead_blocks", value=2)])
    try:
        assert len(of(sent, T.DESIRED)) == 2  # lookahead_blocks ahead of sample 0
        node.on_clock(codecs.Clock(DT).encode(100))
        blocks = [codecs.Desired(DT).decode(d) for d in of(sent, T.DESIRED)]
        assert [k0 for k0, _ in blocks] == list(range(0, 140, 20))
        assert np.array_equal(np.vstack([r for _, r in blocks]), run.desired[:140])
    finally:
        node.destroy_node()


def test_a_bad_parameter_is_a_startup_error_naming_it(ctx):
    from adaptive_pendulum.nodes.pd_controller import PdController

    with pytest.raises(StartupError, match="kd must be >= 0"):
        active(PdController, context=ctx, parameter_overrides=[Parameter("kd", value=[10.0, -1.0])])
