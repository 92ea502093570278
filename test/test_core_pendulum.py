"""Table I, the matrices (28)/(29) and the Pi-hat <-> weights mapping (37)."""

import numpy as np
import pytest

from adaptive_pendulum.core.model.pendulum import (COMPACT_LABELS, WEIGHT_LABELS, Pendulum, compact_to_weights,
                                                   weight_mappings, weights_to_compact)

L, MGL = 0.8, 1.3 * 9.81 * 0.8


def test_table_i_and_matrices():
    p = Pendulum()
    assert p.compact().tolist() == [1.33, 1.33, 1.0, 1.0]
    assert p.mgl == pytest.approx(9.81)
    assert np.allclose(p.M, [[1.33, 0], [0, 1.33]])
    assert np.allclose(p.D, [[1, -1], [-1, 1]])
    assert np.allclose(p.K, [[10.81, -1], [-1, 10.81]])
    q = Pendulum(length=2.0, mass=0.5, damping=0.3, stiffness=0.7)
    # (28) b L^2 and (29) mgL + k L^2 with L = 2: the L^2 factors of notes 6
    assert np.allclose(q.D, 0.3 * 4 * np.array([[1, -1], [-1, 1]]))
    assert np.allclose(q.K, [[0.5 * 9.81 * 2 + 2.8, -2.8], [-2.8, 0.5 * 9.81 * 2 + 2.8]])


def test_37_order_by_hand():
    i1, i2, b, k = 1.1, 1.6, 0.4, 2.3
    w = compact_to_weights([i1, i2, b, k], L, MGL)
    by_hand = [i1, b * L**2, MGL + k * L**2, -k * L**2, i2, -b * L**2, -k * L**2, MGL + k * L**2]
    assert np.allclose(w, by_hand, rtol=0, atol=1e-15)
    assert len(WEIGHT_LABELS) == 8 and WEIGHT_LABELS[0] == "w11" and WEIGHT_LABELS[4] == "w12"


def test_true_weights_reproduce_the_plant_torque():
    """(31) with the true weights (37) is M ddth + D dth + K th, (27)."""
    p = Pendulum(inertia=(1.2, 1.5), damping=0.7, stiffness=1.9, length=1.1)
    w = p.weights()
    q, dq, ddq = np.array([0.3, -0.8]), np.array([1.2, 0.4]), np.array([-2.0, 0.6])
    x1 = np.array([ddq[0], dq[0] - dq[1], q[0], q[1]])
    x2 = np.array([ddq[1], dq[0] - dq[1], q[0], q[1]])
    tau = np.array([w[0:4] @ x1, w[4:8] @ x2])
    assert np.allclose(tau, p.M @ ddq + p.D @ dq + p.K @ q, rtol=0, atol=1e-13)


def test_round_trip_both_ways():
    rng = np.random.default_rng(1)
    for _ in range(20):
        pi = rng.uniform(0.1, 3.0, 4)
        assert np.allclose(weights_to_compact(compact_to_weights(pi, L, MGL), L, MGL), pi, rtol=0, atol=1e-13)
    # weights on the (37) manifold come back unchanged
    w = compact_to_weights([0.9, 1.4, 0.6, 1.8], L, MGL)
    assert np.allclose(compact_to_weights(weights_to_compact(w, L, MGL), L, MGL), w, rtol=0, atol=1e-13)


def test_weights_to_compact_is_the_least_squares_inverse():
    """(37) is affine, w = A Pi + c; for weights off the manifold the inverse is argmin |A Pi + c - w|."""
    c = compact_to_weights(np.zeros(4), L, MGL)
    a = np.column_stack([compact_to_weights(e, L, MGL) - c for e in np.eye(4)])
    rng = np.random.default_rng(2)
    for _ in range(20):
        w = compact_to_weights(rng.uniform(0.5, 2, 4), L, MGL) + rng.normal(0, 0.3, 8)
        ls = np.linalg.lstsq(a, w - c, rcond=None)[0]
        assert np.allclose(weights_to_compact(w, L, MGL), ls, rtol=0, atol=1e-12)


def test_weight_mappings_read_each_weight():
    w = compact_to_weights([1.1, 1.2, 0.5, 2.0], L, MGL)
    w = w + np.array([0, 0.01, 0.02, 0.03, 0, 0.04, 0.05, 0.06])  # make every mapping distinct
    m = weight_mappings(w, L, MGL)
    l2 = L**2
    assert m["I1"] == w[0] and m["I2"] == w[4]
    assert m["b"] == pytest.approx(w[1] / l2) and m["b(-w22)"] == pytest.approx(-w[5] / l2)
    assert m["k"] == pytest.approx((w[2] - MGL) / l2) and m["k(-w41)"] == pytest.approx(-w[3] / l2)
    assert m["k(-w32)"] == pytest.approx(-w[6] / l2) and m["k(w42-mgL)"] == pytest.approx((w[7] - MGL) / l2)
    series = weight_mappings(np.tile(w, (3, 1)), L, MGL)
    assert series["k(-w32)"].shape == (3,)
    assert COMPACT_LABELS == ("I1", "I2", "b", "k")
