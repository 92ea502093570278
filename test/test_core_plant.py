"""Plant (27)-(29) under the zero-order hold (notes 14), held against the analytic modal solution."""

import math

import numpy as np
import pytest

from adaptive_pendulum.core.model.pendulum import Pendulum
from adaptive_pendulum.core.model.plant import Plant, discretize

TABLE_I = Pendulum()


def modal_free_response(p: Pendulum, x0, t):
    """u = 0, I1 = I2 = I: (27) splits into s = th1 + th2 and a = th1 - th2 (derived by hand, not from the code).

    Summing the rows of (27)-(29): I s'' + mgL s = 0 (the coupling terms cancel), an undamped oscillator.
    Subtracting them: I a'' + 2bL^2 a' + (mgL + 2kL^2) a = 0, a damped oscillator.
    """
    i = p.inertia[0]
    assert p.inertia[1] == i
    m, g, length, b, k = p.mass, p.gravity, p.length, p.damping, p.stiffness
    mgl = m * g * length

    def oscillator(q0, dq0, wn2, two_zeta_wn):
        sigma = 0.5 * two_zeta_wn
        wd = math.sqrt(wn2 - sigma * sigma)  # underdamped for Table I
        e = np.exp(-sigma * t)
        c, s = np.cos(wd * t), np.sin(wd * t)
        c1, c2 = q0, (dq0 + sigma * q0) / wd
        q = e * (c1 * c + c2 * s)
        dq = e * ((c2 * wd - sigma * c1) * c - (c1 * wd + sigma * c2) * s)
        return q, dq

    th1, th2, dth1, dth2 = x0
    s, ds = oscillator(th1 + th2, dth1 + dth2, mgl / i, 0.0)
    a, da = oscillator(th1 - th2, dth1 - dth2, (mgl + 2 * k * length**2) / i, 2 * b * length**2 / i)
    return np.column_stack([(s + a) / 2, (s - a) / 2, (ds + da) / 2, (ds - da) / 2])


def simulate_free(plant: Plant, x0, n):
    xs = np.empty((n + 1, 4))
    xs[0] = x0
    u = np.zeros(2)
    for j in range(n):
        xs[j + 1] = plant.step(xs[j], u)
    return xs


@pytest.mark.parametrize("integrator", ["exact", "rk4"])
@pytest.mark.parametrize("pendulum", [TABLE_I, Pendulum(inertia=(2.0, 2.0), damping=0.3, stiffness=4.0, length=0.7)])
def test_free_response_matches_modal_solution(integrator, pendulum):
    dt, n = 1e-3, 5000  # 5 s
    x0 = np.array([0.4, -0.1, 0.2, 0.9])
    xs = simulate_free(Plant(pendulum, dt, integrator), x0, n)
    ref = modal_free_response(pendulum, x0, np.arange(n + 1) * dt)
    assert np.max(np.abs(xs - ref)) < 1e-10
    # the response is not trivially small: both modes are visibly present
    assert np.ptp(xs[:, 0] + xs[:, 1]) > 0.5 and np.ptp(xs[:, 0] - xs[:, 1]) > 0.2


def test_modal_solution_is_not_trivially_matched():
    """Guard the reference: a wrong stiffness (mgL/2, a common compound-pendulum slip) is far off."""
    dt, n = 1e-3, 3000
    x0 = np.array([0.4, -0.1, 0.2, 0.9])
    xs = simulate_free(Plant(TABLE_I, dt), x0, n)
    wrong = Pendulum(gravity=TABLE_I.gravity / 2)
    ref = modal_free_response(wrong, x0, np.arange(n + 1) * dt)
    assert np.max(np.abs(xs - ref)) > 0.1


@pytest.mark.parametrize("dt", [1e-5, 1e-4, 1e-3, 1e-2])
def test_exact_and_rk4_agree_on_one_sample(dt):
    x = np.array([0.3, -0.7, 1.1, -0.4])
    u = np.array([2.0, -3.0])
    a = Plant(TABLE_I, dt, "exact").step(x, u)
    b = Plant(TABLE_I, dt, "rk4").step(x, u)
    assert np.max(np.abs(a - b)) < 1e-12
    assert np.max(np.abs(a - x)) > 1e-7  # the sample actually moved the state


def test_held_input_is_zero_order_hold():
    """With a constant torque the exact sample equals the forced response of the continuous system over dt."""
    from scipy.integrate import solve_ivp

    p, dt = TABLE_I, 0.05
    m, dmat, kmat = p.M, p.D, p.K
    x0 = np.array([0.2, 0.1, -0.3, 0.5])
    u = np.array([1.5, -0.5])

    def f(_t, x):
        return np.concatenate([x[2:], np.linalg.solve(m, u - dmat @ x[2:] - kmat @ x[:2])])

    ref = solve_ivp(f, (0, dt), x0, rtol=1e-12, atol=1e-14).y[:, -1]
    assert np.max(np.abs(Plant(p, dt).step(x0, u) - ref)) < 1e-10


def test_acceleration_is_27():
    p = Pendulum(inertia=(1.2, 1.7), damping=0.6, stiffness=2.5)
    x = np.array([0.3, -0.2, 0.8, -1.1])
    u = np.array([0.7, 1.9])
    b, k, mgl = 0.6, 2.5, 9.81
    f1 = u[0] - b * (x[2] - x[3]) - (mgl + k) * x[0] + k * x[1]
    f2 = u[1] - b * (x[3] - x[2]) - (mgl + k) * x[1] + k * x[0]
    assert np.allclose(Plant(p, 1e-4).acceleration(x, u), [f1 / 1.2, f2 / 1.7], rtol=0, atol=1e-14)


def test_unknown_integrator_named():
    with pytest.raises(ValueError, match="euler"):
        discretize(TABLE_I, 1e-4, "euler")
