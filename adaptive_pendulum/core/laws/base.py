"""The one interface every learning law has: estimates, gains, regressor, adapt, control, and the (37) mapping."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..errors import BadInput
from ..model.pendulum import COMPACT_LABELS, WEIGHT_LABELS, Pendulum, compact_to_weights, weights_to_compact
from ..model.signals import DDTH_D, DTH_D, TH_D
from ..params.table import BY_NAME
from . import context
from .kernels import adapt, control
from .robust import Robust

#: Initial estimates of Section V (doc/paper-notes.md#7): I1 = I2 = 1 kg m^2, b = k = 0.8.
PAPER_INITIAL_ESTIMATES = (1.0, 1.0, 0.8, 0.8)
#: PD gains (#8): omega_n = 5 rad/s, critically damped.
PAPER_KP = (25.0, 25.0)
PAPER_KD = (10.0, 10.0)
PAPER_PSI = (1.0, 1.0)
SETTINGS = ("gains", "kp", "kd", "psi", "lump_inertia", "inertia_min", "robust")


def table_default(parameter: str) -> tuple[float, ...]:
    """A law's default gains: its gain parameter's default in the parameter table (their one home)."""
    return tuple(float(v) for v in BY_NAME[parameter].default)


class LearningLaw:
    """One learning law; subclasses set the class attributes, their kernels live in kernels/<name>.py.

    estimates    the adapted vector (Pi-hat, 4, or the weights w, 8), updated in place by adapt()
    gains        the adaptation gains (Gamma diagonal or eta per input), the ROS parameter `<name>.<gain_name>`
    adapt_first  True: adapt with sample k's training signal, then form sample k's output (the neural laws,
                 doc/paper-notes.md#13); False: output first, adapt once the plant's acceleration is known (Craig).
    """

    name: ClassVar[str]
    law_id: ClassVar[int]
    labels: ClassVar[tuple[str, ...]]
    gain_name: ClassVar[str]
    default_gains: ClassVar[tuple[float, ...]]
    adapt_first: ClassVar[bool] = True
    needs_acceleration: ClassVar[bool] = False

    def __init__(self, pendulum: Pendulum, dt: float, *, gains=None, kp=PAPER_KP, kd=PAPER_KD, psi=PAPER_PSI,
                 initial_estimates=PAPER_INITIAL_ESTIMATES, lump_inertia: bool = False, inertia_min: float = 0.05,
                 robust: Robust | None = None):
        self.pendulum = pendulum
        self.dt = float(dt)
        self.initial_compact = np.asarray(initial_estimates, dtype=float).copy()  # est0 of the leakage (robust.py)
        self.configure(gains=self.default_gains if gains is None else gains, kp=kp, kd=kd, psi=psi,
                       lump_inertia=bool(lump_inertia), inertia_min=float(inertia_min), robust=robust or Robust())
        self.estimates = np.zeros(len(self.labels))
        self.set_compact(initial_estimates)

    @property
    def gain_parameter(self) -> str:
        """The ROS parameter holding this law's gains, e.g. gas_compact.gamma."""
        return f"{self.name}.{self.gain_name}"

    def configure(self, **settings) -> None:
        """Change gains or settings (gains, kp, kd, psi, lump_inertia, inertia_min, robust) between samples."""
        for key, value in settings.items():
            if key not in SETTINGS:
                raise BadInput(f"{self.name} has no setting {key!r}")
            if key in ("gains", "kp", "kd", "psi"):
                value = np.array(value, dtype=float)
            setattr(self, key, value)
        if self.gains.shape != (len(self.default_gains),):
            raise BadInput(f"{self.gain_parameter} needs {len(self.default_gains)} values, got {self.gains.size}")
        self._context = None

    def context(self) -> np.ndarray:
        """The packed context array the kernels read (context.py), rebuilt after configure()."""
        if self._context is None:
            minv = np.ones(2) if self.lump_inertia else 1.0 / np.asarray(self.pendulum.inertia, dtype=float)
            self._context = context.pack(self.kp, self.kd, self.psi, self.pendulum.length, self.pendulum.mgl, minv,
                                         self.inertia_min, self.gains, self._robust_context())
        return self._context

    def _robust_context(self):
        """The modification in the law's layout (robust.py): est0 = the initial estimates, the box through (37)."""
        r = self.robust
        if r.modification == "none":
            return None
        n, p = len(self.labels), self.pendulum
        prior = self.initial_compact if n == 4 else compact_to_weights(self.initial_compact, p.length, p.mgl)
        lower, upper = r.bounds(n, p.length, p.mgl)
        return r.mod_id, r.sigma, r.nu, r.dead_zone, prior, lower, upper

    # --- one sample --------------------------------------------------------------------------------------
    def adapt(self, d: np.ndarray, x: np.ndarray, acc: np.ndarray | None = None) -> None:
        """Adapt the estimates with one sample's training signal (one Euler step of dt)."""
        acc = np.zeros(2) if acc is None else np.asarray(acc, dtype=float)
        adapt(self.law_id, self.estimates, self.context(), np.asarray(d, dtype=float), np.asarray(x, dtype=float), acc,
              self.dt)

    def control(self, d: np.ndarray, x: np.ndarray) -> np.ndarray:
        """This law's torque contribution for one sample; the PD node adds u_PD of (8) beside it."""
        out = np.empty(2)
        control(self.law_id, self.estimates, self.context(), np.asarray(d, dtype=float), np.asarray(x, dtype=float),
                out)
        return out

    def regressor(self, d: np.ndarray, x: np.ndarray, acc: np.ndarray | None = None) -> np.ndarray:
        """The regressor of this law's error equation: W (42), W_d (42) of the desired signals, or W_d (38)."""
        raise NotImplementedError

    # --- (37) mapping ------------------------------------------------------------------------------------
    def compact(self) -> np.ndarray:
        """Pi-hat = [I1, I2, b, k] of the current estimates."""
        if len(self.labels) == 4:
            return self.estimates.copy()
        return weights_to_compact(self.estimates, self.pendulum.length, self.pendulum.mgl)

    def set_compact(self, pi) -> None:
        pi = np.asarray(pi, dtype=float)
        if len(self.labels) == 4:
            self.estimates[:] = pi
        else:
            self.estimates[:] = compact_to_weights(pi, self.pendulum.length, self.pendulum.mgl)

    def take_over(self, other: "LearningLaw") -> None:
        """Carry another law's estimates over: weights directly between 8-weight laws, else through (37)."""
        if len(other.labels) == len(self.labels) == 8:
            self.estimates[:] = other.estimates
        else:
            self.set_compact(other.compact())

    def true_estimates(self) -> np.ndarray:
        """What the estimates converge to: Pi (40) or the true weights (37)."""
        return self.pendulum.compact() if len(self.labels) == 4 else self.pendulum.weights()


def compact_regressor(length: float, q, dq, ddq) -> np.ndarray:
    """(42) W (2 x 4) at (q, dq, ddq): measured signals for Craig, desired ones (W_d) for (44)."""
    l2 = length**2
    return np.array([
        [ddq[0], 0.0, l2 * (dq[0] - dq[1]), l2 * (q[0] - q[1])],
        [0.0, ddq[1], l2 * (dq[1] - dq[0]), l2 * (q[1] - q[0])],
    ])


class CompactLaw(LearningLaw):
    labels = COMPACT_LABELS


class NetworkLaw(LearningLaw):
    labels = WEIGHT_LABELS
    default_gains = (1.0,) * 8

    def regressor(self, d, x, acc=None):
        """(38) W_d (2 x 8), block-diagonal: row i holds x_i^T in neuron i's four columns (doc/paper-notes.md#4)."""
        d = np.asarray(d, dtype=float)
        w = np.zeros((2, 8))
        x1 = d[DTH_D] - d[DTH_D + 1]
        w[0, 0:4] = (d[DDTH_D], x1, d[TH_D], d[TH_D + 1])
        w[1, 4:8] = (d[DDTH_D + 1], x1, d[TH_D], d[TH_D + 1])
        return w
