"""Desired trajectories: segments as data, (47)/(48) and Fig. 8's non-PE pair among them, joined in a schedule.

A segment is one of
- `Sines`: per joint an offset plus a sum of sinusoids, th_id(t) = c_i + sum a sin(w t + phi), with analytic
  first and second derivatives; its spectral lines (what persistent excitation (50) counts) are data. The paper's
  (47)/(48) (`paper_pe`) and Fig. 8's training pair (`non_pe`) are two named instances; `hold` is one without
  sinusoids (constant angles);
- `Samples`: a table of time and joint angles (optionally velocities and accelerations) read from a CSV file,
  interpolated by cubic splines (twice continuously differentiable); a derivative the file lacks is the
  derivative of the spline of the column below it.
A schedule is a list of segments with start times: Fig. 8's switch at 2 pi s is data, not code
(doc/paper-notes.md#16). Every segment is evaluated on the run's absolute time t, CSV times included.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from numba import njit

from ..errors import BadInput

HALF_PI = 0.5 * math.pi

Term = tuple[float, float, float]  # (amplitude a, angular frequency w in rad/s, phase phi in rad)


@dataclass(frozen=True)
class Sines:
    """th_id(t) = offsets[i] + sum over terms[i] of a sin(w t + phi), i = joint 1, 2."""

    offsets: tuple[float, float]
    terms: tuple[tuple[Term, ...], tuple[Term, ...]]

    @classmethod
    def of(cls, offsets, joints, names) -> "Sines":
        """From per-joint (amplitudes, frequencies, phases) arrays; `names[i][m]` is the parameter holding array m
        of joint i (for the one-line error when their lengths differ)."""
        terms = []
        for arrays, joint_names in zip(joints, names):
            lengths = [len(a) for a in arrays]
            if len(set(lengths)) != 1:
                detail = ", ".join(f"{n} has {k}" for n, k in zip(joint_names, lengths))
                raise BadInput(f"{detail} values: unequal lengths (one amplitude, frequency and phase per sinusoid)")
            terms.append(tuple((float(a), float(w), float(p)) for a, w, p in zip(*arrays)))
        return cls((float(offsets[0]), float(offsets[1])), (terms[0], terms[1]))

    @classmethod
    def hold(cls, angles) -> "Sines":
        return cls((float(angles[0]), float(angles[1])), ((), ()))

    def text(self) -> str:
        """The segment as formulas: 'th1d = 2 sin(4 t) - sin(8 t); th2d = ...'."""
        out = []
        for i, (c, terms) in enumerate(zip(self.offsets, self.terms), 1):
            parts = [f"{c:g}"] if c or not terms else []
            for a, w, p in terms:
                arg = f"{w:g} t" + (f" {'+' if p > 0 else '-'} {abs(p):.4g}" if p else "")
                mag = "" if abs(a) == 1 else f"{abs(a):g} "
                parts.append(f"{'-' if a < 0 else '+' if parts else ''} {mag}sin({arg})".strip())
            out.append(f"th{i}d = " + " ".join(parts))
        return "; ".join(out)

    def at(self, t: float) -> np.ndarray:
        """[th1d, th2d, dth1d, dth2d, ddth1d, ddth2d] at time t."""
        out = np.empty(6)
        off, amp, om, ph = _sines_table([self])
        sines_row(t, off[0], amp[0], om[0], ph[0], out)
        return out


#: The paper's trajectories as instances of Sines.
NAMED: dict[str, Sines] = {
    # (47) th1d = 2 sin 4t - sin 8t ; (48) th2d = 1 + cos 4t - cos 8t
    "paper_pe": Sines((0.0, 1.0), (((2.0, 4.0, 0.0), (-1.0, 8.0, 0.0)), ((1.0, 4.0, HALF_PI), (-1.0, 8.0, HALF_PI)))),
    # Fig. 8 training pair, not persistently exciting: th1d = 1 - cos 2t ; th2d = sin 2t
    "non_pe": Sines((1.0, 0.0), (((-1.0, 2.0, HALF_PI),), ((1.0, 2.0, 0.0),))),
}
EQUATIONS = {"paper_pe": "(47)/(48) th1d = 2 sin 4t - sin 8t, th2d = 1 + cos 4t - cos 8t",
             "non_pe": "Fig. 8's training pair th1d = 1 - cos 2t, th2d = sin 2t"}
#: Every segment type: the named ones, then the three kinds given by parameters.
TYPES = (*NAMED, "sines", "samples", "hold")
#: A join whose angle or velocity jumps by more than this (rad, rad/s) is reported as discontinuous.
JOIN_TOLERANCE = 1e-4
#: A step between two CSV rows longer than this many times the file's median step is a gap.
GAP_FACTOR = 10.0
#: Columns of a samples file: t, then angles, then optionally velocities, then optionally accelerations.
CSV_COLUMNS = ("t", "th1", "th2", "dth1", "dth2", "ddth1", "ddth2")


@dataclass(frozen=True, eq=False)
class Samples:
    """A CSV table t, th1, th2 [, dth1, dth2 [, ddth1, ddth2]] interpolated by cubic splines (C2) in t."""

    path: str
    t: np.ndarray = field(repr=False)
    columns: np.ndarray = field(repr=False)  # (m, 2), (m, 4) or (m, 6)
    name: str = "the samples file"  # the parameter that names the file, for errors

    @classmethod
    def read(cls, path: str, name: str) -> "Samples":
        """Read and check a samples file; every problem is one line naming the parameter `name`, the file and the
        line."""
        where = f"{name} {path}"
        p = Path(path)
        if p.is_dir():
            raise BadInput(f"{name}: {path} is a directory, not a CSV file")
        if not p.is_file():
            rel = "" if p.is_absolute() else f" (relative to the working directory {os.getcwd()})"
            raise BadInput(f"{name}: no such file {path}{rel}")
        try:
            text = p.read_text(encoding="utf-8-sig")  # a byte-order mark (Excel's "CSV UTF-8") is not data
        except (OSError, UnicodeDecodeError) as exc:
            raise BadInput(f"{where}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
        rows, lines, width = [], [], None
        for number, line in enumerate(text.splitlines(), 1):
            body = line.split("#", 1)[0].strip()
            if not body:
                continue
            fields = [f.strip() for f in body.split(",")]
            if width is None and not rows and not _is_number(fields[0]):
                width = len(fields)  # a header line
                continue
            if width is None:
                width = len(fields)
            if width not in (3, 5, 7):
                raise BadInput(f"{where} line {number}: {width} columns; expected 3, 5 or 7 "
                               f"({', '.join(CSV_COLUMNS)}, the last four optional)")
            if len(fields) != width or "" in fields:
                raise BadInput(f"{where} line {number}: {sum(1 for f in fields if f)} values where the file has "
                               f"{width} columns (a gap)")
            values = []
            for col, f in zip(CSV_COLUMNS, fields):
                if not _is_number(f):
                    raise BadInput(f"{where} line {number}: {col} {f!r} is not a number")
                v = float(f)
                if not math.isfinite(v):
                    raise BadInput(f"{where} line {number}: {col} is {f} (every value must be finite)")
                values.append(v)
            rows.append(values)
            lines.append(number)
        if len(rows) < 4:
            raise BadInput(f"{where}: {len(rows)} rows of samples; a cubic spline needs at least 4")
        data = np.array(rows)
        t = data[:, 0]
        steps = np.diff(t)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            raise BadInput(f"{where} line {lines[i]}: t = {t[i]:g} s after {t[i - 1]:g} s (times must increase)")
        median = float(np.median(steps))
        gaps = np.flatnonzero(steps > GAP_FACTOR * median)
        if gaps.size:
            i = int(gaps[0]) + 1
            raise BadInput(f"{where} line {lines[i]}: t jumps from {t[i - 1]:g} to {t[i]:g} s, more than "
                           f"{GAP_FACTOR:g} x the median step {median:g} s (a gap)")
        return cls(str(path), t, data[:, 1:], name)

    @cached_property
    def splines(self) -> list:
        """One C2 cubic spline (not-a-knot ends) per pair of columns the file gives: angles, velocities,
        accelerations."""
        from scipy.interpolate import CubicSpline

        return [CubicSpline(self.t, self.columns[:, c:c + 2], axis=0, extrapolate=True)
                for c in range(0, self.columns.shape[1], 2)]

    def covers(self, a: float, b: float) -> bool:
        tol = 1e-9 * max(1.0, abs(a), abs(b))
        return self.t[0] <= a + tol and self.t[-1] >= b - tol

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """(len(t), 6) [th1d, th2d, dth1d, dth2d, ddth1d, ddth2d]: each given column from its own spline, a
        missing derivative from the derivative of the spline below it."""
        out = np.empty((t.size, 6))
        s = self.splines
        out[:, 0:2] = s[0](t)
        out[:, 2:4] = s[1](t) if len(s) > 1 else s[0](t, 1)
        out[:, 4:6] = s[2](t) if len(s) > 2 else s[-1](t, 3 - len(s))
        return out

    def at(self, t: float) -> np.ndarray:
        return self.evaluate(np.array([t]))[0]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


Segment = Sines | Samples


def first_sample_at(t: float, dt: float) -> int:
    """Index of the first sample k with k dt >= t (robust to k dt rounding)."""
    return max(0, int(math.ceil(t / dt - 1e-6)))


@dataclass(frozen=True)
class Schedule:
    """Segments of trajectory types; segment j runs from starts[j] until starts[j+1] (the last until `end`, the
    run's duration, where it is known). `segments` may be left out where every type is a named one."""

    types: tuple[str, ...] = ("paper_pe",)
    starts: tuple[float, ...] = (0.0,)
    segments: tuple[Segment, ...] | None = None
    end: float | None = None

    @staticmethod
    def check(types, starts) -> None:
        """The types and start times alone (before any segment is built from its parameters)."""
        if not types:
            raise BadInput("trajectory.types is empty: give at least one trajectory type")
        if len(types) != len(starts):
            raise BadInput(f"trajectory.types has {len(types)} entries but trajectory.starts has {len(starts)}")
        for name in types:
            if name not in TYPES:
                raise BadInput(f"unknown trajectory type {name!r} (expected one of {', '.join(TYPES)})")
        if starts[0] != 0.0:
            raise BadInput("trajectory.starts must begin with 0.0")
        if any(b <= a for a, b in zip(starts, starts[1:])):
            raise BadInput("trajectory.starts must be strictly increasing")

    def __post_init__(self):
        self.check(self.types, self.starts)
        if self.segments is None:
            given = [n for n in self.types if n not in NAMED]
            if given:
                raise BadInput(f"trajectory type {given[0]!r} needs its segment parameters")
            object.__setattr__(self, "segments", tuple(NAMED[n] for n in self.types))
        if len(self.segments) != len(self.types):
            raise BadInput(f"{len(self.segments)} segments for {len(self.types)} trajectory types")
        for j, seg in enumerate(self.segments):
            if isinstance(seg, Samples):
                a, b = self.span(j)
                if not seg.covers(a, a if b is None else b):
                    raise BadInput(f"{seg.name} {seg.path} covers t = {seg.t[0]:g} .. "
                                   f"{seg.t[-1]:g} s but segment {j + 1} runs {a:g} .. "
                                   f"{'the end' if b is None else f'{b:g}'} s (its times are the run's time)")

    def span(self, j: int) -> tuple[float, float | None]:
        return self.starts[j], self.starts[j + 1] if j + 1 < len(self.starts) else self.end

    def tables(self, dt: float):
        """Arrays for the kernel: start sample per segment, offsets (S,2), amp/freq/phase (S,2,T) (zeros for a
        samples segment, whose rows samples() fills in)."""
        start = np.array([first_sample_at(t, dt) for t in self.starts], dtype=np.int64)
        return (start, *_sines_table(self.segments))

    def samples(self, k0: int, n: int, dt: float) -> np.ndarray:
        """Desired samples k0 .. k0+n-1 as an (n, 6) array [th1d, th2d, dth1d, dth2d, ddth1d, ddth2d]."""
        out = np.empty((n, 6))
        start, off, amp, om, ph = self.tables(dt)
        desired_samples(k0, dt, start, off, amp, om, ph, out)
        bounds = list(start) + [np.iinfo(np.int64).max]
        for j, seg in enumerate(self.segments):
            if isinstance(seg, Samples):
                a, b = max(bounds[j], k0), min(bounds[j + 1], k0 + n)
                if a < b:
                    out[a - k0:b - k0] = seg.evaluate(np.arange(a, b) * dt)
        return out

    def initial_state(self, dt: float) -> np.ndarray:
        """(doc/paper-notes.md#15) desired initial angles, zero velocities."""
        d = self.samples(0, 1, dt)[0]
        return np.array([d[0], d[1], 0.0, 0.0])

    def joins(self) -> list[dict]:
        """Each join between segments: where, and the jump of the desired angles and velocities across it (the
        new segment's value minus the old one's, both at the start time)."""
        out = []
        for j in range(1, len(self.segments)):
            t = self.starts[j]
            jump = self.segments[j].at(t) - self.segments[j - 1].at(t)
            out.append({"segment": j + 1, "t": t, "from": self.types[j - 1], "to": self.types[j],
                        "angle": jump[0:2].tolist(), "velocity": jump[2:4].tolist()})
        return out

    def discontinuities(self) -> list[str]:
        """One warning line per join whose angle or velocity jumps by more than JOIN_TOLERANCE."""
        lines = []
        for j in self.joins():
            what = [f"{kind} by [{', '.join(f'{v:+.4g}' if abs(v) > 1e-12 else '0' for v in j[kind])}] {unit}"
                    for kind, unit in (("angle", "rad"), ("velocity", "rad/s"))
                    if max(abs(v) for v in j[kind]) > JOIN_TOLERANCE]
            if what:
                lines.append(f"trajectory join at t = {j['t']:g} s (segment {j['segment'] - 1} {j['from']} -> "
                             f"segment {j['segment']} {j['to']}) is discontinuous: it jumps in {' and in '.join(what)}")
        return lines


def _sines_table(segments):
    """offsets (S,2) and amplitude, frequency, phase (S,2,T) of the Sines among `segments` (zeros elsewhere)."""
    nterms = max([len(t) for seg in segments if isinstance(seg, Sines) for t in seg.terms] + [0])
    s = len(segments)
    off = np.zeros((s, 2))
    amp, om, ph = (np.zeros((s, 2, nterms)) for _ in range(3))
    for j, seg in enumerate(segments):
        if isinstance(seg, Sines):
            off[j] = seg.offsets
            for i, terms in enumerate(seg.terms):
                for n, (a, w, p) in enumerate(terms):
                    amp[j, i, n], om[j, i, n], ph[j, i, n] = a, w, p
    return off, amp, om, ph


@njit(cache=True)
def sines_row(t, off, amp, om, ph, out):
    """th_d, dth_d, ddth_d of one Sines segment (off (2,), amp/om/ph (2,T)) at time t, exact derivatives."""
    for i in range(2):
        q = off[i]
        dq = 0.0
        ddq = 0.0
        for n in range(amp.shape[1]):
            a = amp[i, n]
            w = om[i, n]
            arg = w * t + ph[i, n]
            sn = math.sin(arg)
            q += a * sn
            dq += a * w * math.cos(arg)
            ddq -= a * w * w * sn
        out[i] = q
        out[2 + i] = dq
        out[4 + i] = ddq


@njit(cache=True)
def desired_samples(k0, dt, start, off, amp, om, ph, out):
    """th_d, dth_d, ddth_d of the scheduled Sines segment at t_k = k dt for k = k0 .. k0 + len(out) - 1."""
    nseg = start.shape[0]
    for r in range(out.shape[0]):
        k = k0 + r
        j = 0
        while j + 1 < nseg and k >= start[j + 1]:
            j += 1
        sines_row(k * dt, off[j], amp[j], om[j], ph[j], out[r])
