"""The offline loop (experiment.py) against a hand-written Python loop of the paper's equations (notes 11-15)."""

import numpy as np
import pytest
from scipy.linalg import expm

from adaptive_pendulum.core.params.build import sample_count
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.sim.feedforward import learning_mask
from adaptive_pendulum.core.params.scenario import Scenario

I, B, K, MGL = 1.33, 1.0, 1.0, 9.81  # Table I, L = m = 1  # noqa: E741 - I is the paper's inertia
M = np.diag([I, I])
DM = B * np.array([[1.0, -1.0], [-1.0, 1.0]])
KM = np.array([[MGL + K, -K], [-K, MGL + K]])
KP, KD, PSI = 25.0, 10.0, 1.0
N = 300  # 30 ms at dt = 0.1 ms
DT = 1e-4


def desired(t):
    """(47)/(48) and derivatives."""
    return np.array([2 * np.sin(4 * t) - np.sin(8 * t), 1 + np.cos(4 * t) - np.cos(8 * t),
                     8 * np.cos(4 * t) - 8 * np.cos(8 * t), -4 * np.sin(4 * t) + 8 * np.sin(8 * t),
                     -32 * np.sin(4 * t) + 64 * np.sin(8 * t), -16 * np.cos(4 * t) + 64 * np.cos(8 * t)])


def zoh(dt):
    a = np.zeros((6, 6))
    a[0:2, 2:4] = np.eye(2)
    a[2:4, 0:2] = -np.linalg.solve(M, KM)
    a[2:4, 2:4] = -np.linalg.solve(M, DM)
    a[2:4, 4:6] = np.linalg.inv(M)
    e = expm(a * dt)
    return e[0:4, 0:4], e[0:4, 4:6]


def model(pi, q, dq, ddq):
    i1, i2, b, k = pi
    return np.diag([i1, i2]) @ ddq + b * DM @ dq + np.array([[MGL + k, -k], [-k, MGL + k]]) @ q


def regressor42(q, dq, ddq):
    return np.array([[ddq[0], 0.0, dq[0] - dq[1], q[0] - q[1]], [0.0, ddq[1], dq[1] - dq[0], q[1] - q[0]]])


def inputs(d):
    return np.array([d[4], d[2] - d[3], d[0], d[1]]), np.array([d[5], d[2] - d[3], d[0], d[1]])


def hand_loop(law, n, adapt_first=None):
    """The closed loop of Fig. 1 / Fig. 2 sample by sample; the default order is notes 13's."""
    ad, bd = zoh(DT)
    gains = {"craig": np.array([1.0, 1.0, 2.0, 15.0]), "gas_compact": np.array([2.0, 2.0, 4.0, 20.0]),
             "gas_neural": np.array([1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0]), "delta": np.full(8, 0.1)}[law]
    pi0 = np.array([1.0, 1.0, 0.8, 0.8])
    w0 = np.array([1.0, 0.8, MGL + 0.8, -0.8, 1.0, -0.8, -0.8, MGL + 0.8])
    est = (pi0 if law in ("craig", "gas_compact") else w0).copy()
    if adapt_first is None:
        adapt_first = law != "craig"
    x = np.array([0.0, 1.0, 0.0, 0.0])
    xs, us, ests = [], [], []
    for k in range(n):
        d = desired(k * DT)
        e, de = d[0:2] - x[0:2], d[2:4] - x[2:4]
        upd = KP * e + KD * de  # (8)
        ef = de + PSI * e  # (43)

        def adapt(est, acc=None):
            if law == "craig":  # (41), W (42) of measured signals, M-hat^-1
                return est + DT * gains * (regressor42(x[0:2], x[2:4], acc).T @ (ef / est[0:2]))
            if law == "gas_compact":  # (44), W_d, true M^-1
                return est + DT * gains * (regressor42(d[0:2], d[2:4], d[4:6]).T @ (ef / I))
            x1, x2 = inputs(d)
            if law == "gas_neural":  # (45)
                return est + DT * gains * np.concatenate([x1 * ef[0], x2 * ef[1]]) / I
            return est + gains * np.concatenate([x1 * upd[0], x2 * upd[1]])  # (46) with (34)

        def output(est):
            if law == "craig":  # (2) less u_PD
                return model(est, x[0:2], x[2:4], d[4:6] + upd) - upd
            if law == "gas_compact":  # (7)
                return model(est, d[0:2], d[2:4], d[4:6])
            x1, x2 = inputs(d)
            return np.array([est[0:4] @ x1, est[4:8] @ x2])  # (31)

        if adapt_first:
            est = adapt(est, np.zeros(2))
        u = upd + output(est)
        xs.append(x.copy()), us.append(u), ests.append(est.copy())
        if not adapt_first:
            acc = np.linalg.solve(M, u - DM @ x[2:4] - KM @ x[0:2])  # the acceleration u produces (notes 11)
            est = adapt(est, acc)
        x = ad @ x + bd @ u
    return np.array(xs), np.array(us), np.array(ests)


def offline(name, **overrides):
    return Experiment.from_scenario(Scenario.load(name, {"duration": (N - 1) * DT, **overrides})).run()


@pytest.mark.parametrize("law", ["craig", "gas_compact", "gas_neural", "delta"])
def test_offline_loop_is_the_hand_written_loop(law):
    run = offline(f"paper_{law}")
    assert run.t.size == N and run.diverged_at is None
    xs, us, ests = hand_loop(law, N)
    assert np.allclose(run.desired, np.array([desired(k * DT) for k in range(N)]), rtol=0, atol=1e-12)
    assert np.allclose(run.state, xs, rtol=0, atol=1e-11)
    assert np.allclose(run.torque, us, rtol=0, atol=1e-9)
    assert np.allclose(run.estimates, ests, rtol=0, atol=1e-10)
    # the estimates did move, and the other order inside a sample gives measurably different numbers
    assert np.max(np.abs(ests[-1] - ests[0])) > 1e-6
    _, us_other, ests_other = hand_loop(law, N, adapt_first=(law == "craig"))
    assert np.max(np.abs(ests_other - run.estimates)) > 1e-4 and np.max(np.abs(us_other - run.torque)) > 1e-2


def test_sample_count():
    assert sample_count(12.0, 1e-4) == 120001
    assert sample_count(1.0, 1e-3) == 1001


def test_learning_mask():
    m = learning_mask(120001, 1e-4, True, 5.0)
    assert m[:50000].all() and not m[50000:].any()
    assert m.size == 120001
    assert learning_mask(10, 0.1, True, -1.0).all()
    assert not learning_mask(10, 0.1, False, -1.0).any()


@pytest.mark.parametrize("law", ["craig", "gas_compact", "gas_neural", "delta"])
def test_learning_stop_time_freezes_the_estimates(law):
    run = offline(f"paper_{law}", learning_stop_time=0.02)
    k = 200  # first frozen sample
    est = run.estimates
    # the neural laws' estimate at sample k formed its output after adapting with k; Craig's before (notes 13)
    last_moving = k - 1 if law != "craig" else k
    assert np.all(est[last_moving:] == est[last_moving])
    assert np.any(est[last_moving] != est[last_moving - 1])
    # the feedforward still acts after the freeze
    assert np.max(np.abs(run.torque[k:])) > 1.0


@pytest.mark.parametrize("law", ["craig", "gas_neural"])
def test_learning_disabled_keeps_the_initial_estimates(law):
    run = offline(f"paper_{law}", learning_enabled=False)
    ex = Experiment.from_scenario(Scenario.load(f"paper_{law}"))
    assert np.all(run.estimates == ex.law.estimates[None, :])
    xs, us, _ = hand_loop(law, N)
    assert np.max(np.abs(run.state - xs)) > 1e-9  # learning had mattered in the hand loop


def test_run_batch_rows_are_independent_runs():
    ex = Experiment.from_scenario(Scenario.load("paper_gas_compact", {"duration": (N - 1) * DT}))
    base = ex.law.context().copy()
    faster = base.copy()
    law2 = type(ex.law)(ex.pendulum, ex.dt, gains=[4.0, 4.0, 8.0, 40.0])
    faster[:] = law2.context()
    runs = ex.run_batch(np.stack([ex.law.estimates, ex.law.estimates]), np.stack([base, faster]))
    single = ex.run()
    assert np.array_equal(runs[0].estimates, single.estimates) and np.array_equal(runs[0].state, single.state)
    assert not np.allclose(runs[1].estimates, single.estimates)


def test_divergence_is_reported():
    run = offline("paper_gas_compact", state_bound=1.2)  # dth2 tracks dth2d, which passes 1.2 rad/s within 30 ms
    assert run.diverged_at is not None and 0 < run.diverged_at <= run.t[-1]
    k = int(round(run.diverged_at / DT))
    assert np.isnan(run.state[k:]).all() and not np.isnan(run.state[:k]).any()


def test_ff_lead_removes_the_hold_bias_at_1_ms():
    """doc/paper-notes.md#17: at dt = 1 ms the zero-order hold's half-period delay biases b and k of (44); the
    feedforward from the desired signals half a period ahead (ff_lead 0.5) removes it; 0 is the paper's loop."""
    from adaptive_pendulum.core.analysis.metrics import of_run

    err = {}
    for lead in (0.0, 0.5):
        run = Experiment.from_scenario(Scenario.load("paper_gas_compact", {"dt": 1e-3, "ff_lead": lead})).run()
        par = of_run(run)["parameters"]
        err[lead] = {n: abs(par[n]["rel_error"]["12.0"]) for n in ("I1", "I2", "b", "k")}
    assert err[0.0]["b"] > 0.01 and err[0.0]["k"] > 0.03, err  # biased by the hold
    assert max(err[0.5].values()) < 1e-4, err  # compensated
    base = Experiment.from_scenario(Scenario.load("paper_gas_compact", {"dt": 1e-3})).run()
    assert np.array_equal(base.estimates, Experiment.from_scenario(
        Scenario.load("paper_gas_compact", {"dt": 1e-3, "ff_lead": 0.0})).run().estimates)  # off by default
