"""The offline experiment loop: the closed loop of Fig. 1 / Fig. 2 sample by sample, in one numba kernel.

Per sample k (t_k = k dt): u_PD (8); the feedforward's output (feedforward.output: the neural laws adapt first,
doc/paper-notes.md#13); u = u_PD + u_FF; the plant's sample under its conditions (core/model/conditions.advance: the
measured acceleration (27) under u, the plant holding u over the period (#14)); Craig's adaptation with that
acceleration (feedforward.after, #11). The estimates logged at sample k are those that formed its output. The
feedforward node runs the same two steps through feedforward.Feedforward and the plant node the same `advance`, so
a distributed run gives these numbers.

With real conditions (issue 24) the controllers see the measured state y_k (sensor noise), which is what `state`
logs (the graph publishes it on joint_states); the true state is `true_state`, the torque the plant applied after
saturation `applied_torque`. Without them both are None and `state` is the true state, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from .. import memory
from ..params import build as config
from ..analysis import excitation, monitors
from .feedforward import Segment, after, lead_sample, learning_mask, output, segments_of
from ..laws import LearningLaw
from ...graph import FEEDFORWARD_CONTROLLER, PD_CONTROLLER, PENDULUM_PLANT, TRAJECTORY_GENERATOR
from ..model.pd import pd_output
from ..model.pendulum import Pendulum
from ..model import noise
from ..model.conditions import Conditions, advance, measure_start
from ..model.plant import Plant
from ..params.scenario import Scenario
from ..model.trajectory import Schedule


@dataclass
class Experiment:
    """One scenario as the offline loop runs it (each part configured from its own node's parameters)."""

    scenario: str
    pendulum: Pendulum
    dt: float
    duration: float
    schedule: Schedule
    plant: Plant
    kp: np.ndarray
    kd: np.ndarray
    law: LearningLaw
    learn: np.ndarray
    state_bound: float
    learning_stop_time: float = -1.0
    ff_lead: float = 0.0  # feedforward output from the desired signals this many periods ahead (#17)
    trajectory: list = field(default_factory=list)  # config.trajectory_of: each segment's type, start, parameters
    excitation_window: excitation.Window | None = None  # the monitors' window (50), from excitation.rho / rate
    conditions: Conditions = field(default_factory=Conditions)  # the plant's real conditions (issue 24): none

    @classmethod
    def from_scenario(cls, sc: Scenario) -> "Experiment":
        pv, tv, dv, fv = (sc.node_values(n)
                          for n in (PENDULUM_PLANT, TRAJECTORY_GENERATOR, PD_CONTROLLER, FEEDFORWARD_CONTROLLER))
        dt = pv["dt"]
        n = config.sample_count(pv["duration"], dt)
        memory.check_plan(n, dt, pv["duration"], memory.SIMULATE_BYTES_PER_SAMPLE, "the offline run")
        law = config.law_from(fv, config.pendulum_from({**pv, **{k: fv[k] for k in fv if k.startswith("pendulum.")}}))
        return cls(scenario=sc.name, pendulum=config.pendulum_from(pv), dt=dt, duration=pv["duration"],
                   schedule=config.schedule_from(tv), plant=config.plant_from(pv), kp=np.asarray(dv["kp"], float),
                   kd=np.asarray(dv["kd"], float), law=law,
                   learn=learning_mask(n, dt, fv["learning_enabled"], fv["learning_stop_time"]),
                   state_bound=pv["state_bound"], learning_stop_time=fv["learning_stop_time"],
                   ff_lead=fv["ff_lead"], trajectory=config.trajectory_of(tv),
                   excitation_window=monitors.window_of(fv, dt), conditions=config.conditions_from(pv))

    @property
    def n_samples(self) -> int:
        return self.learn.size

    def segments(self) -> list[Segment]:
        return segments_of(self.law, self.learn)

    def run(self) -> "Run":
        return self.run_batch(self.law.estimates[None, :].copy(), self.law.context()[None, :].copy())[0]

    def run_batch(self, estimates: np.ndarray, contexts: np.ndarray) -> list["Run"]:
        """Many runs of this experiment at once (a sweep): one row of estimates and law context per run."""
        n = self.n_samples
        des = self.schedule.samples(0, n, self.dt)
        b, r = estimates.shape
        if b > 1:  # a sweep: b runs' logs at once
            memory.check_plan(n, self.dt, self.duration, 8 * (b * (r + 12) + 7), f"{b} offline runs at once")
        est_log = np.full((b, n, r), np.nan)
        x_log = np.full((b, n, 4), np.nan)
        u_log = np.full((b, n, 2), np.nan)
        upd_log = np.full((b, n, 2), np.nan)
        ff_log = np.full((b, n, 2), np.nan)
        acc_log = np.full((b, n, 2), np.nan)
        cond = self.conditions
        logged = n if cond.active else 1  # the true state and the applied torque, only where they differ
        xt_log = np.full((b, logged, 4), np.nan)
        ua_log = np.full((b, logged, 2), np.nan)
        est = np.ascontiguousarray(estimates, dtype=float).copy()
        kp = np.repeat(self.kp[None, :], b, axis=0)
        kd = np.repeat(self.kd[None, :], b, axis=0)
        p = self.plant
        diverged = closed_loop(self.law.law_id, self.law.adapt_first, est, np.ascontiguousarray(contexts, dtype=float),
                               self.dt, p.ad, p.bd, p.minv, p.dmat, p.kmat, kp, kd,
                               self.schedule.initial_state(self.dt), des, self.learn, self.state_bound, est_log, x_log,
                               u_log, upd_log, ff_log, acc_log, self.ff_lead, cond.pack(p), noise.key_of(cond.seed),
                               xt_log, ua_log)
        t = np.arange(n) * self.dt
        return [Run(self, t, des, x_log[i], u_log[i], est_log[i], upd_log[i], ff_log[i], acc_log[i],
                    None if diverged[i] < 0 else float(t[min(diverged[i], n - 1)]),
                    true_state=xt_log[i] if cond.active else None,
                    applied_torque=ua_log[i] if cond.active else None) for i in range(b)]


@dataclass
class Run:
    experiment: Experiment
    t: np.ndarray
    desired: np.ndarray  # (N, 6)
    state: np.ndarray  # (N, 4)
    torque: np.ndarray  # (N, 2) u = u_PD + u_FF held over sample k
    estimates: np.ndarray  # (N, r) in force at each sample's output
    pd_torque: np.ndarray  # (N, 2) u_PD (8)
    ff_torque: np.ndarray  # (N, 2) u_FF as the feedforward computed it (u - u_PD is not it in floating point)
    acceleration: np.ndarray  # (N, 2) (27) at the start of sample k under u
    diverged_at: float | None = None
    extra: dict = field(default_factory=dict)
    true_state: np.ndarray | None = None  # (N, 4) with real conditions: the plant's state (`state` is measured)
    applied_torque: np.ndarray | None = None  # (N, 2) with real conditions: u after the saturation

    @property
    def samples(self) -> int:
        """Samples before the divergence (all of them if none)."""
        ok = np.isfinite(self.state).all(axis=1) & np.isfinite(self.torque).all(axis=1)
        return int(np.argmin(ok)) if not ok.all() else ok.size


@njit(cache=True, parallel=True)
def closed_loop(law_id, adapt_first, est, ctx, dt, ad, bd, minv, dmat, kmat, kp, kd, x0, des, learn, bound,
                est_log, x_log, u_log, upd_log, ff_log, acc_log, lead, cond, key, xt_log, ua_log):
    nb = est.shape[0]
    n = des.shape[0]
    diverged = np.full(nb, -1)
    active = cond[0] != 0.0  # conditions.ACTIVE
    for b in prange(nb):
        x = x0.copy()
        xn = np.empty(4)
        y = np.empty(4)  # what the controllers see: x, or x with sensor noise
        yn = np.empty(4)
        ua = np.empty(2)
        filt = np.zeros(3)
        measure_start(x0, cond, key, y)
        upd = np.empty(2)
        uff = np.empty(2)
        u = np.empty(2)
        acc = np.zeros(2)
        ahead = np.empty(6)
        e = est[b]
        c = ctx[b]
        for k in range(n):
            d = des[k]
            pd_output(kp[b], kd[b], d, y, upd)
            d_out = d
            if lead != 0.0:
                lead_sample(d, des[min(k + 1, n - 1)], lead, ahead)
                d_out = ahead
            output(law_id, adapt_first, learn[k], e, c, d, d_out, y, acc, dt, uff)
            u[0] = upd[0] + uff[0]
            u[1] = upd[1] + uff[1]
            est_log[b, k, :] = e
            x_log[b, k, :] = y
            u_log[b, k, :] = u
            upd_log[b, k, :] = upd
            ff_log[b, k, :] = uff
            advance(k, x, y, u, cond, key, ad, bd, minv, dmat, kmat, filt, xn, yn, acc, ua)
            if active:
                xt_log[b, k, :] = x
                ua_log[b, k, :] = ua
            acc_log[b, k, :] = acc
            after(law_id, adapt_first, learn[k], e, c, d, y, acc, dt)
            bad = False
            for i in range(4):
                if not (abs(xn[i]) <= bound):
                    bad = True
            if bad:
                diverged[b] = k + 1
                break
            x[:] = xn
            y[:] = yn
    return diverged
