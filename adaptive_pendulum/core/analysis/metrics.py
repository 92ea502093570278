"""The project's metrics (doc/paper-notes.md#metrics): relative estimate errors, settling times, RMS tracking error.

A run is what was computed: its arrays may end before the planned duration (a stop, a bag that ends early).
Values that do not exist for such a run (an error at a time after its end, a window it does not cover) are None,
never NaN, so metrics.json is valid JSON. A run of several segments (a live law switch, learning turned off,
a gain change) reports the physical parameters over the whole run through (37) and each segment on its own.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.pendulum import COMPACT_LABELS, WEIGHT_LABELS, Pendulum, weight_mappings, weights_to_compact
from ..model.trajectory import first_sample_at
from . import drift
from .monitors import summaries
from .windows import excitation_windows, report_times, rms_windows, time_key

BANDS = {"settle_2pct_s": 0.02, "settle_5pct_s": 0.05}




def settling_time(t: np.ndarray, err: np.ndarray, band: float) -> float | None:
    """First time after which |err| stays inside the band until the end; None if outside at the end."""
    if err.size == 0:
        return None
    outside = ~(np.abs(err) <= band)
    if outside[-1]:
        return None
    idx = np.flatnonzero(outside)
    return 0.0 if idx.size == 0 else round(float(t[idx[-1] + 1]), 9)


def parameter_series(labels: tuple[str, ...], est: np.ndarray,
                     pendulum: Pendulum) -> dict[str, tuple[float, np.ndarray]]:
    """Each physical parameter's (true value, estimate series); the 8-weight laws give each mapping (37) apart."""
    true = dict(zip(COMPACT_LABELS, pendulum.compact()))
    if tuple(labels) == COMPACT_LABELS:
        return {name: (true[name], est[:, j]) for j, name in enumerate(labels)}
    return {name: (true[name.split("(")[0]], s)
            for name, s in weight_mappings(est, pendulum.length, pendulum.mgl).items()}


def as_compact(labels: tuple[str, ...], est: np.ndarray, pendulum: Pendulum) -> np.ndarray:
    """Pi-hat = [I1, I2, b, k] of estimates in either layout (the least-squares inverse of (37) for weights)."""
    if tuple(labels) == COMPACT_LABELS:
        return np.asarray(est, dtype=float)
    return np.stack([weights_to_compact(w, pendulum.length, pendulum.mgl) for w in np.asarray(est, dtype=float)]) \
        if len(est) else np.zeros((0, 4))


def _window(t, a: float, b: float, last: bool) -> np.ndarray:
    """Samples of [a, b) (or [a, b] for the window that ends the run)."""
    return (t >= a - 1e-9) & ((t <= b + 1e-9) if last else (t < b - 1e-9))


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _entry(t, series, true, times, windows, t_end: float) -> dict:
    rel = (series - true) / true
    dt = t[1] - t[0] if t.size > 1 else 1.0
    out = {"true": float(true), "final": _num(series[-1]) if series.size else None,
           "rel_error": {time_key(x): (_num(rel[min(first_sample_at(x, dt), t.size - 1)])
                                       if x <= t_end + 1e-9 else None)
                         for x in times}}
    for key, band in BANDS.items():
        out[key] = settling_time(t, rel, band)
    out["max_abs_rel_error"] = {f"{time_key(a)}-{time_key(b)}": (_num(np.max(np.abs(rel[_window(t, a, b, last)])))
                                                                  if b <= t_end + 1e-9 else None)
                                for a, b, last in windows}
    return out






def tracking_rms(t, desired, state, a, b, last: bool) -> dict | None:
    sel = _window(t, a, b, last)
    if not sel.any():
        return None
    e = desired[sel, 0:2] - state[sel, 0:2]
    e1, e2 = (math.sqrt(float(np.mean(e[:, i] ** 2))) for i in range(2))
    return {"E1": e1, "E2": e2, "norm": math.sqrt(e1 * e1 + e2 * e2)}


def _segment_entry(seg: dict, t, labels, est, pendulum: Pendulum) -> dict:
    """A segment: its law, span, learning and gains, and each of its estimates at its start and end."""
    a, b = seg["start_k"], seg["end_k"]
    true = dict(zip(labels, pendulum.compact() if tuple(labels) == COMPACT_LABELS else pendulum.weights()))
    out = {k: v for k, v in seg.items() if k not in ("start_k", "end_k")}
    out["start_s"], out["end_s"] = round(float(t[a]), 9), round(float(t[b]), 9)
    out["labels"] = list(labels)
    out["estimates"] = {name: {"start": _num(est[a, j]), "end": _num(est[b, j]), "true": float(true[name]),
                               "rel_error_end": _num((est[b, j] - true[name]) / true[name])}
                        for j, name in enumerate(labels)}
    return out


def compute(*, scenario: str, law: str, dt: float, duration: float, labels, t, desired, state, estimates,
            pendulum: Pendulum, learning_stop_time: float = -1.0, starts=(0.0,), diverged_at=None,
            segments: list[dict] | None = None, stopped_early: dict | None = None, events: dict | None = None,
            timing: dict | None = None, trajectory: list[dict] | None = None, model=None, acceleration=None,
            excitation_window=None, true_state=None) -> dict:
    """metrics.json: the same dict for an offline run, a graph run and a bag.

    The arrays hold the samples that were computed (t[-1] may be short of `duration`); `segments` are dicts with
    law, start_k, end_k (inclusive sample indices), learning_enabled, gains and, where the layout differs from
    `labels`, their own `labels` and `estimates` (start_k .. end_k rows). `model` is the law that ran (a
    LearningLaw, None for a run that switched laws), for the monitors: "excitation" (50) over the windows of
    tracking_rms (and the training window 0 .. learning_stop_time) and "lyapunov" (20); `acceleration` the
    measured accelerations (Craig's W (42)). "drift" is core/analysis/drift.py's; `true_state`, an offline run's
    plant state under sensor noise (`state` is then what was measured), adds "tracking_rms_true"."""
    t_end = float(t[-1]) if t.size else 0.0
    times = report_times(duration, learning_stop_time)
    windows = [(a, b, b >= duration - 1e-9) for a, b in rms_windows(duration, learning_stop_time, starts)]
    out = {"scenario": scenario, "law": law, "dt": dt, "duration": duration, "samples": int(t.size),
           "diverged_at_s": diverged_at, "stopped_early": stopped_early}
    if trajectory is not None:
        out["trajectory"] = trajectory
    out["parameters"] = {}
    series = parameter_series(tuple(labels), estimates, pendulum)
    for name, (true, s) in series.items():
        out["parameters"][name] = _entry(t, s, true, times, windows, t_end)
    if tuple(labels) == WEIGHT_LABELS:
        true_w = pendulum.weights()
        out["weights"] = {name: _entry(t, estimates[:, j], true_w[j], times, windows, t_end)
                          for j, name in enumerate(labels)}
    out["tracking_rms"] = {f"{time_key(a)}-{time_key(b)}": (tracking_rms(t, desired, state, a, b, last)
                                                            if b <= t_end + 1e-9 else None)
                           for a, b, last in windows}
    if true_state is not None:
        out["tracking_rms_true"] = {f"{time_key(a)}-{time_key(b)}": (tracking_rms(t, desired, true_state, a, b, last)
                                                                     if b <= t_end + 1e-9 else None)
                                    for a, b, last in windows}
    out["drift"] = drift.summary(t, labels, estimates, pendulum, duration, learning_stop_time, series)
    if excitation_window is not None:
        mon_windows = excitation_windows([(a, b) for a, b, _ in windows], learning_stop_time, duration)
        out.update(summaries(model, segments, t, desired, state, estimates, acceleration, mon_windows,
                             excitation_window))
    if segments is not None:
        out["segments"] = []
        for seg in segments:
            own = seg.get("labels") or labels
            rows = seg.get("estimates")
            est = estimates if rows is None else np.vstack([np.full((seg["start_k"], len(own)), np.nan), rows])
            clean = {k: v for k, v in seg.items() if k not in ("labels", "estimates")}
            out["segments"].append(_segment_entry(clean, t, own, est, pendulum))
    if events:
        out["events"] = events
    if timing:
        out["timing"] = timing  # a graph run's: how it ran, not what it computed
    return out


def of_run(run, gains=None, robust=None) -> dict:
    """metrics.json of an offline run; `gains`, `robust`: the law's gains and robust modification this run had,
    when not the experiment's own (a sweep's run)."""
    ex = run.experiment
    n = run.samples
    segs = [{"law": s.law, "start_k": s.start_k, "end_k": min(s.end_k, n - 1), "learning_enabled": s.learning,
             "gains": s.gains} for s in ex.segments() if s.start_k < n]
    if gains is not None:
        for seg in segs:
            seg["gains"] = {**seg["gains"], ex.law.gain_parameter: [float(v) for v in gains]}
    if robust is not None:
        for seg in segs:
            seg["gains"] = {k: v for k, v in seg["gains"].items() if not k.startswith("robust.")}
            if robust.modification != "none":
                seg["gains"].update(robust.as_values())
    return compute(scenario=ex.scenario, law=ex.law.name, dt=ex.dt, duration=ex.duration, labels=ex.law.labels,
                   t=run.t[:n], desired=run.desired[:n], state=run.state[:n], estimates=run.estimates[:n],
                   pendulum=ex.pendulum, learning_stop_time=ex.learning_stop_time, starts=ex.schedule.starts,
                   diverged_at=run.diverged_at, segments=segs, trajectory=ex.trajectory, model=ex.law,
                   acceleration=run.acceleration[:n], excitation_window=ex.excitation_window,
                   true_state=None if run.true_state is None else run.true_state[:n])
