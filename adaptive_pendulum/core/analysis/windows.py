"""The times and windows metrics.json reports at, and their JSON keys (doc/paper-notes.md#metrics)."""

from __future__ import annotations


def time_key(t: float) -> str:
    """'4.0', '6.283', '12.0': the JSON keys of times and windows."""
    return repr(float(round(t, 3)))


def report_times(duration: float, learning_stop_time: float) -> list[float]:
    times = [x for x in (4.0, 8.0, 12.0) if x <= duration + 1e-9] + [duration]
    if 0 <= learning_stop_time <= duration:
        times.append(learning_stop_time)
    return sorted({round(x, 9) for x in times})


def rms_windows(duration: float, learning_stop_time: float, starts) -> list[tuple[float, float]]:
    """The last 2 s, and (with a freeze or a switch) each span between freeze, switches and the end."""
    windows = [(max(0.0, duration - 2.0), duration)]
    marks = sorted({s for s in starts if 0 < s < duration}
                   | ({learning_stop_time} if 0 < learning_stop_time < duration else set()))
    for a, b in zip(marks, marks[1:] + [duration]):
        if (a, b) not in windows:
            windows.append((a, b))
    return windows


def excitation_windows(rms_windows, learning_stop_time: float, duration: float) -> list[tuple[float, float]]:
    """The windows of tracking_rms, and with a learning stop the training window 0 .. stop (Fig. 8: 0.0-5.0)."""
    out = list(rms_windows)
    if 0 < learning_stop_time < duration and (0.0, learning_stop_time) not in out:
        out.append((0.0, learning_stop_time))
    return out
