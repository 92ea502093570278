"""The paper's figures from bags (matplotlib, Agg): relative inertia error against time (Figs. 5-7), every
parameter's error, desired and actual angles, Fig. 8's three panels for the non-persistently-exciting run, and
overlays of several runs.

Relative error = (estimate - true) / true, as the paper plots it ("as a fraction of the true value").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.metrics import parameter_series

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
    types = run.parameters.get(next((k for k in run.parameters if k.endswith("trajectory_generator")), ""), {}).get(
        "trajectory.types", [])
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    import matplotlib.pyplot as plt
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
