"""The paper's figures from bags (matplotlib, Agg): relative inertia error against time (Figs. 5-7), every
parameter's error, desired and actual angles, Fig. 8's three panels for the non-persistently-exciting run, and
overlays of several runs.

Relative error = (estimate - true) / true, as the paper plots it ("as a fraction of the true value").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.analysis.metrics import parameter_series
from ..core.analysis import drift, excitation, lyapunov, monitors
from ..core.model.pendulum import WEIGHT_LABELS
from ..graph import FEEDFORWARD_CONTROLLER, TRAJECTORY_GENERATOR
from .files import atomic
from .params import node_key

FIGURE = {"craig": "Fig. 5", "gas_compact": "Fig. 6(a)", "gas_neural": "Fig. 6(b)", "delta": "Fig. 7"}
TITLE = {"craig": "Adaptive controller (41)", "gas_compact": "Neural controller, GAS law (44)",
         "gas_neural": "Neural controller, GAS law (45)", "delta": "Neural controller, delta rule (46)"}
PARAMETERS = ("I1", "I2", "b", "k")
STYLES = [("black", "-"), ("tab:blue", "--"), ("tab:red", "-."), ("tab:green", ":"), ("tab:purple", "-"),
          ("tab:orange", "--")]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update({"font.family": "serif", "font.size": 10, "axes.grid": True, "grid.alpha": 0.3,
                         "axes.spines.top": False, "axes.spines.right": False, "savefig.dpi": 150})
    return plt


def _errors(run) -> dict[str, np.ndarray]:
    return {name: (s - true) / true
            for name, (true, s) in parameter_series(run.labels, run.estimates, run.pendulum).items()}


def is_fig8(run) -> bool:
    """A non-PE training run (scenario paper_non_pe: trained on non_pe, then switched)."""
    types = run.parameters.get(node_key(run.parameters, TRAJECTORY_GENERATOR) or "", {}).get("trajectory.types", [])
    return run.scenario == "paper_non_pe" or (bool(types) and types[0] == "non_pe")


def _marks(ax, run, label: bool = False) -> None:
    """Dotted verticals at the learning freeze and each trajectory switch; dashed, named, at each segment boundary
    (a law switch, learning off or on, a gain change)."""
    for x in [run.learning_stop_time] + list(run.starts[1:]):
        if 0 < x < run.duration:
            ax.axvline(x, color="0.5", lw=0.8, ls=":")
    for x, what in getattr(run, "marks", []):
        if 0 < x < run.duration and not any(abs(x - y) < 1e-9 for y in [run.learning_stop_time]):
            ax.axvline(x, color="tab:red", lw=0.9, ls="--")
            if label:
                ax.annotate(what, (x, 1.0), xycoords=("data", "axes fraction"), rotation=90, va="top", ha="right",
                            fontsize=7, color="tab:red")


def title_of(run) -> str:
    """What ran: the law's figure and name, or each law of a run that switched, with the switch times."""
    if not run.switches:
        return f"{FIGURE.get(run.law, run.law)}: {TITLE.get(run.law, run.law)}"
    first = run.segments[0]["law"]
    parts = [TITLE.get(first, first)] + [f"{TITLE.get(b.split(' -> ')[1], b)} from {x:.3f} s" for x, b in run.switches]
    return "; ".join(parts)


def _save(fig, path: Path) -> Path:
    """The figure as a PNG, whole or not at all (files.py atomic): a write that fails (a full disk) is bad input
    naming the path, and leaves nothing behind."""
    import matplotlib.pyplot as plt

    try:
        with atomic(path) as tmp:
            fig.savefig(tmp, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)
    return path


def _tex(name: str) -> str:
    return f"${name[0]}_{name[1]}$" if len(name) == 2 else f"${name}$"


def _axes_labels(axes) -> None:
    for ax in axes[1]:
        ax.set_xlabel("Time (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("fraction of true value")


def _label(run) -> str:
    return f"{run.law} ({run.scenario})" if run.scenario not in ("unknown", f"paper_{run.law}") else run.law


def _ends_early(ax, r) -> None:
    if r.t.size and r.t[-1] < r.duration - 1e-9:
        ax.axvline(r.t[-1], color="0.3", lw=0.8, ls="-.")


def plot_run(run, out: Path) -> list[Path]:
    plt = _plt()
    out = Path(out)
    err = _errors(run)
    files = []
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    ax.plot(run.t, err["I1"], color="black", lw=1.0)
    ax.axhline(0.0, color="0.3", lw=0.6)
    _marks(ax, run, label=True)
    ax.set(xlim=(0, run.duration), xlabel="Time (s)", ylabel="Inertia estimate error, fraction of true $I_1$")
    ax.set_title(title_of(run), fontsize=9 if run.switches else 10)
    files.append(_save(fig, out / "inertia_error.png"))

    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.0), sharex=True)
    for ax, pname in zip(axes.ravel(), PARAMETERS):
        # the 8-weight laws carry b and k in several weights (37): one line per mapping
        series = [(k, e) for k, e in err.items() if k.split("(")[0] == pname]
        for i, (k, e) in enumerate(series):
            color, ls = STYLES[i % len(STYLES)]
            ax.plot(run.t, e, color=color, ls=ls, lw=1.0, label=k if len(series) > 1 else None)
        ax.axhline(0.0, color="0.3", lw=0.6)
        _marks(ax, run)
        ax.set(title=_tex(pname), xlim=(0, run.duration))
        if len(series) > 1:
            ax.legend(fontsize=7, frameon=False, loc="upper right")
    _axes_labels(axes)
    fig.suptitle(f"{title_of(run)}: relative estimate errors", fontsize=10)
    fig.tight_layout()
    files.append(_save(fig, out / "parameter_errors.png"))

    fig, axes = plt.subplots(2, 1, figsize=(6.5, 5.0), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(run.t, run.desired[:, i], color="black", lw=1.0, ls="--", label=rf"desired $\theta_{{{i + 1}d}}$")
        ax.plot(run.t, run.state[:, i], color="tab:blue", lw=0.9, label=rf"actual $\theta_{i + 1}$")
        _marks(ax, run)
        ax.set(ylabel=rf"$\theta_{i + 1}$ (rad)", xlim=(0, run.duration))
        ax.legend(fontsize=8, frameon=False, ncol=2, loc="lower right", bbox_to_anchor=(1.0, 1.0),
                  borderaxespad=0.0)
    axes[-1].set_xlabel("Time (s)")
    fig.suptitle(f"{title_of(run)}: desired and actual angles", fontsize=10)
    fig.tight_layout()
    files.append(_save(fig, out / "angles.png"))

    mon = plot_monitors(run, out / "monitors.png")
    if mon is not None:
        files.append(mon)
    files.append(plot_drift(run, out / "drift.png"))

    if is_fig8(run):
        fig, axes = plt.subplots(3, 1, figsize=(6.0, 7.5), sharex=True)
        axes[0].plot(run.t, run.desired[:, 0], color="black", lw=1.0)
        axes[0].set(ylabel=r"$\theta_{1d}$ (rad)", title="(a) Desired input trajectory $\\theta_{1d}$")
        axes[1].plot(run.t, err["I1"], color="black", lw=1.0)
        axes[1].axhline(0.0, color="0.3", lw=0.6)
        axes[1].set(ylabel="fraction of true $I_1$", title="(b) Error in inertia estimate $I_1$")
        axes[2].plot(run.t, run.desired[:, 0] - run.state[:, 0], color="black", lw=1.0)
        axes[2].axhline(0.0, color="0.3", lw=0.6)
        axes[2].set(ylabel=r"$\theta_{1d} - \theta_1$ (rad)", xlabel="Time (s)",
                    title="(c) Error in trajectory $\\theta_1$")
        for ax in axes:
            _marks(ax, run)
            ax.set_xlim(0, run.duration)
        fig.suptitle("Fig. 8: non-persistently exciting input (delta rule)" if run.law == "delta" else
                     f"Fig. 8 setting with {run.law}", y=1.0)
        fig.tight_layout()
        files.append(_save(fig, out / "fig8.png"))
    return files


def plot_drift(run, path: Path) -> Path:
    """metrics.json's drift (core/analysis/drift.py): |est| and |est - true| / |true| against time, the drift window
    shaded."""
    plt = _plt()
    true = run.pendulum.compact() if len(run.labels) == 4 else run.pendulum.weights()
    est = np.asarray(run.estimates, dtype=float)
    fig, axes = plt.subplots(2, 1, figsize=(6.0, 4.2), sharex=True)
    axes[0].plot(run.t, np.linalg.norm(est, axis=1), color="black", lw=1.0)
    axes[1].semilogy(run.t, np.maximum(np.linalg.norm(est - true, axis=1) / np.linalg.norm(true), 1e-12),
                     color="black", lw=1.0)
    a, b = drift.window(run.duration, run.learning_stop_time)
    for ax in axes:
        ax.axvspan(a, b, color="tab:orange", alpha=0.12, lw=0)
        _marks(ax, run)
        ax.set_xlim(0, run.duration)
    axes[0].set(ylabel=r"$|\hat\pi|$", title=f"{title_of(run)}: drift (window {a:g}-{b:g} s shaded)")
    axes[1].set(ylabel="|est - true| / |true|", xlabel="Time (s)")
    fig.tight_layout()
    return _save(fig, Path(path))


def monitor_series(run) -> dict:
    """The monitors of a run: the recorded feedforward/excitation and feedforward/lyapunov rows of a bag, else
    computed from its arrays (core/monitors.published), {topic: (t, values, labels)}."""

    out = {}
    for topic, rows in (getattr(run, "monitored", None) or {}).items():
        if rows is not None:
            k, values, labels = rows
            out[topic.split("/")[-1]] = (k * run.dt, values, labels)
    model = getattr(run, "model", None)
    if model is not None and len(out) < 2:
        ff = run.parameters.get(node_key(run.parameters, FEEDFORWARD_CONTROLLER) or "", {})
        exc, lyap = monitors.published(model, ff, run.dt, run.desired, run.state, run.estimates, run.acceleration)
        if exc is not None and "excitation" not in out:
            out["excitation"] = (exc[0] * run.dt, exc[1], excitation.value_labels(model.labels))
        if lyap is not None and "lyapunov" not in out:
            out["lyapunov"] = (lyap[0] * run.dt, lyap[1], lyapunov.LABELS)
    return out


def plot_monitors(run, path: Path) -> Path | None:
    """The monitors beside the parameter errors: the smallest eigenvalue of (50) over rho against time (per neuron
    for the 8-weight laws), and V of (20) for the GAS laws (a simulation diagnostic with the true parameters)."""
    series = monitor_series(run)
    if not series:
        return None
    plt = _plt()
    panels = 1 + len(series)
    fig, axes = plt.subplots(panels, 1, figsize=(6.5, 2.3 * panels + 0.6), sharex=True)

    if tuple(run.labels) == WEIGHT_LABELS:  # each weight against its own true value (37), as the excitation names
        true = run.pendulum.weights()
        err = {n: (run.estimates[:, j] - true[j]) / true[j] for j, n in enumerate(WEIGHT_LABELS)}
    else:
        err = _errors(run)
    for i, (name, e) in enumerate(err.items()):
        axes[0].plot(run.t, e, color=f"C{i % 10}", lw=0.9, label=name)
    axes[0].axhline(0.0, color="0.3", lw=0.6)
    head = "Fig. 8 setting" if is_fig8(run) else title_of(run)
    axes[0].set(ylabel="fraction of true value", title=f"{head}: estimate errors")
    axes[0].legend(fontsize=6, frameon=False, ncol=4, loc="upper right")
    ax = iter(axes[1:])
    if "excitation" in series:
        t, values, labels = series["excitation"]
        a = next(ax)
        for j, lab in enumerate(lb for lb in labels if lb.startswith("min_eigenvalue")):
            a.semilogy(t, np.maximum(np.abs(values[:, j]), 1e-18), color=f"C{j}", lw=1.0,
                       label=("neuron " + lab[-1]) if lab[-1].isdigit() else None)
        a.set(ylabel="smallest eigenvalue", title="persistent excitation (50) over rho: smallest eigenvalue")
        if sum(lb.startswith("min_eigenvalue") for lb in labels) > 1:
            a.legend(fontsize=7, frameon=False)
    if "lyapunov" in series:
        t, values, _ = series["lyapunov"]
        a = next(ax)
        for j, (lab, style) in enumerate(zip(("V", r"$X^T P X$", r"$\Phi^T \Gamma^{-1} \Phi$"), ("-", "--", ":"))):
            a.semilogy(t, np.maximum(values[:, j], 1e-300), color="black" if j == 0 else f"C{j}", ls=style, lw=1.0,
                       label=lab)
        top = float(np.nanmax(values[:, 0])) if values.size else 1.0
        a.set_ylim(max(top * 1e-8, 1e-300), top * 3)
        a.set(ylabel="V", title="Lyapunov function V (20): simulation diagnostic (true parameters)")
        a.legend(fontsize=7, frameon=False)
    for a in axes:
        _marks(a, run)
        a.set_xlim(0, run.duration)
    axes[-1].set_xlabel("Time (s)")
    fig.tight_layout()
    return _save(fig, Path(path))


def plot_compare(runs: list, out: Path) -> list[Path]:
    plt = _plt()
    out = Path(out)
    errs = [_errors(r) for r in runs]
    duration = max(r.duration for r in runs)
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for i, (r, e) in enumerate(zip(runs, errs)):
        color, ls = STYLES[i % len(STYLES)]
        ax.plot(r.t, e["I1"], color=color, ls=ls, lw=0.9, label=_label(r), zorder=len(runs) - i + 2)
        _marks(ax, r)
        _ends_early(ax, r)
    ax.axhline(0.0, color="0.3", lw=0.6)
    ax.set(xlim=(0, duration), xlabel="Time (s)", ylabel="Inertia estimate error, fraction of true $I_1$",
           title="Inertia estimate error $I_1$ (Figs. 5-7)")
    ax.legend(fontsize=8, frameon=False, loc="upper right")
    files = [_save(fig, out / "compare_inertia_error.png")]
    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.0), sharex=True)
    for ax, pname in zip(axes.ravel(), PARAMETERS):
        for i, (r, e) in enumerate(zip(runs, errs)):
            color, ls = STYLES[i % len(STYLES)]
            ax.plot(r.t, e[pname], color=color, ls=ls, lw=0.9, label=_label(r), zorder=len(runs) - i + 2)
            _marks(ax, r)
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.set(title=_tex(pname), xlim=(0, duration))
    _axes_labels(axes)
    axes[0, 0].legend(fontsize=8, frameon=False, loc="lower right")
    fig.suptitle("Relative estimate errors")
    fig.tight_layout()
    files.append(_save(fig, out / "compare_parameter_errors.png"))
    return files


def _settle_columns(rows: list[dict]) -> list[str]:
    """The 2 % settling-time columns of the law's own estimates in flattened sweep rows: the weights of an
    8-weight law (each against its own true value), else the compact parameters."""

    cols = [k for k in rows[0] if k.endswith(".settle_2pct_s")]
    weights = [k for k in cols if k.split(".")[0] in WEIGHT_LABELS]
    return weights or cols


def slowest_settle(row: dict, columns: list[str]) -> float:
    """The slowest parameter's 2 % settling time of a sweep row (NaN: diverged or some parameter never settles)."""
    vals = [row.get(c) for c in columns]
    if row.get("diverged_at_s") is not None or any(v is None or v == "" for v in vals):
        return float("nan")
    return max(float(v) for v in vals)


def _positions(values) -> tuple[list[float], list[str] | None]:
    """Numeric grid values as they are, anything else (a law name, a list) at 0, 1, 2 ... with its text."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return [float(v) for v in values], None
    return list(range(len(values))), [str(v) for v in values]


def plot_sweep(rows: list[dict], axes: list, out: Path) -> Path | None:
    """sweep.png: one axis, each parameter's 2 % settling time and the tracking RMS against the grid values
    (diverged points marked); two axes, a heatmap of the slowest parameter's 2 % settling time. Other numbers
    of axes: no figure (None)."""
    if len(axes) not in (1, 2) or not rows:
        return None
    plt = _plt()
    cols = _settle_columns(rows)
    if len(axes) == 1:
        a = axes[0]
        x, ticks = _positions(list(a.values))
        rms = next((k for k in rows[0] if k.startswith("tracking_rms.") and k.endswith(".norm")), None)
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.5, 6.0), sharex=True)
        for i, c in enumerate(cols):
            y = [float("nan") if r.get(c) in (None, "") else float(r[c]) for r in rows]
            ax.plot(x, y, color=f"C{i % 10}", ls=("-", "--", "-.", ":")[i % 4], marker="os^vD<>p"[i % 8], ms=3,
                    lw=1.0, label=c.split(".")[0])
        div = [xi for xi, r in zip(x, rows) if r.get("diverged_at_s") not in (None, "")]
        for ax_ in (ax, ax2):
            for xi in div:
                ax_.axvline(xi, color="tab:red", lw=0.8, ls=":")
        ax.set(ylabel="2 % settling time (s)", title=f"sweep over {a.label}" + (" (red: diverged)" if div else ""))
        ax.legend(fontsize=7, frameon=False, ncol=2)
        if rms:
            ax2.plot(x, [float("nan") if r.get(rms) in (None, "") else float(r[rms]) for r in rows], color="black",
                     marker="o", ms=3, lw=1.0)
            ax2.set_yscale("log")
            ax2.set(ylabel=f"RMS |E| [{rms.split('.', 1)[1].rsplit('.', 1)[0]}] s (rad)")
        ax2.set_xlabel(a.label)
        if ticks:
            ax2.set_xticks(x, ticks)
        elif all(v > 0 for v in x) and max(x) / min(x) > 20:
            ax2.set_xscale("log")
        fig.tight_layout()
        return _save(fig, Path(out))
    a, b = axes
    grid = np.full((len(b.values), len(a.values)), np.nan)
    for n, r in enumerate(rows):  # the cartesian product, first axis outermost
        i, j = divmod(n, len(b.values))
        grid[j, i] = slowest_settle(r, cols)
    fig, ax = plt.subplots(figsize=(1.0 + 0.9 * len(a.values), 1.2 + 0.6 * len(b.values)))
    ax.grid(False)
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis_r")
    for j in range(grid.shape[0]):
        for i in range(grid.shape[1]):
            r = rows[i * len(b.values) + j]
            text = ("div" if r.get("diverged_at_s") not in (None, "") else "never") if np.isnan(grid[j, i]) \
                else f"{grid[j, i]:.2f}"
            ax.text(i, j, text, ha="center", va="center", fontsize=7,
                    color="white" if np.isnan(grid[j, i]) or grid[j, i] > np.nanmean(grid) else "black")
    ax.set_facecolor("0.6")
    ax.set_xticks(range(len(a.values)), [str(v) for v in a.values])
    ax.set_yticks(range(len(b.values)), [str(v) for v in b.values])
    ax.set(xlabel=a.label, ylabel=b.label, title="slowest parameter's 2 % settling time (s)")
    fig.colorbar(im, ax=ax, label="s")
    fig.tight_layout()
    return _save(fig, Path(out))
