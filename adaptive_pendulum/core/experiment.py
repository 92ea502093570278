"""The offline experiment loop: the closed loop of Fig. 1 / Fig. 2 sample by sample, in one numba kernel.

Per sample k (t_k = k dt): u_PD (8); for the neural laws adapt, then output (notes 13); u = u_PD + u_FF; for
Craig's law the output comes first and the adaptation uses the acceleration it produces (notes 11); the plant
holds u over the period (notes 14). The estimates logged at sample k are those that formed its output.
The nodes call the very same kernels one sample at a time, so a distributed run gives these numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from .laws import LearningLaw, law_class
from .laws.kernels import adapt, control
from .parameters import FF, PD, PLANT, TRAJ
from .pd import pd_output
from .pendulum import Pendulum
from .plant import Plant, acceleration, step
from .scenario import Scenario
from .trajectory import Schedule, first_sample_at


def pendulum_from(values: dict) -> Pendulum:
    return Pendulum(length=values["pendulum.length"], mass=values["pendulum.mass"],
                    inertia=tuple(values["pendulum.inertia"]), damping=values.get("pendulum.damping", 1.0),
                    stiffness=values.get("pendulum.stiffness", 1.0), gravity=values["pendulum.gravity"])


def law_from(values: dict, pendulum: Pendulum, name: str | None = None) -> LearningLaw:
    """The feedforward law a feedforward_controller with these parameter values runs."""
    cls = law_class(name or values["learning_law"])
    extra = {"inertia_min": values["craig.inertia_min"]}
    return cls(pendulum, values["dt"], gains=values[f"{cls.name}.{cls.gain_name}"], kp=values["kp"], kd=values["kd"],
               psi=values["psi"], initial_estimates=values["initial_estimates"], lump_inertia=values["lump_inertia"], **extra)


def sample_count(duration: float, dt: float) -> int:
    """Samples k = 0 .. N-1 with t_{N-1} = duration: 120001 for 12 s at 0.1 ms."""
    return int(round(duration / dt)) + 1


def learning_mask(n: int, dt: float, enabled: bool, stop_time: float) -> np.ndarray:
    mask = np.full(n, bool(enabled))
    if stop_time >= 0.0:
        mask[first_sample_at(stop_time, dt):] = False
    return mask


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

    @classmethod
    def from_scenario(cls, sc: Scenario) -> "Experiment":
        pv, tv, dv, fv = (sc.node_values(n) for n in (PLANT, TRAJ, PD, FF))
        pendulum = pendulum_from(pv)
        dt = pv["dt"]
        schedule = Schedule(tuple(tv["trajectory.types"]), tuple(tv["trajectory.starts"]))
        n = sample_count(pv["duration"], dt)
        law = law_from(fv, pendulum_from({**pv, **{k: fv[k] for k in fv if k.startswith("pendulum.")}}))
        return cls(scenario=sc.name, pendulum=pendulum, dt=dt, duration=pv["duration"], schedule=schedule,
                   plant=Plant(pendulum, dt, pv["integrator"], pv["rk4_substeps"]), kp=np.asarray(dv["kp"], float),
                   kd=np.asarray(dv["kd"], float), law=law,
                   learn=learning_mask(n, dt, fv["learning_enabled"], fv["learning_stop_time"]),
                   state_bound=pv["state_bound"], learning_stop_time=fv["learning_stop_time"])

    @property
    def n_samples(self) -> int:
        return self.learn.size

    def run(self) -> "Run":
        return self.run_batch(self.law.estimates[None, :].copy(), self.law.context()[None, :].copy())[0]

    def run_batch(self, estimates: np.ndarray, contexts: np.ndarray) -> list["Run"]:
        """Many runs of this experiment at once (a sweep): one row of estimates and law context per run."""
        n = self.n_samples
        des = self.schedule.samples(0, n, self.dt)
        b, r = estimates.shape
        est_log = np.full((b, n, r), np.nan)
        x_log = np.full((b, n, 4), np.nan)
        u_log = np.full((b, n, 2), np.nan)
        est = np.ascontiguousarray(estimates, dtype=float).copy()
        kp = np.repeat(self.kp[None, :], b, axis=0)
        kd = np.repeat(self.kd[None, :], b, axis=0)
        p = self.plant
        diverged = closed_loop(self.law.law_id, self.law.adapt_first, est, np.ascontiguousarray(contexts, dtype=float),
                               self.dt, p.ad, p.bd, p.minv, p.dmat, p.kmat, kp, kd, self.schedule.initial_state(self.dt),
                               des, self.learn, self.state_bound, est_log, x_log, u_log)
        t = np.arange(n) * self.dt
        return [Run(self, t, des, x_log[i], u_log[i], est_log[i], None if diverged[i] < 0 else float(t[min(diverged[i], n - 1)]))
                for i in range(b)]


@dataclass
class Run:
    experiment: Experiment
    t: np.ndarray
    desired: np.ndarray  # (N, 6)
    state: np.ndarray  # (N, 4)
    torque: np.ndarray  # (N, 2) u = u_PD + u_FF
    estimates: np.ndarray  # (N, r) in force at each sample's output
    diverged_at: float | None = None
    extra: dict = field(default_factory=dict)


@njit(cache=True, parallel=True)
def closed_loop(law_id, adapt_first, est, ctx, dt, ad, bd, minv, dmat, kmat, kp, kd, x0, des, learn, bound,
                est_log, x_log, u_log):
    nb = est.shape[0]
    n = des.shape[0]
    diverged = np.full(nb, -1)
    for b in prange(nb):
        x = x0.copy()
        xn = np.empty(4)
        upd = np.empty(2)
        uff = np.empty(2)
        u = np.empty(2)
        acc = np.zeros(2)
        e = est[b]
        c = ctx[b]
        for k in range(n):
            d = des[k]
            pd_output(kp[b], kd[b], d, x, upd)
            if adapt_first and learn[k]:
                adapt(law_id, e, c, d, x, acc, dt)
            control(law_id, e, c, d, x, uff)
            u[0] = upd[0] + uff[0]
            u[1] = upd[1] + uff[1]
            est_log[b, k, :] = e
            x_log[b, k, :] = x
            u_log[b, k, :] = u
            if not adapt_first:
                acceleration(minv, dmat, kmat, x, u, acc)
                if learn[k]:
                    adapt(law_id, e, c, d, x, acc, dt)
            step(ad, bd, x, u, xn)
            bad = False
            for i in range(4):
                if not (abs(xn[i]) <= bound):
                    bad = True
            if bad:
                diverged[b] = k + 1
                break
            x[:] = xn
    return diverged
