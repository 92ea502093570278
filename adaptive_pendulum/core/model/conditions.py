"""Real conditions in the plant (issue 24), all off by default: sensor noise, the acceleration a robot measures,
torque saturation, Coulomb friction, the nonlinear pendulum, a disturbance torque.

One per-sample entry point, `advance` (a numba kernel), used by the offline loop (core/sim/experiment.py) and, through
`PlantConditions.step`, by the plant node, so both integrate and measure the same way. Sample k, from the true
state x_k, the state y_k the controllers were sent, and the commanded u_k = u_PD + u_FF:

1. the applied torque u_a = clip(u_k, -limit, +limit) per joint (`saturation.torque`; 0: no limit), held over the
   period (doc/paper-notes.md#14);
2. the true state x_{k+1}. With the linear plant of (27)-(29) (only noise and saturation on) the exact zero-order
   hold of plant.py, bit for bit the paper's plant. With any of the nonlinear conditions it integrates
       M th'' = u_a + d(t) - D th' - K_c th - mgL sin(th) - F_c sign(th')      (gravity_model sine)
       M th'' = u_a + d(t) - D th' - K th - F_c sign(th')                      (gravity_model linear)
   (K_c = K - mgL I: the coupling spring kL^2 of (29) stays linear; d_i(t) = a_i sin(w_i t) the disturbance,
   F_c the Coulomb friction at each pivot) by classical RK4 with `rk4_substeps` substeps per period (10: 10 us
   at the paper's 0.1 ms), the disturbance evaluated at the substep times;
3. the measurement y_{k+1} = x_{k+1} + n_{k+1}: Gaussian noise of `noise.angle_std` on the angles and
   `noise.velocity_std` on the velocities, from the counter-based generator of noise.py (sample k+1's noise
   depends only on the seed and k+1);
4. the acceleration of sample k that Craig's W (42) gets: the true one, (27) at the start of the held sample as
   without conditions (doc/paper-notes.md#11), or what a robot has, the filtered difference of the measured
   velocity: r_k = (y'_{k+1} - y'_k) / dt through a first-order low-pass of cutoff f_c
   (`noise.acceleration_cutoff`, Hz): a_k = a_{k-1} + alpha (r_k - a_{k-1}), alpha = 1 - exp(-2 pi f_c dt),
   a_0 = r_0. `noise.acceleration` auto takes the filtered one when there is noise, the true one otherwise.
   The difference needs y_{k+1}, so the acceleration of sample k is known once the plant has stepped: causal,
   since Craig's law adapts sample k at sample k+1 (core/sim/feedforward.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import noise
from .plant import Plant, acceleration, step
from .signals import DTH, TH

GRAVITY_MODELS = ("linear", "sine")
ACCELERATION_SOURCES = ("auto", "true", "filtered")

# the packed array the kernel reads
ACTIVE, NOISY, NONLINEAR, FILTERED, SATURATES = 0, 1, 2, 3, 4
DT, ANGLE_STD, VELOCITY_STD, ALPHA, SUBSTEPS, SINE, MGL = 5, 6, 7, 8, 9, 10, 11
LIMIT, COULOMB, AMPLITUDE, FREQUENCY = 12, 14, 16, 18  # two entries each
KC = 20  # four entries: the stiffness matrix without gravity, row-major
SIZE = 24


@dataclass(frozen=True)
class Conditions:
    """The plant's real conditions (pendulum_plant's noise.*, saturation.*, friction.*, disturbance.*,
    pendulum.gravity_model); the defaults are the paper's ideal plant."""

    angle_std: float = 0.0
    velocity_std: float = 0.0
    seed: int = 0
    acceleration: str = "auto"
    acceleration_cutoff: float = 50.0
    torque_limit: tuple[float, float] = (0.0, 0.0)
    coulomb: tuple[float, float] = (0.0, 0.0)
    gravity_model: str = "linear"
    disturbance_amplitude: tuple[float, float] = (0.0, 0.0)
    disturbance_frequency: tuple[float, float] = (1.0, 1.0)
    substeps: int = 10

    @property
    def noisy(self) -> bool:
        return self.angle_std > 0.0 or self.velocity_std > 0.0

    @property
    def filtered_acceleration(self) -> bool:
        return self.acceleration == "filtered" or (self.acceleration == "auto" and self.noisy)

    @property
    def saturates(self) -> bool:
        return any(v > 0.0 for v in self.torque_limit)

    @property
    def nonlinear(self) -> bool:
        """Conditions the exact linear hold cannot integrate: RK4 substeps instead."""
        return (self.gravity_model == "sine" or any(v > 0.0 for v in self.coulomb)
                or any(v != 0.0 for v in self.disturbance_amplitude))

    @property
    def active(self) -> bool:
        return self.noisy or self.filtered_acceleration or self.saturates or self.nonlinear

    def describe(self) -> str:
        """One line: what is on (for reports and tables)."""
        parts = []
        if self.noisy:
            parts.append(f"noise {self.angle_std:g} rad / {self.velocity_std:g} rad/s (seed {self.seed})")
        if self.filtered_acceleration:
            parts.append(f"acceleration filtered at {self.acceleration_cutoff:g} Hz")
        if self.saturates:
            parts.append(f"torque limit {list(self.torque_limit)} N m")
        if any(v > 0.0 for v in self.coulomb):
            parts.append(f"Coulomb friction {list(self.coulomb)} N m")
        if self.gravity_model == "sine":
            parts.append("gravity mgL sin(theta)")
        if any(v != 0.0 for v in self.disturbance_amplitude):
            parts.append(f"disturbance {list(self.disturbance_amplitude)} N m at {list(self.disturbance_frequency)} "
                         "rad/s")
        if self.nonlinear:
            parts.append(f"RK4, {self.substeps} substeps")
        return ", ".join(parts) or "ideal plant (the paper's)"

    def pack(self, plant: Plant) -> np.ndarray:
        c = np.zeros(SIZE)
        c[ACTIVE], c[NOISY], c[NONLINEAR] = self.active, self.noisy, self.nonlinear
        c[FILTERED], c[SATURATES] = self.filtered_acceleration, self.saturates
        c[DT] = plant.dt
        c[ANGLE_STD], c[VELOCITY_STD] = self.angle_std, self.velocity_std
        c[ALPHA] = 1.0 - math.exp(-2.0 * math.pi * self.acceleration_cutoff * plant.dt)
        c[SUBSTEPS] = self.substeps
        c[SINE] = self.gravity_model == "sine"
        mgl = plant.pendulum.mgl
        c[MGL] = mgl
        c[LIMIT:LIMIT + 2] = self.torque_limit
        c[COULOMB:COULOMB + 2] = self.coulomb
        c[AMPLITUDE:AMPLITUDE + 2] = self.disturbance_amplitude
        c[FREQUENCY:FREQUENCY + 2] = self.disturbance_frequency
        c[KC:KC + 4] = (plant.kmat - (mgl * np.eye(2) if self.gravity_model == "sine" else 0.0)).ravel()
        return c


@njit(cache=True)
def _accel(c, minv, dmat, t, q1, q2, w1, w2, ua):
    """The nonlinear plant's angular accelerations at time t and state (q, w) under the held torque ua."""
    out1 = ua[0] + c[AMPLITUDE] * math.sin(c[FREQUENCY] * t) - c[COULOMB] * np.sign(w1)
    out2 = ua[1] + c[AMPLITUDE + 1] * math.sin(c[FREQUENCY + 1] * t) - c[COULOMB + 1] * np.sign(w2)
    out1 -= dmat[0, 0] * w1 + dmat[0, 1] * w2 + c[KC] * q1 + c[KC + 1] * q2
    out2 -= dmat[1, 0] * w1 + dmat[1, 1] * w2 + c[KC + 2] * q1 + c[KC + 3] * q2
    if c[SINE] != 0.0:
        out1 -= c[MGL] * math.sin(q1)
        out2 -= c[MGL] * math.sin(q2)
    return minv[0] * out1, minv[1] * out2


@njit(cache=True)
def _rk4(c, minv, dmat, t0, x, ua, out):
    """`substeps` classical RK4 steps of the nonlinear plant over one period, the torque held."""
    n = int(c[SUBSTEPS])
    h = c[DT] / n
    q1, q2, w1, w2 = x[TH], x[TH + 1], x[DTH], x[DTH + 1]
    for s in range(n):
        t = t0 + s * h
        a1, a2 = _accel(c, minv, dmat, t, q1, q2, w1, w2, ua)
        b1, b2 = _accel(c, minv, dmat, t + 0.5 * h, q1 + 0.5 * h * w1, q2 + 0.5 * h * w2, w1 + 0.5 * h * a1,
                        w2 + 0.5 * h * a2, ua)
        v1, v2 = w1 + 0.5 * h * a1, w2 + 0.5 * h * a2
        c1, c2 = _accel(c, minv, dmat, t + 0.5 * h, q1 + 0.5 * h * v1, q2 + 0.5 * h * v2, w1 + 0.5 * h * b1,
                        w2 + 0.5 * h * b2, ua)
        z1, z2 = w1 + 0.5 * h * b1, w2 + 0.5 * h * b2
        e1, e2 = w1 + h * c1, w2 + h * c2
        d1, d2 = _accel(c, minv, dmat, t + h, q1 + h * z1, q2 + h * z2, e1, e2, ua)
        q1 += h / 6.0 * (w1 + 2.0 * v1 + 2.0 * z1 + e1)
        q2 += h / 6.0 * (w2 + 2.0 * v2 + 2.0 * z2 + e2)
        w1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        w2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    out[TH], out[TH + 1], out[DTH], out[DTH + 1] = q1, q2, w1, w2


@njit(cache=True)
def advance(k, x, y, u, c, key, ad, bd, minv, dmat, kmat, filt, xn, yn, acc, ua):
    """Sample k under the conditions c: the applied torque ua, the true state xn = x_{k+1}, the measurement
    yn = y_{k+1} and the acceleration acc of sample k (module docstring). x, y: the true and measured state of
    sample k; filt: the acceleration filter's state [started, a1, a2], updated in place. With every condition
    off this is plant.acceleration and plant.step, bit for bit, and yn = xn."""
    for i in range(2):
        ua[i] = u[i]
        if c[SATURATES] != 0.0 and c[LIMIT + i] > 0.0:
            ua[i] = min(max(u[i], -c[LIMIT + i]), c[LIMIT + i])
    if c[NONLINEAR] != 0.0:
        t = k * c[DT]
        acc[0], acc[1] = _accel(c, minv, dmat, t, x[TH], x[TH + 1], x[DTH], x[DTH + 1], ua)
        _rk4(c, minv, dmat, t, x, ua, xn)
    else:
        acceleration(minv, dmat, kmat, x, ua, acc)
        step(ad, bd, x, ua, xn)
    if c[NOISY] != 0.0:
        noise.measure(key, k + 1, xn, c[ANGLE_STD], c[VELOCITY_STD], yn)
    else:
        yn[:] = xn
    if c[FILTERED] != 0.0:
        for i in range(2):
            raw = (yn[DTH + i] - y[DTH + i]) / c[DT]
            if filt[0] == 0.0:
                filt[1 + i] = raw
            else:
                filt[1 + i] += c[ALPHA] * (raw - filt[1 + i])
            acc[i] = filt[1 + i]
        filt[0] = 1.0


@njit(cache=True)
def measure_start(x0, c, key, y0):
    """The measurement of sample 0."""
    if c[NOISY] != 0.0:
        noise.measure(key, 0, x0, c[ANGLE_STD], c[VELOCITY_STD], y0)
    else:
        y0[:] = x0


@dataclass
class Sample:
    """What the plant has after sample k: the true state x_{k+1} (integrate on from it), the measured y_{k+1}
    (publish it on joint_states), the acceleration of sample k (joint_accelerations) and the applied torque of
    sample k (the effort joint_states k+1 carries)."""

    state: np.ndarray
    measured: np.ndarray
    acceleration: np.ndarray
    applied: np.ndarray


class PlantConditions:
    """The plant node's side of the conditions: start(x0) gives y_0, step(k, x_k, u_k) one Sample per period."""

    def __init__(self, conditions: Conditions, plant: Plant):
        self.conditions = conditions
        self.plant = plant
        self.c = conditions.pack(plant)
        self.key = noise.key_of(conditions.seed)
        self.filt = np.zeros(3)
        self.y = np.zeros(4)

    def start(self, x0: np.ndarray) -> np.ndarray:
        """The measured state of sample 0 (and the kernels compiled before it)."""
        self.filt[:] = 0.0
        x0 = np.asarray(x0, dtype=float)
        measure_start(x0, self.c, self.key, self.y)
        scratch = PlantConditions(self.conditions, self.plant)
        scratch.y[:] = self.y
        scratch.step(0, x0, np.zeros(2))  # compile (or load) advance now, not at sample 0
        return self.y.copy()

    def step(self, k: int, x: np.ndarray, u: np.ndarray) -> Sample:
        """Sample k from the true state x_k and the commanded torque u_k (float arrays); new arrays each call, so
        the caller may keep them."""
        p = self.plant
        out = Sample(np.empty(4), np.empty(4), np.empty(2), np.empty(2))
        advance(k, x, self.y, u, self.c, self.key, p.ad, p.bd, p.minv, p.dmat, p.kmat, self.filt, out.state,
                out.measured, out.acceleration, out.applied)
        self.y = out.measured  # never written again: the next sample gets new arrays
        return out
