"""Coupled compound double pendulum (27)-(29) with Table I parameters, and its true parameter vectors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Names of the compact parameter vector (40): Pi = [I1, I2, b, k].
COMPACT_LABELS = ("I1", "I2", "b", "k")
#: Names of the eight connection weights (32), neuron 1 then neuron 2: w_ji is input j of neuron i.
WEIGHT_LABELS = ("w11", "w21", "w31", "w41", "w12", "w22", "w32", "w42")


@dataclass(frozen=True)
class Pendulum:
    """Table I: L = 1 m, m = 1 kg, I1 = I2 = 1.33 kg m^2, b = 1, k = 1; g = 9.81 m/s^2 (doc/paper-notes.md#7)."""

    length: float = 1.0
    mass: float = 1.0
    inertia: tuple[float, float] = (1.33, 1.33)
    damping: float = 1.0
    stiffness: float = 1.0
    gravity: float = 9.81

    @property
    def mgl(self) -> float:
        """The known gravity stiffness m g L in (29)."""
        return self.mass * self.gravity * self.length

    @property
    def M(self) -> np.ndarray:
        """(27) inertia matrix diag(I1, I2)."""
        return np.diag(np.asarray(self.inertia, dtype=float))

    @property
    def D(self) -> np.ndarray:
        """(28) damping matrix, b L^2 coupling."""
        return damping_matrix(self.damping, self.length)

    @property
    def K(self) -> np.ndarray:
        """(29) stiffness matrix, mgL on the diagonal plus k L^2 coupling."""
        return stiffness_matrix(self.stiffness, self.length, self.mgl)

    def compact(self) -> np.ndarray:
        """(40) true compact parameter vector Pi = [I1, I2, b, k]."""
        return np.array([self.inertia[0], self.inertia[1], self.damping, self.stiffness], dtype=float)

    def weights(self) -> np.ndarray:
        """(37) true connection weights of the 8-weight network."""
        return compact_to_weights(self.compact(), self.length, self.mgl)


def damping_matrix(b: float, length: float) -> np.ndarray:
    """(28) D = b L^2 [[1, -1], [-1, 1]]."""
    c = b * length**2
    return np.array([[c, -c], [-c, c]])


def stiffness_matrix(k: float, length: float, mgl: float) -> np.ndarray:
    """(29) K = [[mgL + kL^2, -kL^2], [-kL^2, mgL + kL^2]]."""
    c = k * length**2
    return np.array([[mgl + c, -c], [-c, mgl + c]])


def compact_to_weights(pi: np.ndarray, length: float, mgl: float) -> np.ndarray:
    """(37) Pi = [I1, I2, b, k] -> w = [I1, bL^2, mgL+kL^2, -kL^2, I2, -bL^2, -kL^2, mgL+kL^2]."""
    i1, i2, b, k = (float(v) for v in pi)
    bl, kl = b * length**2, k * length**2
    return np.array([i1, bl, mgl + kl, -kl, i2, -bl, -kl, mgl + kl])


def weights_to_compact(w: np.ndarray, length: float, mgl: float) -> np.ndarray:
    """(37) inverted in the least-squares sense: b and k average their two and four weights.

    Exact inverse of compact_to_weights; for weights off the (37) manifold it is the closest Pi.
    """
    w = np.asarray(w, dtype=float)
    l2 = length**2
    b = (w[1] - w[5]) / (2.0 * l2)
    k = ((w[2] - mgl) - w[3] - w[6] + (w[7] - mgl)) / (4.0 * l2)
    return np.array([w[0], w[4], b, k])


def weight_mappings(w: np.ndarray, length: float, mgl: float) -> dict[str, np.ndarray]:
    """Each physical parameter read from each weight that carries it (doc/paper-notes.md#metrics), on a (..., 8)
    array."""
    w = np.asarray(w, dtype=float)
    l2 = length**2
    return {
        "I1": w[..., 0],
        "I2": w[..., 4],
        "b": w[..., 1] / l2,
        "b(-w22)": -w[..., 5] / l2,
        "k": (w[..., 2] - mgl) / l2,
        "k(-w41)": -w[..., 3] / l2,
        "k(-w32)": -w[..., 6] / l2,
        "k(w42-mgL)": (w[..., 7] - mgl) / l2,
    }
