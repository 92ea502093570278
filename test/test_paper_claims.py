"""Section V and VI of the paper as tests: full 12 s runs of the five scenarios at dt = 0.1 ms (Table II gains).

Each claim is the paper's (Figs. 5-8), read with the project's metrics (doc/paper-notes.md): the error of I1
relative to its true value 1.33; "within a band by t" means it stays inside the band from t to the end.
"""

import numpy as np
import pytest

from adaptive_pendulum.paper import claims
from adaptive_pendulum.core.analysis import metrics
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.params.scenario import Scenario

SCENARIOS = ("paper_craig", "paper_gas_compact", "paper_gas_neural", "paper_delta", "paper_non_pe")
CONVERGING = ("paper_craig", "paper_gas_compact", "paper_gas_neural")


class Result:
    def __init__(self, name, **overrides):
        self.run = Experiment.from_scenario(Scenario.load(name, overrides or None)).run()
        self.metrics = metrics.of_run(self.run)
        self.t = self.run.t
        self.i1_error = (self.run.estimates[:, 0] - 1.33) / 1.33  # I1-hat, or w11 of the network (37)

    def at(self, t):
        return int(round(t / self.run.experiment.dt))

    def max_i1_error(self, a, b=None):
        sel = (self.t >= a - 1e-9) & (self.t <= (self.t[-1] if b is None else b) + 1e-9)
        return float(np.max(np.abs(self.i1_error[sel])))

    def rms(self, window):
        return self.metrics["tracking_rms"][window]["norm"]


@pytest.fixture(scope="module")
def results():
    return {name: Result(name) for name in SCENARIOS}


def test_full_runs(results):
    for name, r in results.items():
        assert r.run.diverged_at is None, name
        assert r.t.size == 120001 and r.run.experiment.dt == 1e-4 and r.t[-1] == pytest.approx(12.0)


@pytest.mark.parametrize("name", CONVERGING)
def test_i1_within_5pct_by_4s_and_stays(name, results):
    """Figs. 5, 6: "In every case except the neural network with delta rule learning, the inertia parameter
    converges within approximately 4 s"."""
    r = results[name]
    settle = r.metrics["parameters"]["I1"]["settle_5pct_s"]
    assert settle is not None and settle <= 4.0
    assert r.max_i1_error(4.0) <= 0.05


def test_44_reaches_2pct_no_later_than_45(results):
    """Fig. 6: "somewhat faster convergence is achieved for ... (44) compared to ... (45)"."""
    compact = results["paper_gas_compact"].metrics["parameters"]["I1"]["settle_2pct_s"]
    neural = results["paper_gas_neural"].metrics["parameters"]["I1"]["settle_2pct_s"]
    assert compact is not None and neural is not None
    assert compact <= neural


def test_delta_rule_i1_has_not_converged(results):
    """Fig. 7: "The inertia parameter estimate for the neural network with conventional delta rule learning fails
    to converge within the 12 s": it still leaves the 2 % band in the last 2 s, where the other three stay within
    1 %."""
    assert results["paper_delta"].max_i1_error(10.0) > 0.02
    settle = results["paper_delta"].metrics["parameters"]["I1"]["settle_2pct_s"]
    assert settle is None or settle > 10.0
    for name in CONVERGING:
        assert results[name].max_i1_error(10.0) < 0.01, name


@pytest.mark.parametrize("name", SCENARIOS[:4])
def test_pe_trajectory_is_tracked(name, results):
    """With (47)/(48) persistently exciting, the trajectory error goes to zero (Section III, VI)."""
    assert results[name].rms("10.0-12.0") < 1e-3


def test_fig8_non_pe_training_leaves_a_wrong_estimate(results):
    """Fig. 8(b): "the parameter error converges to a nonzero value"; learning stops at 5 s."""
    r = results["paper_non_pe"]
    e5 = r.i1_error[r.at(5.0)]
    assert abs(e5) > 0.05
    assert r.metrics["parameters"]["I1"]["rel_error"]["5.0"] == pytest.approx(e5, abs=1e-12)
    frozen = r.run.estimates[r.at(5.0):]
    assert np.all(frozen == frozen[0])  # learning off from 5 s: the weights stay where they were
    assert r.metrics["parameters"]["I1"]["settle_5pct_s"] is None


def test_fig8_training_trajectory_error_converges(results):
    """Fig. 8(c): "During this period [0-5 s], the trajectory error does converge"."""
    r = results["paper_non_pe"]
    first = metrics.tracking_rms(r.t, r.run.desired, r.run.state, 0.0, 1.0, False)["norm"]
    last = metrics.tracking_rms(r.t, r.run.desired, r.run.state, 4.0, 5.0, False)["norm"]
    assert last < 0.1 * first


def test_fig8_novel_trajectory_error_is_large(results):
    """Fig. 8(c): after 6.28 s, on (47)/(48), "the erroneous parameter estimates ... result in significant
    trajectory error", against the training trajectory with learning off (5-6.28 s)."""
    r = results["paper_non_pe"]
    assert list(r.metrics["tracking_rms"]) == ["10.0-12.0", "5.0-6.283", "6.283-12.0"]
    assert set(r.metrics["parameters"]["I1"]["rel_error"]) == {"4.0", "5.0", "8.0", "12.0"}
    assert r.rms("6.283-12.0") >= 10 * r.rms("5.0-6.283")
    # the same trajectory with a PE-trained network (paper_delta) is tracked far better
    assert r.rms("10.0-12.0") > 100 * results["paper_delta"].rms("10.0-12.0")


def test_rk4_and_exact_integrators_give_the_same_run(results):
    """notes 14: both integrators of the held input must agree."""
    rk4 = Result("paper_gas_compact", integrator="rk4")
    ref = results["paper_gas_compact"]
    assert np.max(np.abs(rk4.run.state - ref.run.state)) < 1e-9
    assert np.max(np.abs(rk4.run.estimates - ref.run.estimates)) < 1e-9


def test_delta_rule_needs_the_papers_sample_time():
    """notes 17: at a 1 ms control period the delta rule with Table II's eta = 0.1 per sample is unstable."""
    assert Result("paper_delta", dt=1e-3).run.diverged_at is not None


def test_craig_inertia_bound_does_not_bind(results):
    """notes 11: the lower bound on I-hat is a safety net only; with Table II's gains it never acts."""
    r = results["paper_craig"]
    assert np.min(r.run.estimates[:, 0:2]) > 10 * r.run.experiment.law.inertia_min


# --- every claim of Sections IV-VI (adaptive_pendulum/claims.py) ------------------------------------------------

@pytest.fixture(scope="module")
def found(results):
    return {c.id: c for c in claims.check_all({n: r.metrics for n, r in results.items()})}


def test_every_claim_is_checked_and_gives_the_documented_result(found):
    """The README's claims table: what holds and what does not with Table II's gains. A claim that does not hold is
    a finding (documented False), so a change of either kind fails here."""
    assert {c.split(" ")[0] for c in found} == {"IV.1", "IV.2", "IV.3", "IV.4", "IV.5", "V.1", "V.2", "V.3", "V.4",
                                                "V.5", "V.6", "V.7", "V.8", "V.9", "V.10", "VI.1", "VI.2", "VI.3",
                                                "VI.4", "VI.5", "VI.6"}
    changed = [(c.id, c.holds, c.evidence) for c in found.values() if c.holds is not c.documented]
    assert not changed


def test_45_with_table_ii_does_not_make_every_weight_converge_within_4s(results):
    """Fig. 6(b) "all parameters converge at the same fast rate" does not hold with Table II's gains
    (doc/paper-notes.md#10): neuron 1's damping and coupling weights are the slow ones."""
    w = results["paper_gas_neural"].metrics["weights"]
    assert w["w21"]["settle_5pct_s"] == pytest.approx(5.02, abs=0.01)
    assert w["w41"]["settle_5pct_s"] == pytest.approx(7.54, abs=0.01)
    assert w["w11"]["settle_5pct_s"] == pytest.approx(1.27, abs=0.01)
    craig = results["paper_craig"].metrics["parameters"]
    assert all(e["settle_2pct_s"] <= 2.8 for e in craig.values())  # Craig and (44): every parameter by 2.8 s


def test_fig8_the_least_excited_direction_is_where_the_estimate_ends_wrong(results):
    """(50) on the non-PE training pair: per neuron of (38) one direction is not excited at all (the 4 inputs lie
    on 3 spectral lines); the weights end wrong along it: neuron 1 exactly, neuron 2 partly (its excited
    directions had not converged by 5 s either)."""
    r = results["paper_non_pe"]
    exc = r.metrics["excitation"]["windows"]
    assert abs(exc["0.0-5.0"]["min_eigenvalue"]) < 1e-12 and exc["10.0-12.0"]["min_eigenvalue"] > 1.0
    d = np.array(list(exc["0.0-5.0"]["least_excited"].values()))
    # analytically: x_1 = [4 cos 2t, 2 sin 2t - 2 cos 2t, 1 - cos 2t, sin 2t] vanishes along [1, 2, 0, -4]
    assert np.allclose(np.abs(d[:4]), np.array([1, 2, 0, 4]) / np.sqrt(21), atol=1e-6)
    assert np.allclose(np.abs(d[4:]), np.array([1, 0, 0, 4]) / np.sqrt(17), atol=1e-6)
    err = r.run.estimates[r.at(5.0)] - r.run.experiment.law.true_estimates()
    cos = [abs(err[b] @ d[b]) / np.linalg.norm(err[b]) for b in (slice(0, 4), slice(4, 8))]
    assert cos[0] > 0.99 and 0.5 < cos[1] < 0.6
    assert np.argmax(np.abs(err[:4])) == np.argmax(np.abs(d[:4])) == 3  # w41: the most wrong, the least excited


def test_lyapunov_p_of_18_is_definite_and_v_falls_by_four_orders(results):
    from adaptive_pendulum.core.analysis import lyapunov

    for name in ("paper_gas_compact", "paper_gas_neural"):
        r = results[name]
        f = lyapunov.Function(r.run.experiment.law, r.run.experiment.pendulum)
        assert f.defined and f.spr.p_min_eigenvalue > 0.9 and f.spr.q_min_eigenvalue > 13.0
        pb = f.spr.p @ np.vstack([np.zeros((2, 2)), np.eye(2)])
        assert np.allclose(pb, np.hstack([np.eye(2), np.eye(2)]).T)  # P B = C^T, C = [Psi, I]
        v = f.of(r.run.desired, r.run.state, r.run.estimates)[:, 0]
        assert v[-1] < 1e-4 * v[0]
        up = np.flatnonzero(np.diff(v) > 0)
        assert up.size == r.metrics["lyapunov"]["increases"] > 0
        assert v[up[0]] < 1e-3 * v[0]  # V only rises once it is at the floor the hold's bias sets (#17)
