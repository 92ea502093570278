"""The project's metrics (shared/paper/notes.md): relative estimate errors, settling times, RMS tracking error."""

from __future__ import annotations

import math

import numpy as np

from .pendulum import COMPACT_LABELS, WEIGHT_LABELS, Pendulum, weight_mappings
from .trajectory import first_sample_at

BANDS = {"settle_2pct_s": 0.02, "settle_5pct_s": 0.05}


def time_key(t: float) -> str:
    """'4.0', '6.283', '12.0': the JSON keys of times and windows."""
    return repr(float(round(t, 3)))


def settling_time(t: np.ndarray, err: np.ndarray, band: float) -> float | None:
    """First time after which |err| stays inside the band until the end; None if outside at the end."""
    outside = ~(np.abs(err) <= band)
    if outside[-1]:
        return None
    idx = np.flatnonzero(outside)
    return 0.0 if idx.size == 0 else round(float(t[idx[-1] + 1]), 9)


def parameter_series(labels: tuple[str, ...], est: np.ndarray, pendulum: Pendulum) -> dict[str, tuple[float, np.ndarray]]:
    """Each physical parameter's (true value, estimate series); the 8-weight laws give each mapping (37) apart."""
    true = dict(zip(COMPACT_LABELS, pendulum.compact()))
    if tuple(labels) == COMPACT_LABELS:
        return {name: (true[name], est[:, j]) for j, name in enumerate(labels)}
    return {name: (true[name.split("(")[0]], s) for name, s in weight_mappings(est, pendulum.length, pendulum.mgl).items()}


def _window(t, a: float, b: float, last: bool) -> np.ndarray:
    """Samples of [a, b) (or [a, b] for the window that ends the run)."""
    return (t >= a - 1e-9) & ((t <= b + 1e-9) if last else (t < b - 1e-9))


def _entry(t, series, true, times, windows) -> dict:
    rel = (series - true) / true
    k_of = {time_key(x): min(first_sample_at(x, t[1] - t[0]), t.size - 1) for x in times}
    out = {"true": float(true), "final": float(series[-1]), "rel_error": {key: float(rel[k]) for key, k in k_of.items()}}
    for key, band in BANDS.items():
        out[key] = settling_time(t, rel, band)
    out["max_abs_rel_error"] = {f"{time_key(a)}-{time_key(b)}": float(np.max(np.abs(rel[_window(t, a, b, last)])))
                                for a, b, last in windows}
    return out


def report_times(duration: float, learning_stop_time: float) -> list[float]:
    times = [x for x in (4.0, 8.0, 12.0) if x <= duration + 1e-9] + [duration]
    if 0 <= learning_stop_time <= duration:
        times.append(learning_stop_time)
    return sorted({round(x, 9) for x in times})


def rms_windows(duration: float, learning_stop_time: float, starts) -> list[tuple[float, float]]:
    """The last 2 s, and (with a freeze or a switch) each span between freeze, switches and the end."""
    windows = [(max(0.0, duration - 2.0), duration)]
    marks = sorted({s for s in starts if 0 < s < duration} | ({learning_stop_time} if 0 < learning_stop_time < duration else set()))
    for a, b in zip(marks, marks[1:] + [duration]):
        if (a, b) not in windows:
            windows.append((a, b))
    return windows


def tracking_rms(t, desired, state, a, b, last: bool) -> dict:
    e = desired[_window(t, a, b, last), 0:2] - state[_window(t, a, b, last), 0:2]
    e1, e2 = (math.sqrt(float(np.mean(e[:, i] ** 2))) for i in range(2))
    return {"E1": e1, "E2": e2, "norm": math.sqrt(e1 * e1 + e2 * e2)}


def compute(*, scenario: str, law: str, dt: float, duration: float, labels, t, desired, state, estimates,
            pendulum: Pendulum, learning_stop_time: float = -1.0, starts=(0.0,), diverged_at=None) -> dict:
    """metrics.json: the same dict for an offline run, a graph run and a bag."""
    times = report_times(duration, learning_stop_time)
    windows = [(a, b, b >= duration - 1e-9) for a, b in rms_windows(duration, learning_stop_time, starts)]
    out = {"scenario": scenario, "law": law, "dt": dt, "duration": duration, "samples": int(t.size),
           "diverged_at_s": diverged_at, "parameters": {}}
    for name, (true, series) in parameter_series(tuple(labels), estimates, pendulum).items():
        out["parameters"][name] = _entry(t, series, true, times, windows)
    if tuple(labels) == WEIGHT_LABELS:
        true_w = pendulum.weights()
        out["weights"] = {name: _entry(t, estimates[:, j], true_w[j], times, windows) for j, name in enumerate(labels)}
    out["tracking_rms"] = {f"{time_key(a)}-{time_key(b)}": tracking_rms(t, desired, state, a, b, last) for a, b, last in windows}
    return out


def of_run(run) -> dict:
    ex = run.experiment
    return compute(scenario=ex.scenario, law=ex.law.name, dt=ex.dt, duration=ex.duration, labels=ex.law.labels, t=run.t,
                   desired=run.desired, state=run.state, estimates=run.estimates, pendulum=ex.pendulum,
                   learning_stop_time=ex.learning_stop_time, starts=ex.schedule.starts, diverged_at=run.diverged_at)
