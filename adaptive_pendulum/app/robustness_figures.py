"""The robustness study's figures (doc/robustness.md; matplotlib, Agg, small PNGs): noise sensitivity, the other
conditions, drift against noise, what each modification costs and bounds, and the drift of one case over time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..bag.plots import _plt
from ..core.laws.robust import MODIFICATIONS, Robust
from ..core.analysis import metrics
from ..core.params.scenario import Scenario
from ..core.sim.experiment import Experiment
from ..core.sim.sweep import batch_inputs
from ..graph import FEEDFORWARD_CONTROLLER
from ..paper import robustness as study

COLORS = {"craig": "black", "gas_compact": "tab:blue", "gas_neural": "tab:red", "delta": "tab:green"}
NAMES = {"craig": "Craig (41)", "gas_compact": "GAS (44)", "gas_neural": "GAS (45)", "delta": "delta (46)"}
MOD_COLORS = {"none": "black", "sigma": "tab:blue", "e_mod": "tab:red", "projection": "tab:green",
              "dead_zone": "tab:purple"}
DPI = 100
FLOOR = 1e-6  # log axes: a value at or below it is drawn at it


def _save(fig, path: Path) -> Path:
    """A small PNG (DPI), as the docs carry them."""
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def _v(x):
    return FLOOR if x is None or not np.isfinite(x) or abs(x) < FLOOR else abs(x)


def _g(x):
    """A growth rate on a log axis: a shrinking (or missing) one at the floor."""
    return FLOOR if x is None or not np.isfinite(x) or x < FLOOR else x


def plot_noise(rows, path: Path) -> Path | None:
    plt = _plt()
    levels = [lv for lv in study.NOISE_LEVELS if study.cell(rows, "conditions", "craig", f"noise {lv:g}")]
    if not levels:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2))
    for law in study.LAWS:
        for ax, key in zip(axes, ("worst_error", "rms")):
            ys = [_v((study.cell(rows, "conditions", law, f"noise {lv:g}") or {}).get(key)) for lv in levels]
            ax.loglog(levels, ys, "o-", color=COLORS[law], label=NAMES[law], lw=1.0, ms=3)
            ideal = study.cell(rows, "conditions", law, "ideal")
            if ideal:
                ax.axhline(_v(ideal[key]), color=COLORS[law], lw=0.6, ls=":")
    axes[0].set(xlabel="noise level (rad, rad/s)", ylabel="worst |rel. error|, 6-12 s")
    axes[1].set(xlabel="noise level (rad, rad/s)", ylabel="RMS |E| (true state), 10-12 s (rad)")
    return _finish(fig, axes[0], "Sensor noise on (47)/(48), no modification (dotted: ideal plant)", path)


def _finish(fig, legend_ax, title: str, path: Path) -> Path:
    """The legend on one axis, the title, the layout; saved."""
    legend_ax.legend(fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_conditions(rows, path: Path) -> Path | None:
    plt = _plt()
    conds = [c for c in study.CONDITIONS if not c.startswith("noise") and study.cell(rows, "conditions", "craig", c)]
    if not conds:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2))
    width = 0.8 / len(study.LAWS)
    x = np.arange(len(conds))
    for i, law in enumerate(study.LAWS):
        for ax, key in zip(axes, ("worst_error", "rms")):
            ys = [_v((study.cell(rows, "conditions", law, c) or {}).get(key)) for c in conds]
            ax.bar(x + (i - 1.5) * width, ys, width, color=COLORS[law], label=NAMES[law])
    for ax, label in zip(axes, ("worst |rel. error|, 6-12 s", "RMS |E|, 10-12 s (rad)")):
        ax.set_yscale("log")
        ax.set_xticks(x, [c.replace(" ", "\n") for c in conds], fontsize=7)
        ax.set_ylabel(label)
    return _finish(fig, axes[0], "The other conditions on (47)/(48), no modification", path)


def plot_drift(rows, path: Path) -> Path | None:
    plt = _plt()
    secs = [s for s in ("drift fig8 pair", "drift single sine") if any(r["section"] == s for r in rows)]
    if not secs:
        return None
    fig, axes = plt.subplots(1, len(secs), figsize=(4.0 * len(secs), 3.2), squeeze=False)
    for ax, sec in zip(axes[0], secs):
        for law in study.LAWS:
            pts = [(lv, study.cell(rows, sec, law, f"noise {lv:g}")) for lv in study.DRIFT_NOISE if lv]
            pts = [(lv, r["drift_rate"]) for lv, r in pts if r]
            if pts:
                ax.loglog([p[0] for p in pts], [_g(p[1]) for p in pts], "o-", color=COLORS[law], label=NAMES[law],
                          lw=1.0, ms=3)
        ax.axhline(study.DRIFT_RATE, color="0.4", lw=0.8, ls="--")
        ax.set(title=sec.replace("drift ", ""), xlabel="noise level", ylabel="growth of the error (1/s), 2nd half")
    axes[0][0].legend(fontsize=7, frameon=False)
    fig.suptitle("Drift: growth rate of |est - true| / |true| while learning, no modification (at the floor: not "
                 "growing; dashed: the drift threshold)", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_modifications(rows, path: Path) -> Path | None:
    plt = _plt()
    top = max(study.DRIFT_NOISE)
    drift = [study.cell(rows, "drift single sine", "craig", f"noise {top:g}", m) for m in MODIFICATIONS]
    bias = {law: [study.cell(rows, "conditions", law, "ideal", m) for m in MODIFICATIONS] for law in study.LAWS}
    if not all(drift) and not all(all(v) for v in bias.values()):
        return None
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2))
    x = np.arange(len(MODIFICATIONS))
    if all(drift):
        axes[0].bar(x, [_g(r["drift_rate"]) for r in drift], color=[MOD_COLORS[m] for m in MODIFICATIONS])
        axes[0].axhline(study.DRIFT_RATE, color="0.4", lw=0.8, ls="--")
        axes[0].set(yscale="log", title=f"Craig (41), single sine, noise {top:g}: drift",
                    ylabel="growth of the error (1/s)")
    width = 0.8 / len(study.LAWS)
    for i, law in enumerate(study.LAWS):
        if all(bias[law]):
            axes[1].bar(x + (i - 1.5) * width, [_v(r["final_error"]) for r in bias[law]], width, color=COLORS[law],
                        label=NAMES[law])
    axes[1].set(yscale="log", title="(47)/(48), ideal plant: the bias", ylabel="final max |rel. error|")
    axes[1].legend(fontsize=7, frameon=False)
    for ax in axes:
        ax.set_xticks(x, MODIFICATIONS, fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def drift_series(quick: bool = False, law: str = "craig", level: float | None = None):
    """The drift case of the figure: (t, {modification: each physical parameter's relative error series})."""
    level = max(study.DRIFT_NOISE) if level is None else level
    scenario, over = study.DRIFT_TRAJECTORIES["single sine"]
    duration = study.QUICK_DRIFT_DURATION if quick else study.DRIFT_DURATION
    sc = Scenario.load(scenario, {**over, **study.noise(level), **study.GAINS, "learning_law": law,
                                  "duration": duration})
    ex = Experiment.from_scenario(sc)
    values = sc.node_values(FEEDFORWARD_CONTROLLER)
    robust = [Robust.of({**values, "robust.modification": m}) for m in MODIFICATIONS]
    est, ctx = batch_inputs(ex, robust=robust)
    out = {}
    for m, run in zip(MODIFICATIONS, ex.run_batch(est, ctx)):
        series = metrics.parameter_series(ex.law.labels, run.estimates, ex.pendulum)
        out[m] = {n: (s - tr) / tr for n, (tr, s) in series.items()}
    return ex.dt * np.arange(ex.n_samples), out


def plot_drift_series(path: Path, quick: bool = False) -> Path:
    plt = _plt()
    t, series = drift_series(quick)
    step = max(1, t.size // 3000)
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2), sharex=True)
    for m in list(MODIFICATIONS[1:]) + ["none"]:  # the pure law last and dashed: projection's box is not reached
        for ax, name in zip(axes, ("k", "b")):
            ax.plot(t[::step], 100 * series[m][name][::step], color=MOD_COLORS[m], lw=1.0, label=m,
                    ls="--" if m == "none" else "-")
    for ax, name in zip(axes, ("k", "b")):
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.set(xlabel="Time (s)", ylabel=f"{name} error (%)", xlim=(0, t[-1]))
    axes[0].legend(fontsize=7, frameon=False)
    fig.suptitle(f"Craig (41) on one sinusoid (joints in phase), noise {max(study.DRIFT_NOISE):g}: the modifications",
                 fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_all(rows, out: Path, quick: bool = False) -> list[Path]:
    out = Path(out)
    figs = [plot_noise(rows, out / "robust_noise.png"), plot_conditions(rows, out / "robust_conditions.png"),
            plot_drift(rows, out / "robust_drift.png"), plot_modifications(rows, out / "robust_modifications.png"),
            plot_drift_series(out / "robust_drift_series.png", quick)]
    return [f for f in figs if f is not None]
