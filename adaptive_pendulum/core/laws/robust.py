"""Robust modifications of the four adaptation laws (issue 24; doc/robustness.md, doc/paper-notes.md#20).

Every law of Section V updates its estimates est (Pi-hat of (40), or the weights w of (32)) by
    d(est)/dt = Gamma g,
g = W^T M^-1 E_f for (41) (W of the measured signals, M-hat), (44) (W_d), g_i = (1/I_i) E_f,i x_i for (45), and the
per-sample step Delta w = eta delta x of (46) (Gamma = eta / dt, g = delta x, delta = Kd E' + Kp E (34)). The pure
laws let est wander without bound under a bounded disturbance when W is not persistently exciting (Ioannou &
Kokotovic 1983; Anderson 1985, "bursting"). The modifications, each applied to all four laws in the same kernels
(kernels/robust.py), with e = |E_f| of (43) (the law's psi) as the size of the training error:

- `sigma`, the fixed sigma-modification (leakage; Ioannou & Kokotovic, *Adaptive Systems with Reduced Models*,
  1983; Ioannou & Sun, *Robust Adaptive Control*, 1996, Sec. 8.5.2, with the a-priori estimate est0):
      d(est)/dt = Gamma g - sigma (est - est0),  est0 = the initial estimates (`initial_estimates`);
  sigma is a rate in 1/s that does not scale with Gamma (Ioannou & Sun write sigma Gamma est), so one sigma means
  the same for every law: (46)'s Gamma = eta / dt is 10^3-10^4 times the GAS gains (doc/paper-notes.md#8), and
  the Gamma-scaled leakage would be that much faster there;
- `e_mod`, the e-modification (Narendra & Annaswamy, IEEE TAC 32(2), 1987), likewise not scaled by Gamma:
      d(est)/dt = Gamma g - nu |E_f| (est - est0);
- `projection` (Ioannou & Sun Sec. 4.4.1, 8.5.3): est kept in the box [lower, upper] given on [I1, I2, b, k]
  (`robust.lower`, `robust.upper`) and mapped to each weight by (37); for a diagonal Gamma and a box the
  projected law is the unconstrained step clipped component by component;
- `dead_zone`, the continuous dead zone (Peterson & Narendra, IEEE TAC 27(6), 1982; Ioannou & Sun Sec. 8.5.4):
      d(est)/dt = Gamma g max(0, 1 - d0 / |E_f|),
  no adaptation while the training error is inside the zone d0 (`robust.dead_zone`, rad/s).

Discrete form (the kernels' Euler step of dt, or (46)'s own per-sample step, with the leakage's Euler step of
dt): the leakage is taken at the estimates of the start of the sample, the projection after the step. Craig's I-hat
keeps its lower bound `craig.inertia_min` (doc/paper-notes.md#11) under every modification.

What (20) says under each (V = X^T P X + Phi^T Gamma^-1 Phi, Phi = Pi - est; the GAS laws (44), (45)):
none and projection (with the true Pi inside the box): V' <= -X^T Q X (26), V does not rise; sigma and e_mod:
V' = -X^T Q X + 2 l Phi^T Gamma^-1 (est - est0) <= -X^T Q X - l |Phi|_G^2 + l |Pi - est0|_G^2 with l = sigma or
nu |E_f| and |v|_G^2 = v^T Gamma^-1 v, so V may rise, but only while X^T Q X + l |Phi|_G^2 < l |Pi - est0|_G^2:
ultimately bounded, not monotone; dead_zone: inside the zone the error term is not cancelled, (26) does not hold
and V of (20) is not a Lyapunov function of the run (the monitor says so).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BadInput
from ..model.pendulum import compact_to_weights
from ..params.table import MODIFICATIONS

NONE, SIGMA, E_MOD, PROJECTION, DEAD_ZONE = range(len(MODIFICATIONS))
PARAMETERS = ("robust.modification", "robust.sigma", "robust.nu", "robust.lower", "robust.upper", "robust.dead_zone")


@dataclass(frozen=True)
class Robust:
    """One modification and its gains (the feedforward controller's robust.* parameters)."""

    modification: str = "none"
    sigma: float = 0.05
    nu: float = 2.0
    lower: tuple[float, ...] = (0.05, 0.05, 0.0, 0.0)
    upper: tuple[float, ...] = (10.0, 10.0, 10.0, 10.0)
    dead_zone: float = 0.02

    def __post_init__(self):
        if self.modification not in MODIFICATIONS:
            raise BadInput(f"robust.modification {self.modification!r} is not one of {', '.join(MODIFICATIONS)}")

    @classmethod
    def of(cls, values: dict) -> "Robust":
        """From a feedforward_controller's values (a bag of an older run has none: the paper's law)."""
        d = cls()
        return cls(modification=values.get("robust.modification", d.modification),
                   sigma=float(values.get("robust.sigma", d.sigma)), nu=float(values.get("robust.nu", d.nu)),
                   lower=tuple(values.get("robust.lower", d.lower)), upper=tuple(values.get("robust.upper", d.upper)),
                   dead_zone=float(values.get("robust.dead_zone", d.dead_zone)))

    def as_values(self) -> dict:
        """The robust.* parameter values (what a segment records)."""
        return {"robust.modification": self.modification, "robust.sigma": self.sigma, "robust.nu": self.nu,
                "robust.lower": list(self.lower), "robust.upper": list(self.upper), "robust.dead_zone": self.dead_zone}

    @property
    def mod_id(self) -> int:
        return MODIFICATIONS.index(self.modification)

    def check(self) -> str | None:
        """A one-line reason when the bounds cross (each value alone is checked by the parameter table)."""
        for i, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if lo > hi:
                return f"robust.lower[{i}] = {lo:g} is above robust.upper[{i}] = {hi:g}"
        return None

    def bounds(self, n: int, length: float, mgl: float) -> tuple[np.ndarray, np.ndarray]:
        """The box in the law's layout: [I1, I2, b, k] itself (n = 4), or each weight's range through (37) (n = 8;
        the weights -bL^2, -kL^2 reverse the bounds)."""
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if n == 4:
            return lo, hi
        a, b = compact_to_weights(lo, length, mgl), compact_to_weights(hi, length, mgl)
        return np.minimum(a, b), np.maximum(a, b)

    def text(self) -> str:
        return {"none": "none (the paper's)", "sigma": f"sigma {self.sigma:g}", "e_mod": f"e_mod nu {self.nu:g}",
                "projection": f"projection {list(self.lower)}..{list(self.upper)}",
                "dead_zone": f"dead_zone {self.dead_zone:g} rad/s"}[self.modification]
