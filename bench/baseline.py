"""What a user would write by hand for one law (NN + GAS, compact vector (44)), to compare the core against.

Two baselines, both from the paper's equations and Table I/II numbers only (no project code):
- `numpy_loop`: the sampled closed loop of the core, one Python/NumPy step per sample: u_PD (8), the
  (44) Euler step with W_d (42), u_NN (7), and the ZOH plant x+ = Ad x + Bd u (expm of the augmented matrix).
  It computes the very same numbers as the core, so its estimates must agree to rounding.
- `solve_ivp`: the continuous closed loop (plant (27) + continuous (44), no sampling) with scipy's RK45;
  it solves a slightly different problem (no ZOH), so its estimates agree to O(dt) only.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

L, MASS, G = 1.0, 1.0, 9.81
INERTIA = np.array([1.33, 1.33])
B_TRUE, K_TRUE = 1.0, 1.0
MGL = MASS * G * L
KP, KD, PSI = 25.0, 10.0, 1.0
GAMMA = np.array([2.0, 2.0, 4.0, 20.0])
PI0 = np.array([1.0, 1.0, 0.8, 0.8])


def desired(t):
    """(47)/(48) and their derivatives: (q_d, dq_d, ddq_d), each shaped (2, ...)."""
    s4, c4, s8, c8 = np.sin(4 * t), np.cos(4 * t), np.sin(8 * t), np.cos(8 * t)
    q = np.array([2 * s4 - s8, 1 + c4 - c8])
    dq = np.array([8 * c4 - 8 * c8, -4 * s4 + 8 * s8])
    ddq = np.array([-32 * s4 + 64 * s8, -16 * c4 + 64 * c8])
    return q, dq, ddq


def plant_matrices():
    m = np.diag(INERTIA)
    d = B_TRUE * L**2 * np.array([[1.0, -1.0], [-1.0, 1.0]])
    k = np.array([[MGL + K_TRUE * L**2, -K_TRUE * L**2], [-K_TRUE * L**2, MGL + K_TRUE * L**2]])
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-minv @ k, -minv @ d]])
    b = np.vstack([np.zeros((2, 2)), minv])
    return a, b


def regressor(q, dq, ddq):
    """(42) W at (q, dq, ddq)."""
    l2 = L * L
    return np.array([[ddq[0], 0.0, l2 * (dq[0] - dq[1]), l2 * (q[0] - q[1])],
                     [0.0, ddq[1], l2 * (dq[1] - dq[0]), l2 * (q[1] - q[0])]])


def numpy_loop(duration: float = 12.0, dt: float = 1e-4):
    """Sampled closed loop; returns (t, state (N,4), estimates (N,4)) with the estimates in force at each output."""
    a, b = plant_matrices()
    aug = np.zeros((6, 6))
    aug[:4, :4], aug[:4, 4:] = a, b
    e = expm(aug * dt)
    ad, bd = e[:4, :4], e[:4, 4:]
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    qd, dqd, ddqd = desired(t)
    x = np.array([qd[0, 0], qd[1, 0], 0.0, 0.0])
    pi = PI0.copy()
    xs, pis = np.empty((n, 4)), np.empty((n, 4))
    for k in range(n):
        err, derr = qd[:, k] - x[:2], dqd[:, k] - x[2:]
        u_pd = KP * err + KD * derr
        w = regressor(qd[:, k], dqd[:, k], ddqd[:, k])
        pi = pi + dt * GAMMA * (w.T @ ((derr + PSI * err) / INERTIA))
        u = u_pd + w @ pi + MGL * qd[:, k]
        xs[k], pis[k] = x, pi
        x = ad @ x + bd @ u
    return t, xs, pis


def solve_ivp_loop(duration: float = 12.0, dt: float = 1e-4, rtol: float = 1e-8, atol: float = 1e-10):
    """Continuous closed loop z = [q, dq, Pi-hat] with RK45; output on the sample grid."""
    a, b = plant_matrices()

    def f(t, z):
        x, pi = z[:4], z[4:]
        q, dq, ddq = desired(t)
        err, derr = q - x[:2], dq - x[2:]
        w = regressor(q, dq, ddq)
        u = KP * err + KD * derr + w @ pi + MGL * q
        return np.concatenate([a @ x + b @ u, GAMMA * (w.T @ ((derr + PSI * err) / INERTIA))])

    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    q0 = desired(0.0)[0]
    sol = solve_ivp(f, (0.0, t[-1]), np.concatenate([q0, [0.0, 0.0], PI0]), method="RK45", t_eval=t, rtol=rtol,
                    atol=atol)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return t, sol.y[:4].T, sol.y[4:].T, sol.nfev
