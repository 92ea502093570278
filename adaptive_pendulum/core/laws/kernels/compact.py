"""Kernels of the compact parameterisation Pi = [I1, I2, b, k] (40), shared by Craig's law (41) and GAS (44)."""

from __future__ import annotations

from numba import njit

from ..context import GAINS, LENGTH, MGL


@njit(cache=True)
def model_torque(est, c, q1, q2, dq1, dq2, ddq1, ddq2, out):
    """M-hat ddq + D-hat dq + K-hat q with (28)/(29) from b-hat, k-hat and the known m g L."""
    l2 = c[LENGTH] * c[LENGTH]
    bh = est[2] * l2
    kh = est[3] * l2
    mgl = c[MGL]
    out[0] = est[0] * ddq1 + bh * (dq1 - dq2) + (mgl + kh) * q1 - kh * q2
    out[1] = est[1] * ddq2 + bh * (dq2 - dq1) + (mgl + kh) * q2 - kh * q1


@njit(cache=True)
def gradient_step(est, c, dt, q1, q2, dq1, dq2, ddq1, ddq2, s1, s2):
    """Euler step of dPi/dt = Gamma W^T s, W of (42) at (q, dq, ddq), s = M^-1 E_f (41)/(44)."""
    l2 = c[LENGTH] * c[LENGTH]
    ds = s1 - s2
    est[0] += dt * c[GAINS] * ddq1 * s1
    est[1] += dt * c[GAINS + 1] * ddq2 * s2
    est[2] += dt * c[GAINS + 2] * l2 * (dq1 - dq2) * ds
    est[3] += dt * c[GAINS + 3] * l2 * (q1 - q2) * ds
