"""The two monitors of a run, offline and live: persistent excitation (50) (excitation.py) and the Lyapunov
function (20) of the GAS laws (lyapunov.py, a simulation diagnostic).

Offline: `summaries` gives metrics.json's "excitation" and "lyapunov" from a run's arrays (an offline run, a graph
run's bag alike). Live: `Live` is what the feedforward stepper feeds sample by sample; it returns the rows the
node publishes on feedforward/excitation (every 1/excitation.rate s) and feedforward/lyapunov (every
1/lyapunov.rate s). The monitors only observe: they never touch the law's estimates.
"""

from __future__ import annotations

import copy

import numpy as np

from . import excitation, lyapunov
from ..laws import LearningLaw
from ..laws.robust import Robust


def window_of(values: dict, dt: float) -> excitation.Window:
    """The excitation window of a feedforward_controller's values (the offline metrics use the same one; with
    excitation.rate 0, i.e. not published, at the default rate)."""
    rate = float(values.get("excitation.rate", excitation.DEFAULT_RATE)) or excitation.DEFAULT_RATE
    return excitation.Window(dt, rate, float(values.get("excitation.rho", excitation.DEFAULT_RHO)))




def law_for(law: LearningLaw, gains: dict | None) -> LearningLaw:
    """A copy of `law` with a segment's recorded gains (its own, kp, kd, psi, the robust modification)."""
    own = copy.copy(law)
    if gains:
        own.configure(**{k: v for k, v in (("gains", gains.get(law.gain_parameter)), ("kp", gains.get("kp")),
                                           ("kd", gains.get("kd")), ("psi", gains.get("psi"))) if v is not None},
                      robust=Robust.of(gains) if law.gain_parameter in gains else law.robust)
    return own


def lyapunov_summary(law: LearningLaw, segments, desired, state, estimates) -> dict | None:
    """metrics.json "lyapunov": increases of V from sample to sample inside the learning segments of a GAS law
    (with its gains there); None when V is not defined (not a GAS law, a zero gain, no SPR P)."""
    if law.name not in lyapunov.GAS_LAWS:
        return None
    total, worst, any_defined, modification = 0, 0.0, False, "none"
    for seg in segments or [{"start_k": 0, "end_k": desired.shape[0] - 1, "learning_enabled": True, "gains": {}}]:
        if not seg["learning_enabled"] or seg.get("law", law.name) != law.name:
            continue
        f = lyapunov.Function(law_for(law, seg.get("gains")), law.pendulum)
        if not f.defined:
            continue
        any_defined = True
        modification = f.modification
        sl = slice(seg["start_k"], seg["end_k"] + 1)
        s = lyapunov.increases(f.of(desired[sl], state[sl], estimates[sl])[:, 0])
        total += s["increases"]
        worst = max(worst, s["max_increase"])
    if not any_defined:
        return None
    out = {"increases": total, "max_increase": worst}
    if modification != "none":  # what V of (20) says under the modification (lyapunov.STATEMENTS)
        out.update(modification=modification, statement=lyapunov.STATEMENTS[modification])
    return out


def summaries(law: LearningLaw | None, segments, t, desired, state, estimates, acceleration, windows,
              window: excitation.Window) -> dict:
    """{"excitation": ..., "lyapunov": ...} of metrics.json; both None for a run whose law changed (a switch)."""
    if law is None or t.size == 0:
        return {"excitation": None, "lyapunov": None}
    return {"excitation": excitation.summary(law, t, desired, state, acceleration, windows, window),
            "lyapunov": lyapunov_summary(law, segments, desired, state, estimates)}


class Live:
    """The feedforward node's monitors, fed one sample at a time by core/feedforward.Feedforward."""

    def __init__(self, law: LearningLaw, pendulum, values: dict, dt: float):
        self.dt = dt
        self._zero = np.zeros(2)
        self.configure(law, pendulum, values)

    def configure(self, law: LearningLaw, pendulum, values: dict) -> None:
        """(Re)build for the law in force and the current parameter values (a switch, new gains, new rates)."""
        self.law = law
        rate = float(values.get("excitation.rate", excitation.DEFAULT_RATE))
        rho = float(values.get("excitation.rho", excitation.DEFAULT_RHO))
        self.excitation = excitation.Monitor(law, excitation.Window(self.dt, rate, rho)) if rate > 0 else None
        lrate = float(values.get("lyapunov.rate", lyapunov.DEFAULT_RATE))
        self.v_every = max(1, int(round(1.0 / (lrate * self.dt)))) if lrate > 0 else 0
        self.v = lyapunov.Function(law, pendulum) if self.v_every and law.name in lyapunov.GAS_LAWS else None
        if self.v is not None and not self.v.defined:
            self.v = None
        self.excitation_labels = excitation.value_labels(law.labels)

    def regressor(self, k: int, d, x, acc) -> np.ndarray | None:
        """Sample k's regressor row into the excitation window: the row to publish at a block end, else None."""
        if self.excitation is None:
            return None
        return self.excitation.push(d, x, self._zero if acc is None else acc)

    def lyapunov(self, k: int, d, x, estimates) -> np.ndarray | None:
        """V and its two terms at sample k, every 1/lyapunov.rate s."""
        if self.v is None or k % self.v_every:
            return None
        return self.v.of(d[None, :], x[None, :], estimates[None, :])[0]


def published(law: LearningLaw, values: dict, dt: float, desired, state, estimates, acceleration):
    """What the feedforward node publishes on feedforward/excitation and feedforward/lyapunov for an offline run
    of one law: ((k, rows) of excitation or None, (k, rows) of lyapunov or None), as Live computes them."""
    n = desired.shape[0]
    exc = lyap = None
    rate = float(values.get("excitation.rate", excitation.DEFAULT_RATE))
    if rate > 0 and n:
        window = excitation.Window(dt, rate, float(values.get("excitation.rho", excitation.DEFAULT_RHO)))
        s = excitation.series(law, np.arange(n) * dt, desired, state, acceleration, window)
        if s.rows.shape[0]:  # a run shorter than one block has no row
            exc = (np.arange(s.rows.shape[0], dtype=np.int64) * window.block + window.block - 1, s.rows)
    lrate = float(values.get("lyapunov.rate", lyapunov.DEFAULT_RATE))
    if lrate > 0 and n and law.name in lyapunov.GAS_LAWS:
        f = lyapunov.Function(law, law.pendulum)
        if f.defined:
            k = np.arange(0, n, max(1, int(round(1.0 / (lrate * dt)))), dtype=np.int64)
            lyap = (k, f.of(desired[k], state[k], estimates[k]))
    return exc, lyap
