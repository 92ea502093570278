"""Each learning law's one-sample update and output, written out by hand from the paper with plain numpy."""

import numpy as np
import pytest

from adaptive_pendulum.core.laws import LAWS, Craig, Delta, GasCompact, GasNeural, law_class
from adaptive_pendulum.core.model.pendulum import Pendulum, compact_to_weights

# An arbitrary, deliberately asymmetric setting: L != 1, I1 != I2, gains unlike the defaults.
P = Pendulum(length=0.9, mass=1.2, inertia=(1.4, 1.1), damping=0.7, stiffness=1.3)
L2, MGL = 0.81, 1.2 * 9.81 * 0.9
DT = 1e-3
KP, KD, PSI = np.array([20.0, 30.0]), np.array([8.0, 11.0]), np.array([1.5, 0.7])
PI_HAT = np.array([1.05, 0.95, 0.6, 1.7])
D = np.array([0.31, -0.42, 1.3, 0.25, -2.2, 3.1])  # th1d th2d dth1d dth2d ddth1d ddth2d
X = np.array([0.27, -0.36, 1.1, 0.45])  # th1 th2 dth1 dth2
ACC = np.array([-1.7, 2.6])  # measured ddth (Craig)
E = D[0:2] - X[0:2]
DE = D[2:4] - X[2:4]
EF = DE + PSI * E  # (43)
U_PD = KP * E + KD * DE  # (8), also delta (34)


def make(cls, gains, estimates=PI_HAT, **kw):
    return cls(P, DT, gains=gains, kp=KP, kd=KD, psi=PSI, initial_estimates=estimates, **kw)


def model_matrices(pi):
    i1, i2, b, k = pi
    m = np.diag([i1, i2])
    dm = b * L2 * np.array([[1.0, -1.0], [-1.0, 1.0]])
    km = np.array([[MGL + k * L2, -k * L2], [-k * L2, MGL + k * L2]])
    return m, dm, km


def w42(q, dq, ddq):
    """(42) written out."""
    return np.array([[ddq[0], 0.0, L2 * (dq[0] - dq[1]), L2 * (q[0] - q[1])],
                     [0.0, ddq[1], L2 * (dq[1] - dq[0]), L2 * (q[1] - q[0])]])


def inputs(d):
    """x_i = [ddth_id, dth1d - dth2d, th1d, th2d] of (31) (notes 2, 3)."""
    return [np.array([d[4], d[2] - d[3], d[0], d[1]]), np.array([d[5], d[2] - d[3], d[0], d[1]])]


# --- Craig (2), (41)-(43) -------------------------------------------------------------------------------------
def test_craig_control_is_2_less_u_pd():
    gam = [1.5, 0.5, 3.0, 12.0]
    law = make(Craig, gam)
    mh, dh, kh = model_matrices(PI_HAT)
    u2 = mh @ D[4:6] + dh @ X[2:4] + kh @ X[0:2] + mh @ (KD * DE + KP * E)  # (2), actual th and dth
    assert np.allclose(law.control(D, X), u2 - U_PD, rtol=0, atol=1e-13)
    assert np.array_equal(law.estimates, PI_HAT)  # control() does not adapt


def test_craig_adapt_is_41():
    gam = np.array([1.5, 0.5, 3.0, 12.0])
    law = make(Craig, gam)
    mh = np.diag(PI_HAT[0:2])
    rate = np.diag(gam) @ w42(X[0:2], X[2:4], ACC).T @ np.linalg.inv(mh) @ EF  # (41) with measured signals
    law.adapt(D, X, ACC)
    assert np.allclose(law.estimates, PI_HAT + DT * rate, rtol=0, atol=1e-14)
    assert np.all(np.abs(rate) > 1e-2)  # every component took part


def test_craig_uses_the_measured_acceleration_and_state_not_the_desired():
    law_a, law_b = make(Craig, [1, 1, 2, 15]), make(Craig, [1, 1, 2, 15])
    law_a.adapt(D, X, ACC)
    law_b.adapt(D, X, ACC + 1.0)
    assert abs(law_a.estimates[0] - law_b.estimates[0]) > 1e-4


def test_craig_clamps_inertia_at_inertia_min():
    # th1dd * s1 < 0 and th2dd * s2 < 0 here: both inertia estimates are pushed down
    assert ACC[0] * EF[0] < 0 and ACC[1] * EF[1] < 0
    start = [0.06, 0.06, 0.8, 0.8]
    g1 = 0.03 / (DT * abs(ACC[0] * EF[0]) / 0.06)  # by hand: takes I1-hat from 0.06 to 0.03
    gains = [g1, 1e4, 2.0, 15.0]  # I2-hat goes far negative
    law = make(Craig, gains, estimates=start, inertia_min=0.05)
    law.adapt(D, X, ACC)
    assert law.estimates[0] == 0.05 and law.estimates[1] == 0.05
    loose = make(Craig, gains, estimates=start, inertia_min=0.01)
    loose.adapt(D, X, ACC)
    assert loose.estimates[0] == pytest.approx(0.03, abs=1e-12) and loose.estimates[1] == 0.01


def test_craig_regressor_is_42_of_measured_signals():
    assert np.allclose(make(Craig, [1, 1, 2, 15]).regressor(D, X, ACC), w42(X[0:2], X[2:4], ACC))


# --- GAS with the compact vector (44), output (7) -------------------------------------------------------------
def test_gas_compact_control_is_7():
    law = make(GasCompact, [2, 2, 4, 20])
    mh, dh, kh = model_matrices(PI_HAT)
    assert np.allclose(law.control(D, X), mh @ D[4:6] + dh @ D[2:4] + kh @ D[0:2], rtol=0, atol=1e-13)
    # (7) is W_d Pi-hat plus the known gravity part mgL th_d
    assert np.allclose(law.control(D, X), law.regressor(D, X) @ PI_HAT + MGL * D[0:2], rtol=0, atol=1e-13)


@pytest.mark.parametrize("lump", [False, True])
def test_gas_compact_adapt_is_44(lump):
    gam = np.array([2.5, 1.5, 4.0, 20.0])
    law = make(GasCompact, gam, lump_inertia=lump)
    minv = np.eye(2) if lump else np.diag(1.0 / np.array(P.inertia))  # the TRUE inertia (notes 9), not I-hat
    rate = np.diag(gam) @ w42(D[0:2], D[2:4], D[4:6]).T @ minv @ EF
    law.adapt(D, X, ACC)
    assert np.allclose(law.estimates, PI_HAT + DT * rate, rtol=0, atol=1e-14)


def test_gas_compact_ignores_acceleration():
    a, b = make(GasCompact, [2, 2, 4, 20]), make(GasCompact, [2, 2, 4, 20])
    a.adapt(D, X, ACC)
    b.adapt(D, X, None)
    assert np.array_equal(a.estimates, b.estimates)


# --- the 8-weight network (31) with GAS (45) and the delta rule (46)/(34) ------------------------------------
W0 = compact_to_weights(PI_HAT, 0.9, MGL) + np.array([0.01, -0.02, 0.03, 0.05, -0.04, 0.02, -0.01, 0.06])


def network_law(cls, gains, **kw):
    law = make(cls, gains, **kw)
    law.estimates[:] = W0
    return law


@pytest.mark.parametrize("cls", [GasNeural, Delta])
def test_network_control_is_31(cls):
    law = network_law(cls, [0.5] * 8)
    x1, x2 = inputs(D)
    assert np.allclose(law.control(D, X), [W0[0:4] @ x1, W0[4:8] @ x2], rtol=0, atol=1e-14)
    w_d = np.zeros((2, 8))
    w_d[0, 0:4], w_d[1, 4:8] = x1, x2  # (38), block-diagonal (notes 4)
    assert np.allclose(law.regressor(D, X), w_d)


@pytest.mark.parametrize("lump", [False, True])
def test_gas_neural_adapt_is_45(lump):
    gam = np.array([1.0, 5.0, 100.0, 50.0, 2.0, 6.0, 40.0, 90.0])
    law = network_law(GasNeural, gam, lump_inertia=lump)
    x1, x2 = inputs(D)
    inv = (1.0, 1.0) if lump else (1 / 1.4, 1 / 1.1)  # the TRUE 1/I_i (notes 9)
    dw1 = inv[0] * np.diag(gam[0:4]) @ x1 * EF[0]
    dw2 = inv[1] * np.diag(gam[4:8]) @ x2 * EF[1]
    law.adapt(D, X, ACC)
    assert np.allclose(law.estimates, W0 + DT * np.concatenate([dw1, dw2]), rtol=0, atol=1e-13)


def test_gas_neural_default_gains_are_notes_10():
    """Table II: gamma11 = gamma12 = 1, gamma21 = gamma22 = 5, gamma31 = gamma42 = 100, gamma41 = gamma32 = 50."""
    g = dict(zip(GasNeural.labels, GasNeural.default_gains))
    assert (g["w11"], g["w12"], g["w21"], g["w22"]) == (1, 1, 5, 5)
    assert (g["w31"], g["w42"], g["w41"], g["w32"]) == (100, 100, 50, 50)


def test_delta_adapt_is_46_per_sample():
    eta = np.array([1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3, 7e-3, 8e-3])
    law = network_law(Delta, eta)
    x1, x2 = inputs(D)
    delta = KD * DE + KP * E  # (34)
    law.adapt(D, X, ACC)
    # (46): Delta w_i = eta_i delta_i x_i per sample, independent of dt (notes 12)
    assert np.allclose(law.estimates, W0 + np.concatenate([eta[0:4] * delta[0] * x1, eta[4:8] * delta[1] * x2]),
                       rtol=0, atol=1e-14)


def test_delta_step_does_not_scale_with_dt():
    a = Delta(P, 1e-4, gains=[0.01] * 8)
    b = Delta(P, 1e-3, gains=[0.01] * 8)
    a.adapt(D, X)
    b.adapt(D, X)
    assert np.array_equal(a.estimates, b.estimates)
    c, e = GasNeural(P, 1e-4), GasNeural(P, 1e-3)
    c.adapt(D, X)
    e.adapt(D, X)
    w0 = compact_to_weights((1.0, 1.0, 0.8, 0.8), 0.9, MGL)  # dw/dt of (45) is a rate: the step scales with dt
    assert np.allclose(e.estimates - w0, 10 * (c.estimates - w0), rtol=0, atol=1e-12)


# --- shared interface ------------------------------------------------------------------------------------------
def test_initial_estimates_map_through_37():
    for cls in LAWS.values():
        law = cls(P, DT)
        assert np.allclose(law.compact(), [1.0, 1.0, 0.8, 0.8])
    w = GasNeural(P, DT).estimates
    assert w[2] == pytest.approx(MGL + 0.8 * L2) and w[7] == pytest.approx(MGL + 0.8 * L2)  # notes 7
    assert np.allclose(GasNeural(P, DT).true_estimates(), P.weights())
    assert np.allclose(Craig(P, DT).true_estimates(), P.compact())


def test_take_over():
    src8 = network_law(Delta, [0.1] * 8)  # weights off the (37) manifold
    dst8 = GasNeural(P, DT)
    dst8.take_over(src8)
    assert np.array_equal(dst8.estimates, W0)  # 8 -> 8 copies the weights as they are
    dst4 = GasCompact(P, DT)
    dst4.take_over(src8)
    assert (np.allclose(dst4.estimates, src8.compact())
            and not np.allclose(compact_to_weights(dst4.estimates, 0.9, MGL), W0))
    craig = make(Craig, [1, 1, 2, 15])
    net = Delta(P, DT)
    net.take_over(craig)  # 4 -> 8 through (37)
    assert np.allclose(net.estimates, compact_to_weights(PI_HAT, 0.9, MGL))
    gc = GasCompact(P, DT)
    gc.take_over(craig)  # 4 -> 4 copies
    assert np.array_equal(gc.estimates, PI_HAT)


def test_configure_changes_gains_and_rejects_bad_ones():
    law = make(GasCompact, [2, 2, 4, 20])
    law.configure(gains=[4, 4, 8, 40])
    a = law.estimates.copy()
    law.adapt(D, X)
    ref = make(GasCompact, [4, 4, 8, 40])
    ref.adapt(D, X)
    assert np.allclose(law.estimates, ref.estimates) and not np.array_equal(a, law.estimates)
    with pytest.raises(ValueError, match="gas_compact.gamma needs 4"):
        law.configure(gains=[1, 2, 3])
    with pytest.raises(ValueError, match="wobble"):
        law.configure(wobble=1)


def test_law_class_names_unknown_law():
    assert law_class("delta") is Delta
    with pytest.raises(ValueError, match="'hebb'"):
        law_class("hebb")
