"""Desired trajectories (47)/(48), Fig. 8's non-PE pair, and a schedule of segments with analytic derivatives.

Every trajectory type is a constant plus a sum of sinusoids per joint, th_id(t) = c_i + sum a sin(w t + phi),
so its derivatives are analytic and its spectral lines (what persistent excitation (50) counts) are data.
A schedule is a list of (type, start time) segments: Fig. 8's switch at 2 pi s is data, not code
(doc/paper-notes.md#16). Each segment is evaluated on the absolute time t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .errors import BadInput

HALF_PI = 0.5 * math.pi

#: name -> (offsets [c1, c2], terms per joint [(a, w, phi), ...]).
TRAJECTORY_TYPES: dict[str, tuple[tuple[float, float], tuple[tuple[tuple[float, float, float], ...], ...]]] = {
    # (47) th1d = 2 sin 4t - sin 8t ; (48) th2d = 1 + cos 4t - cos 8t
    "paper_pe": ((0.0, 1.0), (((2.0, 4.0, 0.0), (-1.0, 8.0, 0.0)), ((1.0, 4.0, HALF_PI), (-1.0, 8.0, HALF_PI)))),
    # Fig. 8 training pair, not persistently exciting: th1d = 1 - cos 2t ; th2d = sin 2t
    "non_pe": ((1.0, 0.0), (((-1.0, 2.0, HALF_PI),), ((1.0, 2.0, 0.0),))),
}


def first_sample_at(t: float, dt: float) -> int:
    """Index of the first sample k with k dt >= t (robust to k dt rounding)."""
    return max(0, int(math.ceil(t / dt - 1e-6)))


@dataclass(frozen=True)
class Schedule:
    """Segments of trajectory types; segment j runs from starts[j] until starts[j+1]."""

    types: tuple[str, ...] = ("paper_pe",)
    starts: tuple[float, ...] = (0.0,)

    def __post_init__(self):
        if not self.types:
            raise BadInput("trajectory.types is empty: give at least one trajectory type")
        if len(self.types) != len(self.starts):
            raise BadInput(f"trajectory.types has {len(self.types)} entries "
                           f"but trajectory.starts has {len(self.starts)}")
        for name in self.types:
            if name not in TRAJECTORY_TYPES:
                raise BadInput(f"unknown trajectory type {name!r} (expected one of {', '.join(TRAJECTORY_TYPES)})")
        if self.starts[0] != 0.0:
            raise BadInput("trajectory.starts must begin with 0.0")
        if any(b <= a for a, b in zip(self.starts, self.starts[1:])):
            raise BadInput("trajectory.starts must be strictly increasing")

    def tables(self, dt: float):
        """Arrays for the kernel: start sample per segment, offsets (S,2), amp/freq/phase (S,2,T)."""
        nterms = max(len(t) for name in self.types for t in TRAJECTORY_TYPES[name][1])
        s = len(self.types)
        start = np.array([first_sample_at(t, dt) for t in self.starts], dtype=np.int64)
        off = np.zeros((s, 2))
        amp, om, ph = (np.zeros((s, 2, nterms)) for _ in range(3))
        for j, name in enumerate(self.types):
            offsets, joints = TRAJECTORY_TYPES[name]
            off[j] = offsets
            for i, terms in enumerate(joints):
                for n, (a, w, p) in enumerate(terms):
                    amp[j, i, n], om[j, i, n], ph[j, i, n] = a, w, p
        return start, off, amp, om, ph

    def samples(self, k0: int, n: int, dt: float) -> np.ndarray:
        """Desired samples k0 .. k0+n-1 as an (n, 6) array [th1d, th2d, dth1d, dth2d, ddth1d, ddth2d]."""
        out = np.empty((n, 6))
        desired_samples(k0, dt, *self.tables(dt), out)
        return out

    def initial_state(self, dt: float) -> np.ndarray:
        """(doc/paper-notes.md#15) desired initial angles, zero velocities."""
        d = self.samples(0, 1, dt)[0]
        return np.array([d[0], d[1], 0.0, 0.0])


@njit(cache=True)
def desired_samples(k0, dt, start, off, amp, om, ph, out):
    """Analytic th_d, dth_d, ddth_d of the scheduled segment at t_k = k dt for k = k0 .. k0 + len(out) - 1."""
    nseg = start.shape[0]
    for r in range(out.shape[0]):
        k = k0 + r
        t = k * dt
        j = 0
        while j + 1 < nseg and k >= start[j + 1]:
            j += 1
        for i in range(2):
            q = off[j, i]
            dq = 0.0
            ddq = 0.0
            for n in range(amp.shape[2]):
                a = amp[j, i, n]
                w = om[j, i, n]
                arg = w * t + ph[j, i, n]
                sn = math.sin(arg)
                q += a * sn
                dq += a * w * math.cos(arg)
                ddq -= a * w * w * sn
            out[r, i] = q
            out[r, 2 + i] = dq
            out[r, 4 + i] = ddq
