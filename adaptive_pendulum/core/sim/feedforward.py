"""The feedforward block of Fig. 1 / Fig. 2 one sample at a time: which law runs, when it learns, in what order.

Per sample k (doc/paper-notes.md#13): the neural laws adapt with sample k's training signal, then form sample k's
output; Craig's law forms its output first and adapts once the plant's acceleration under it is known (#11).
`output` and `after` are those two steps; the offline loop (experiment.closed_loop) and the feedforward node
(through `Feedforward`) call them in the same order, so both give the same numbers.

A parameter change (law, gains, learning) applies between samples: after sample k-1 is complete, before sample k's
output. A law switch carries the estimates over through (37). Each stretch of samples with one law, one set of
gains and one learning state is a `Segment`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..params import build as config
from ..laws import LearningLaw, law_class
from ..analysis.monitors import Live
from ..laws.kernels import adapt, control
from ..model.trajectory import first_sample_at
from ..laws import LAWS
from ..model.pendulum import Pendulum

NEVER = 1 << 62


@njit(cache=True)
def output(law_id, adapt_first, learn, est, ctx, d, d_out, x, acc, dt, out):
    """Sample k's contribution: the neural laws first adapt with sample k's signal (#13); the output is formed from
    d_out, the desired sample itself or the one ff_lead periods ahead (lead_sample)."""
    if adapt_first and learn:
        adapt(law_id, est, ctx, d, x, acc, dt)
    control(law_id, est, ctx, d_out, x, out)


@njit(cache=True)
def lead_sample(d, d_next, lead, out):
    """The desired sample `lead` periods after d, between d and d_next (linear: second order in dt for the small leads
    it is for). lead = 0.5 compensates the zero-order hold's half-period delay of the torque (doc/paper-notes.md#17)."""
    for i in range(d.shape[0]):
        out[i] = d[i] + lead * (d_next[i] - d[i])


@njit(cache=True)
def after(law_id, adapt_first, learn, est, ctx, d, x, acc, dt):
    """Craig's adaptation of sample k with the acceleration its output produced (#11, #13)."""
    if not adapt_first and learn:
        adapt(law_id, est, ctx, d, x, acc, dt)


def stop_sample(stop_time: float, dt: float) -> int:
    """The first sample learning_stop_time freezes (NEVER for a negative time)."""
    return first_sample_at(stop_time, dt) if stop_time >= 0.0 else NEVER


def learning_mask(n: int, dt: float, enabled: bool, stop_time: float) -> np.ndarray:
    """learning(k) of samples 0 .. n-1 under fixed parameters: enabled and before learning_stop_time."""
    mask = np.full(n, bool(enabled))
    mask[min(stop_sample(stop_time, dt), n):] = False
    return mask


@dataclass
class Segment:
    """Samples start_k .. end_k (inclusive; None while running) with one law, gains and learning state."""

    law: str
    start_k: int
    learning: bool
    gains: dict[str, list[float]]
    end_k: int | None = None

    def as_dict(self, dt: float) -> dict:
        return {"law": self.law, "start_s": round(self.start_k * dt, 9),
                "end_s": None if self.end_k is None else round(self.end_k * dt, 9), "learning_enabled": self.learning,
                "gains": self.gains}


def law_gains(law: LearningLaw) -> dict[str, list[float]]:
    """The gains a segment records: the law's own and the PD / filter gains it uses, and its robust modification
    (core/laws/robust.py) when it has one."""
    gains = {law.gain_parameter: law.gains.tolist(), "kp": law.kp.tolist(), "kd": law.kd.tolist(),
             "psi": law.psi.tolist()}
    if law.robust.modification != "none":
        gains.update(law.robust.as_values())
    return gains


def segments_of(law: LearningLaw, learn: np.ndarray) -> list[Segment]:
    """The segments of an offline run: one law and its gains, split where learning turns on or off."""
    cuts = [0] + (np.flatnonzero(np.diff(learn.astype(np.int8))) + 1).tolist()
    segs = [Segment(law.name, a, bool(learn[a]), law_gains(law), end_k=b - 1)
            for a, b in zip(cuts, cuts[1:] + [learn.size])]
    return segs


class Feedforward:
    """The feedforward of a feedforward_controller's parameter values, stepped one sample at a time.

    step(k, d, x, acc) returns sample k's contribution; `acc` is the measured acceleration of sample k-1, which
    Craig's law needs (waiting_for() says which sample, or None). request(values) queues a parameter change for
    the next sample. After each step, `law.estimates` are those that formed the output, `segments` the run's, and
    `excitation` / `lyapunov` the monitors' rows (k, values) due at this step, or None (core/monitors.py).
    """

    def __init__(self, values: dict):
        self.values = dict(values)
        self.dt = float(values["dt"])
        self.law = config.law_from(values, config.pendulum_from(values))
        self._flags(values)
        self.pending: tuple[int, np.ndarray, np.ndarray, bool] | None = None  # Craig: (k, d, x, learn) of k
        self.requested: dict | None = None
        self.segments: list[Segment] = []
        self.switches: list[tuple[int, str, str]] = []  # (k, from law, to law)
        self._announced = 0
        self._reconfigured = True
        self._zero = np.zeros(2)
        self._out = np.empty(2)
        self._ahead = np.empty(6)
        self.monitors = Live(self.law, self.law.pendulum, self.values, self.dt)
        self.excitation: tuple[int, np.ndarray] | None = None
        self.lyapunov: tuple[int, np.ndarray] | None = None

    def _flags(self, values: dict) -> None:
        self.enabled = bool(values["learning_enabled"])
        self.stop_k = stop_sample(values["learning_stop_time"], self.dt)
        self.lead = float(values["ff_lead"])

    def learning(self, k: int) -> bool:
        return self.enabled and k < self.stop_k

    def request(self, values: dict) -> None:
        """New parameter values; they apply at the next step, once the previous sample is complete."""
        self.requested = dict(values)

    def waiting_for(self) -> int | None:
        """The sample whose measured acceleration the next step needs (Craig learning, or Craig's W (42) for the
        excitation monitor), or None."""
        if self.pending is None:
            return None
        return self.pending[0] if self.pending[3] or self.monitors.excitation is not None else None

    def _apply(self, k: int) -> None:
        values, self.requested = self.requested, None
        if values["learning_law"] != self.law.name:
            new = config.law_from(values, self.law.pendulum)
            new.take_over(self.law)
            self.switches.append((k, self.law.name, new.name))
            self.law = new
        else:
            self.law.configure(**config.law_settings(values, law_class(self.law.name)))
        self.values = values
        self._flags(values)
        self._reconfigured = True
        self.monitors.configure(self.law, self.law.pendulum, values)

    def step(self, k: int, d: np.ndarray, x: np.ndarray, acc: np.ndarray | None = None,
             d_next: np.ndarray | None = None) -> np.ndarray:
        """d_next: the desired sample k+1, for an ff_lead > 0 (the last sample has none: d itself stands in)."""
        law = self.law
        self.excitation = self.lyapunov = None
        if self.pending is not None:
            kp, dp, xp, learn = self.pending
            if learn:
                if acc is None:
                    raise ValueError(f"sample {k} needs the measured acceleration of sample {kp} (Craig's W (42))")
                after(law.law_id, law.adapt_first, learn, law.estimates, law.context(), dp, xp, acc, self.dt)
            if acc is not None:  # Craig's W (42) of sample k-1 needs its measured acceleration
                self._observe_regressor(kp, dp, xp, acc)
            self.pending = None
        if self.requested is not None:
            self._apply(k)
            law = self.law
        learn = self.learning(k)
        self._track(k, learn)
        d_out = d
        if self.lead:
            lead_sample(d, d if d_next is None else d_next, self.lead, self._ahead)
            d_out = self._ahead
        output(law.law_id, law.adapt_first, learn, law.estimates, law.context(), d, d_out, x, self._zero, self.dt,
               self._out)
        if not law.adapt_first:
            self.pending = (k, d, x, learn)
        else:
            self._observe_regressor(k, d, x, None)
        row = self.monitors.lyapunov(k, d, x, law.estimates)
        if row is not None:
            self.lyapunov = (k, row)
        return self._out

    def _observe_regressor(self, k: int, d, x, acc) -> None:
        row = self.monitors.regressor(k, d, x, acc)
        if row is not None:
            self.excitation = (k, row)

    def _track(self, k: int, learn: bool) -> None:
        """A new segment where the law, its gains or learning change (the gains are compared only after a change)."""
        last = self.segments[-1] if self.segments else None
        if last is not None and last.learning == learn and not self._reconfigured:
            return
        self._reconfigured = False
        gains = law_gains(self.law)
        if last is None or (last.law, last.learning, last.gains) != (self.law.name, learn, gains):
            if last is not None:
                last.end_k = k - 1
            self.segments.append(Segment(self.law.name, k, learn, gains))

    def unannounced(self) -> list[Segment]:
        """The segments started since the last call (the node announces each once)."""
        new = self.segments[self._announced:]
        self._announced = len(self.segments)
        return new


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel a feedforward may run, for every law, before sample 0."""

    d, x, acc, out = np.zeros(6), np.zeros(4), np.zeros(2), np.empty(2)
    lead_sample(d, d, 0.5, np.empty(6))
    for cls in LAWS.values():
        law = cls(Pendulum(), 1e-4)
        est = law.estimates.copy()
        for learn in (False, True):
            output(law.law_id, law.adapt_first, learn, est, law.context(), d, d, x, acc, 1e-4, out)
            after(law.law_id, law.adapt_first, learn, est, law.context(), d, x, acc, 1e-4)
