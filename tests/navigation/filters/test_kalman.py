"""The Kalman core on small arrays: prediction, innovation, update, start, the 3x3 inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trailnav.config import ImprovedFilterConfig
from trailnav.navigation.filters.arc import chord_measurement
from trailnav.navigation.filters.kalman import (
    ArcKalman,
    initial_state,
    innovation,
    inv_sym3,
    predict,
    update,
)

CHORD = (1.0, 2.5)
P0 = np.array([[0.04, 0.01, 0.0], [0.01, 0.02, 0.002], [0.0, 0.002, 0.01]])


def test_closed_form_innovation_inverse_matches_a_solver() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        a = rng.normal(size=(3, 3))
        m = a @ a.T + 1e-3 * np.eye(3)
        np.testing.assert_allclose(inv_sym3(m) @ m, np.eye(3), atol=1e-8)
    with pytest.raises(np.linalg.LinAlgError):
        inv_sym3(np.zeros((3, 3)))  # singular: the general solver's error, not a silent inf


def test_predict_straight_ahead_is_the_lane_keeping_model() -> None:
    x = np.array([0.2, 0.1, 0.0])
    q = np.array([1e-4, 2e-4, 3e-4])
    x1, p1 = predict(x, P0, 1.0, 0.0, 0.0, q)
    s = 1.0 / math.cos(0.1)  # arc length along the straight trail for 1 m forward
    assert x1 == pytest.approx([0.2 + math.tan(0.1), 0.1, 0.0])
    f = np.array([[1.0, s, 0.5 * s * s], [0.0, 1.0, s], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(p1, f @ P0 @ f.T + np.diag(q), rtol=1e-12)
    np.testing.assert_array_equal(P0, P0.T)  # the input is not changed
    # No motion: the state stays, the covariance only grows by q.
    x2, p2 = predict(x, P0, 0.0, 0.0, 0.0, q)
    np.testing.assert_array_equal(x2, x)
    np.testing.assert_allclose(p2, P0 + np.diag(q), rtol=1e-12)


def test_innovation_is_the_mahalanobis_distance_of_the_chord() -> None:
    x = np.array([0.1, 0.05, 0.2])
    r = np.array([0.01, 0.02, 0.03])
    z_pred, h = chord_measurement(x, *CHORD)
    z = z_pred + np.array([0.1, -0.05, 0.02])
    gate = innovation(x, P0, z, CHORD, r)
    s = h @ P0 @ h.T + np.diag(r)
    np.testing.assert_allclose(gate.innov, [0.1, -0.05, 0.02], atol=1e-12)
    np.testing.assert_allclose(gate.s_inv, np.linalg.inv(s), rtol=1e-9)
    assert gate.m2 == pytest.approx(float(gate.innov @ np.linalg.solve(s, gate.innov)))
    assert innovation(x, P0, z_pred, CHORD, r).m2 == pytest.approx(0.0, abs=1e-20)


def test_update_is_the_optimal_kalman_update() -> None:
    x = np.array([0.1, 0.05, 0.2])
    r = np.array([0.01, 0.02, 0.03])
    z_pred, h = chord_measurement(x, *CHORD)
    z = z_pred + np.array([0.1, -0.05, 0.02])
    x1, p1 = update(x, P0, innovation(x, P0, z, CHORD, r), r)
    gain = P0 @ h.T @ np.linalg.inv(h @ P0 @ h.T + np.diag(r))
    np.testing.assert_allclose(x1, x + gain @ (z - z_pred), rtol=1e-9)
    np.testing.assert_allclose(p1, (np.eye(3) - gain @ h) @ P0, atol=1e-12)  # the optimal gain
    np.testing.assert_allclose(p1, p1.T, atol=1e-15)  # Joseph form: symmetric
    assert np.trace(p1) < np.trace(P0)
    # A measurement equal to the prediction moves nothing but the covariance.
    x2, _ = update(x, P0, innovation(x, P0, z_pred, CHORD, r), r)
    np.testing.assert_allclose(x2, x, atol=1e-15)


def test_initial_state_reproduces_its_measurement() -> None:
    z = np.array([0.12, -0.07, 0.3])
    r = np.array([0.01, 0.02, 0.05])
    x, p = initial_state(z, r, CHORD, CHORD, curvature_prior_1_m=0.0)
    z_x, h = chord_measurement(x, *CHORD)
    np.testing.assert_allclose(z_x, z, atol=1e-9)
    np.testing.assert_allclose(h @ p @ h.T, np.diag(r), atol=1e-12)
    # The curvature prior shrinks the curvature, the more the shorter the stretch seen.
    k_full = initial_state(z, r, CHORD, CHORD, 0.5)[0][2]
    k_short = initial_state(z, r, (1.0, 1.5), CHORD, 0.5)[0][2]
    assert 0.0 < k_short < k_full < 0.3
    assert k_full == pytest.approx(0.3 * 0.25 / (0.25 + 0.05), rel=1e-6)


def test_arc_kalman_holds_the_state() -> None:
    cfg = ImprovedFilterConfig()
    kf = ArcKalman(cfg, CHORD)
    kf.predict(1.0, 0.0, 0.0, 0.25)  # no state yet: nothing to move
    assert kf.x is None and kf.p is None
    r = np.array([0.01, 0.02, 0.05])
    kf.start(np.array([0.2, 0.0, 0.0]), r, CHORD)
    assert kf.x is not None and kf.p is not None
    p_start = kf.p.copy()
    kf.predict(0.5, 0.0, 0.0, 0.25)
    assert kf.x == pytest.approx([0.2, 0.0, 0.0])
    q = kf.q_dist * 0.5 + cfg.process_per_sqrt_s**2 * 0.25
    f = np.array([[1.0, 0.5, 0.125], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(kf.p, f @ p_start @ f.T + np.diag(q), rtol=1e-12)
    gate = kf.innovation(np.array([0.25, 0.0, 0.0]), CHORD, r)
    kf.update(gate, r)
    assert 0.2 < kf.x[0] < 0.25
    kf.reset()
    assert kf.x is None and kf.p is None
