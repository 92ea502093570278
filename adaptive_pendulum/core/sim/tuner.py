"""A gain tuner: per-parameter gains (Gamma of (41)/(44)/(45), eta per input of (46)) so that every parameter
converges at one fast rate on the scenario's trajectory (the paper's claim for (45), Section V).

1. Excitation statistics (50): over the learning span, R = integral of W^T W dt of the law's regressor. A
   direction R does not excite (relative smallest eigenvalue below excitation.NOT_EXCITED) cannot be learnt by
   any gain: that is bad input, named. Otherwise each parameter's rate is about gamma_j R_jj / T, so the first
   guess is gamma_j = G / R_jj with G keeping the geometric mean of gamma_j R_jj of the starting gains.
2. Refinement by simulation: candidate gain sets (global scales, rate equalisation with the measured convergence
   times, moves of the slowest and fastest parameter's gain both ways: a larger gain is not always faster) are
   run together through Experiment.run_batch, and the best kept, until the target holds and stops improving.

Convergence of parameter j: `settle_2pct_s` (|relative error| <= 2 % from then on, metrics.settling_time) and
`t90_s` (|error| <= 10 % of its initial error from then on: the time to remove 90 % of it, which compares rates
also for a parameter that starts inside the 2 % band, as w31 and w42 of (45) do at -1.85 %). Target: every
settle_2pct_s <= 4.0 s and slowest t90 <= 2 x fastest t90.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis import excitation
from ..errors import BadInput
from .experiment import Experiment, Run
from ..analysis.metrics import settling_time
from .sweep import batch_inputs, chunk_size

TARGET_S = 4.0  # the paper's "approximately 4 s"
SPREAD = 2.0  # slowest / fastest
BAND = 0.02
FRACTION = 0.1  # t90: 90 % of the initial error removed


class NotExcited(BadInput):
    """The trajectory leaves a direction of the law's parameters unexcited: no gain can make it converge."""


@dataclass
class Convergence:
    """Each parameter's settle_2pct_s and t90_s (None: not converged by the end), and the verdict. For the
    search, a parameter that has not converged counts as the run's duration times how far it still is from its
    band over the last 2 s (`proxy`), so that partial progress is seen."""

    labels: tuple[str, ...]
    settle: list[float | None]
    t90: list[float | None]
    diverged_at: float | None = None
    proxy_settle: list[float] = field(default_factory=list)
    proxy_t90: list[float] = field(default_factory=list)

    @property
    def slowest(self) -> float:
        vals = self.settle + self.t90
        return math.inf if any(v is None for v in vals) or self.diverged_at is not None else max(vals)

    @property
    def spread(self) -> float:
        if any(v is None for v in self.t90) or self.diverged_at is not None:
            return math.inf
        return _spread(self.t90)

    @property
    def met(self) -> bool:
        return self.diverged_at is None and all(v is not None and v <= TARGET_S for v in self.settle) \
            and self.spread <= SPREAD

    @property
    def cost(self) -> float:
        """What the refinement minimises: the slowest time, stretched when the spread exceeds the target."""
        return self.cost_of(slice(None))

    def cost_of(self, part: slice) -> float:
        """The cost of some of the parameters (one neuron's)."""
        if self.diverged_at is not None:
            return math.inf
        t90 = self.proxy_t90[part]
        return max(self.proxy_settle[part] + t90) * max(1.0, _spread(t90) / SPREAD)


def _spread(t) -> float:
    lo, hi = min(t), max(t)
    return hi / lo if lo > 0 else (1.0 if hi == 0 else math.inf)


def convergence(run: Run) -> Convergence:
    law = run.experiment.law
    true = law.true_estimates()
    n = run.samples
    t, est = run.t[:n], run.estimates[:n]
    rel = (est - true) / true
    last = t >= t[-1] - 2.0 if n else np.zeros(0, bool)
    c = Convergence(tuple(law.labels), [], [], run.diverged_at)
    for j in range(len(true)):
        c.settle.append(settling_time(t, rel[:, j], BAND))
        e0 = abs(est[0, j] - true[j]) if n else 0.0
        e = np.abs(est[:, j] - true[j]) / (e0 if e0 > 1e-12 else abs(true[j]) * BAND / FRACTION)
        c.t90.append(settling_time(t, e, FRACTION))
        end = float(t[-1]) if n else 0.0
        c.proxy_settle.append(c.settle[-1] if c.settle[-1] is not None
                              else end * max(1.0, float(np.max(np.abs(rel[last, j]))) / BAND))
        c.proxy_t90.append(c.t90[-1] if c.t90[-1] is not None
                           else end * max(1.0, float(np.max(e[last])) / FRACTION))
    return c


def learning_span(ex: Experiment) -> slice:
    on = np.flatnonzero(ex.learn)
    return slice(0, 0) if on.size == 0 else slice(int(on[0]), int(on[-1]) + 1)


def excitation_of(ex: Experiment, run: Run) -> np.ndarray:
    """R over the learning span of the scenario's run (W (42) of Craig from the run's measured signals)."""
    span = learning_span(ex)
    w = excitation.regressors(ex.law, run.desired[span], run.state[span], run.acceleration[span])
    r = np.einsum("kmi,kmj->ij", w, w) * ex.dt
    return r


def check_excited(ex: Experiment, r: np.ndarray) -> None:
    """Bad input, naming the direction, when the learning span does not excite every direction."""
    span = learning_span(ex)
    if span.stop <= span.start:
        raise BadInput(f"{ex.scenario}: learning is off for the whole run: there is nothing to tune")
    bad = [(rel, vec) for rel, vec in excitation.relative_eigen(r, ex.law.labels) if rel < excitation.NOT_EXCITED]
    if bad:
        dirs = "; ".join("[" + ", ".join(f"{n} {v:+.3f}" for n, v in zip(ex.law.labels, vec) if abs(v) >= 0.005)
                         + f"] ({rel:.1e} of the largest)" for rel, vec in bad)
        them = "them" if len(bad) > 1 else "it"
        raise NotExcited(
            f"{ex.scenario}: the learning span {span.start * ex.dt:g}-{(span.stop - 1) * ex.dt:g} s is not "
            f"persistently exciting (50) for {ex.law.name}: not excited: {dirs}; no gain can make {them} converge "
            "(train on a persistently exciting trajectory, e.g. (47)/(48))")


def first_guess(gains: np.ndarray, r: np.ndarray, labels) -> np.ndarray:
    """gamma_j = G (R^-1)_jj per block of R: the diagonal nearest to G R^-1, which would make Gamma R = G I (every
    direction at one rate) if R were diagonal, and leans on the directions R excites least; G keeps the geometric
    mean rate gamma_j / (R^-1)_jj of `gains`."""
    inv = np.zeros(len(labels))
    for b in excitation.blocks_of(labels):
        inv[b] = np.diag(np.linalg.inv(r[b, b]))
    g = float(np.exp(np.mean(np.log(np.maximum(gains / inv, 1e-300)))))
    return g * inv


@dataclass
class Tuning:
    scenario: str
    law: str
    gain_parameter: str
    labels: tuple[str, ...]
    before_gains: list[float]
    after_gains: list[float]
    before: Convergence
    after: Convergence
    evaluated: int = 0
    history: list[float] = field(default_factory=list)

    def table(self) -> str:
        """The before/after table (markdown)."""
        def s(v):
            return "never" if v is None else f"{v:.3f}"

        rows = [f"| parameter | {self.gain_parameter} before | after | 2 % settle before (s) | after | "
                "t90 before (s) | after |", "|---|---|---|---|---|---|---|"]
        for j, name in enumerate(self.labels):
            rows.append(f"| {name} | {self.before_gains[j]:.6g} | {self.after_gains[j]:.6g} | "
                        f"{s(self.before.settle[j])} | {s(self.after.settle[j])} | {s(self.before.t90[j])} | "
                        f"{s(self.after.t90[j])} |")

        def verdict(c: Convergence) -> str:
            worst = "never" if math.isinf(c.slowest) else f"{max(v for v in c.settle):.3f} s"
            spread = "inf" if math.isinf(c.spread) else f"{c.spread:.2f}"
            return (f"slowest 2 % settle {worst}, slowest/fastest t90 {spread}: target "
                    f"{'met' if c.met else 'NOT met'}")

        rows += ["", f"before: {verdict(self.before)}", f"after: {verdict(self.after)}",
                 f"(target: every parameter within 2 % by {TARGET_S} s and staying, slowest t90 <= {SPREAD}x the "
                 f"fastest; {self.evaluated} gain sets simulated)"]
        return "\n".join(rows)

    def as_dict(self) -> dict:
        def conv(c: Convergence) -> dict:
            return {"settle_2pct_s": dict(zip(self.labels, c.settle)), "t90_s": dict(zip(self.labels, c.t90)),
                    "spread": None if math.isinf(c.spread) else c.spread, "target_met": c.met,
                    "diverged_at_s": c.diverged_at}

        return {"scenario": self.scenario, "law": self.law, "gain_parameter": self.gain_parameter,
                "before": {"gains": self.before_gains, **conv(self.before)},
                "after": {"gains": self.after_gains, **conv(self.after)}, "evaluated": self.evaluated}


def _evaluate(ex: Experiment, candidates: list[np.ndarray]) -> list[Convergence]:
    est, ctx = batch_inputs(ex, gains=[c.tolist() for c in candidates])
    out = []
    chunk = chunk_size(ex)
    for a in range(0, len(candidates), chunk):
        out += [convergence(run) for run in ex.run_batch(est[a:a + chunk], ctx[a:a + chunk])]
    return out


EXPLORE = 4  # generations drawn uniformly over EXPLORE_SPAN (in ln gain) around the start, before the strategy
EXPLORE_SPAN = 2.5


def tune(ex: Experiment, generations: int = 40, population: int = 16, seed: int = 0, progress=None) -> Tuning:
    """Tune the law's gains on this experiment (its trajectory, duration, initial estimates).

    After the first guess, an evolution strategy in log-gain space, one per block of (50) (each neuron of the
    8-weight laws on its own, they share the runs): each generation draws `population` gain sets around the
    current means (antithetic pairs, step sigma), runs them in one batch, moves each block's mean to its weighted
    best quarter by that block's own cost, widens its sigma after a success and narrows it after a failure; the
    best blocks found so far are run together once per generation. The first EXPLORE generations draw uniformly
    within a factor e^EXPLORE_SPAN of the starting gains instead (the cost has local minima: a larger gain is not
    always faster). Seeded: the same scenario gives the same gains."""
    run0 = ex.run()
    before = convergence(run0)
    r = excitation_of(ex, run0)
    check_excited(ex, r)
    own = np.asarray(ex.law.gains, dtype=float)
    guess = first_guess(own, r, ex.law.labels)
    scored = list(zip([own, guess], _evaluate(ex, [own, guess])))
    best_g, best_c = min(scored, key=lambda gc: gc[1].cost)
    blocks = excitation.blocks_of(ex.law.labels)
    rng = np.random.default_rng(seed)
    means = [np.log(best_g[b]) for b in blocks]
    sigmas = [0.5] * len(blocks)
    block_best = [(np.log(best_g[b]), best_c.cost_of(b)) for b in blocks]
    evaluated, history, stale = 2, [best_c.cost], 0
    mu = max(1, population // 4)
    weights = np.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
    weights /= weights.sum()
    start = np.log(best_g)
    for i in range(generations):
        xs = np.zeros((population, own.size))
        for b, m, sg in zip(blocks, means, sigmas):
            if i < EXPLORE:
                xs[:, b] = start[b] + rng.uniform(-EXPLORE_SPAN, EXPLORE_SPAN, (population, m.size))
                continue
            z = rng.standard_normal((population // 2, m.size))
            xs[:, b] = np.vstack([m + sg * z, m - sg * z])
        combined = np.concatenate([x for x, _ in block_best])
        xs = np.vstack([xs, combined])
        results = _evaluate(ex, [np.exp(x) for x in xs])
        evaluated += len(xs)
        for j, (b, (_, bc)) in enumerate(zip(blocks, block_best)):
            costs = np.array([c.cost_of(b) for c in results[:population]])
            order = np.argsort(costs)
            if costs[order[0]] < bc * (1 - 1e-3):
                block_best[j] = (xs[order[0], b], costs[order[0]])
                sigmas[j] *= 1.2 if i >= EXPLORE else 1.0
            elif i >= EXPLORE:
                sigmas[j] *= 0.9
            if i == EXPLORE - 1:  # the strategy starts from the best block found while exploring
                means[j] = block_best[j][0].copy()
            elif i >= EXPLORE and np.isfinite(costs[order[mu - 1]]):
                means[j] = weights @ xs[order[:mu], b]
        costs = [c.cost for c in results]
        top = int(np.argmin(costs))
        if costs[top] < best_c.cost * (1 - 1e-3):
            best_g, best_c, stale = np.exp(xs[top]), results[top], 0
        else:
            stale += 1
        history.append(best_c.cost)
        if progress:
            progress(i + 1, generations, best_c)
        if max(sigmas) < 0.02 or (best_c.met and stale >= 4):
            break
    return Tuning(ex.scenario, ex.law.name, ex.law.gain_parameter, tuple(ex.law.labels), own.tolist(),
                  [float(v) for v in best_g], before, best_c, evaluated, history)
