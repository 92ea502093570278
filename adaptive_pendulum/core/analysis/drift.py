"""Parameter drift (issue 24; doc/robustness.md): how the estimates grow over a long window while learning.

The pure Lyapunov laws guarantee E -> 0, not bounded estimates under noise or disturbance when the regressor is not
persistently exciting (Ioannou & Kokotovic 1983; Anderson 1985). metrics.json's "drift" measures it over the
second half of the learning span, [T/2, T] with T = learning_stop_time (or the end of the run): the norm of the
estimate vector |est| (in the law's own layout: Pi-hat, or the eight weights) and of its error |est - true| relative
to |true|, at the window's ends and as a least-squares slope per second, each physical parameter's change of
relative error over the window, and the worst |relative error| of any of them inside the window.
"""

from __future__ import annotations

import numpy as np

from ..model.pendulum import COMPACT_LABELS
from .windows import time_key

FIT_POINTS = 2000  # samples of the window the slopes are fitted on (evenly spaced)


def window(duration: float, learning_stop_time: float) -> tuple[float, float]:
    """[T/2, T], T the end of learning."""
    end = learning_stop_time if 0.0 < learning_stop_time < duration else duration
    return 0.5 * end, end


def _slope(t: np.ndarray, v: np.ndarray) -> float:
    idx = np.unique(np.linspace(0, t.size - 1, min(FIT_POINTS, t.size)).astype(int))
    if idx.size < 2:
        return 0.0
    return float(np.polyfit(t[idx], v[idx], 1)[0])


def summary(t: np.ndarray, labels, estimates: np.ndarray, pendulum, duration: float, learning_stop_time: float,
            series: dict | None = None) -> dict | None:
    """metrics.json "drift"; None when the run does not reach the window's end (or its estimates are not finite
    there). `series`: each physical parameter's (true, estimate series), metrics.parameter_series."""
    a, b = window(duration, learning_stop_time)
    if not t.size or t[-1] < b - 1e-9:
        return None
    dt = t[1] - t[0] if t.size > 1 else 1.0
    ia, ib = int(round(a / dt)), min(int(round(b / dt)), t.size - 1)
    est = np.asarray(estimates[ia:ib + 1], dtype=float)
    if ib <= ia or not np.isfinite(est).all():
        return None
    true = pendulum.compact() if tuple(labels) == COMPACT_LABELS else pendulum.weights()
    norm = np.linalg.norm(est, axis=1)
    err = np.linalg.norm(est - true, axis=1) / np.linalg.norm(true)
    tw = t[ia:ib + 1]
    out = {"window": f"{time_key(a)}-{time_key(b)}", "norm_start": float(norm[0]), "norm_end": float(norm[-1]),
           "norm_slope_per_s": _slope(tw, norm), "error_start": float(err[0]), "error_end": float(err[-1]),
           "error_slope_per_s": _slope(tw, err)}
    if series:
        out["rel_error_change"] = {name: float((s[ib] - s[ia]) / tr) for name, (tr, s) in series.items()}
        worst = {name: float(np.max(np.abs(s[ia:ib + 1] - tr)) / abs(tr)) for name, (tr, s) in series.items()}
        name = max(worst, key=worst.get)
        out["worst_rel_error"], out["worst_parameter"] = worst[name], name
    return out
