from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from trailnav.config import FilterConfig, ImprovedFilterConfig
from trailnav.errors import ConfigError
from trailnav.navigation.filters import (
    MotionKalmanFilter,
    PaperCompensation,
    PerFramePath,
    make_filter,
)
from trailnav.navigation.filters.arc import (
    arc_from_chord,
    body_displacement,
    chord_measurement,
    predict_path,
)
from trailnav.navigation.geometry import TrailGeometry, empty_observation
from trailnav.types import BodyMotion, TrailObservation


def meas(
    offset: float, heading: float = 0.0, curvature: float = 0.0, conf: float = 1.0
) -> TrailObservation:
    return replace(
        empty_observation(320, 240),
        found=True,
        lateral_offset_m=offset,
        heading_error_rad=heading,
        curvature_1_m=curvature,
        confidence=conf,
    )


def improved(**kw: object) -> MotionKalmanFilter:
    return MotionKalmanFilter(FilterConfig(improved=replace(ImprovedFilterConfig(), **kw)))  # type: ignore[arg-type]


def test_prediction_robot_moves_left() -> None:
    f = improved()
    f.update(meas(0.3), 0.0)
    est = f.update(None, 1.0, BodyMotion(vy_m_s=0.1))
    assert est.valid and not est.accepted
    assert est.lateral_offset_m == pytest.approx(0.2, abs=1e-9)
    assert est.heading_error_rad == pytest.approx(0.0, abs=1e-12)


def test_prediction_forward_and_turning() -> None:
    # Forward along a trail at heading psi: the offset grows by tan(psi) * distance.
    d, psi, _, s = predict_path(0.0, 0.1, 0.0, 1.0, 0.0, 0.0)
    assert d == pytest.approx(math.tan(0.1)) and psi == pytest.approx(0.1)
    assert s == pytest.approx(1.0 / math.cos(0.1))
    # Turning left in place: the trail's heading relative to the body decreases.
    d, psi, _, _ = predict_path(0.2, 0.0, 0.0, 0.0, 0.0, 0.3)
    assert psi == pytest.approx(-0.3) and d == pytest.approx(0.2 / math.cos(0.3))


def test_prediction_exact_on_an_arc() -> None:
    # Trail: circle of curvature k through (0, d) with heading psi. After driving along a chord,
    # compare with the circle intersected with the new body's y axis, computed directly.
    d0, psi0, k = 0.1, 0.05, 0.25
    dx, dy, dth = body_displacement(BodyMotion(0.8, 0.05, 0.2), 1.0)
    d1, psi1, k1, _ = predict_path(d0, psi0, k, dx, dy, dth)
    centre = np.array([-math.sin(psi0) / k, d0 + math.cos(psi0) / k])
    ang = np.linspace(-1.0, 1.0, 200001) - math.pi / 2 + psi0
    pts = centre[None, :] + np.stack([np.cos(ang), np.sin(ang)], 1) / k
    c, s = math.cos(dth), math.sin(dth)
    q = (pts - [dx, dy]) @ np.array([[c, -s], [s, c]])  # into the new frame
    i = int(np.argmin(np.abs(q[:, 0])))
    assert d1 == pytest.approx(q[i, 1], abs=1e-4)
    assert psi1 == pytest.approx(ang[i] + math.pi / 2 - dth, abs=1e-4)
    assert k1 == k


def test_chord_measurement_inverts_and_matches_geometry() -> None:
    # The geometry's look-ahead line of midpoints sampled on a circular trail, seen from 0.8 to
    # 3 m ahead, is what chord_measurement predicts for that arc. (Over 0.8-4 m a quadratic
    # fits this 5 m radius poorly: the chord is then off by 0.02 rad, the curvature by 50 %.)
    from trailnav.navigation.geometry import fit_path, path_at_body

    d, psi, k = 0.12, 0.08, 0.2
    centre = np.array([-math.sin(psi) / k, d + math.cos(psi) / k])
    ang = np.linspace(0.0, 1.0, 400) - math.pi / 2 + psi
    pts = centre + np.stack([np.cos(ang), np.sin(ang)], 1) / k
    pts = pts[(pts[:, 0] >= 0.8) & (pts[:, 0] <= 3.0)]
    coeffs = fit_path(pts[:, 0], pts[:, 1], np.ones(len(pts)), 2)
    offset, heading, _ = path_at_body(coeffs, 1.0, 2.5, 0.8, 3.0)
    z, _ = chord_measurement(np.array([d, psi, k]), 1.0, 2.5)
    assert z[:2] == pytest.approx([offset, heading], abs=0.005)
    assert arc_from_chord(z, 1.0, 2.5) == pytest.approx([d, psi, k])


def test_coasting_through_a_bend_stays_on_the_bend() -> None:
    # The body drives along a circular trail (curvature k) on its centreline; observations stop
    # after 1 s. The prediction must carry the bend: the look-ahead line it reports is still
    # the one the camera would see, 1.5 m further on. Taking the chord heading for the tangent
    # at the body would put the trail ~0.1 m further outwards every 0.25 s.
    k, v = 0.3, 0.8
    truth, _ = chord_measurement(np.array([0.0, 0.0, k]), 1.0, 2.5)
    # the prediction alone, unbiased, for 1.6 m
    f = improved(max_coast_m=5.0, max_coast_heading_rad=3.0, curvature_prior_1_m=0.0)
    motion = BodyMotion(v, 0.0, v * k)
    for i in range(4):
        est = f.update(meas(*truth), 0.25 * i, motion)
    for i in range(4, 12):
        est = f.update(None, 0.25 * i, motion)
    assert est.valid and not est.accepted
    assert est.lateral_offset_m == pytest.approx(truth[0], abs=0.01)
    assert est.heading_error_rad == pytest.approx(truth[1], abs=0.01)


def test_body_displacement_matches_integration() -> None:
    m = BodyMotion(0.7, -0.2, 0.9)
    dx, dy, th = body_displacement(m, 1.3)
    t = np.linspace(0, 1.3, 100001)
    yaw = m.yaw_rate_rad_s * t
    vx = m.vx_m_s * np.cos(yaw) - m.vy_m_s * np.sin(yaw)
    vy = m.vx_m_s * np.sin(yaw) + m.vy_m_s * np.cos(yaw)
    assert dx == pytest.approx(np.trapezoid(vx, t), abs=1e-6)
    assert dy == pytest.approx(np.trapezoid(vy, t), abs=1e-6)
    assert th == pytest.approx(1.17)


def test_gate_rejects_wild_outlier() -> None:
    f = improved()
    for i in range(5):
        f.update(meas(0.1, 0.02), 0.25 * i)
    before = f.update(meas(0.1, 0.02), 1.25)
    est = f.update(meas(1.5, -0.8), 1.5)  # grass taken for trail
    assert not est.accepted and est.valid
    assert est.lateral_offset_m == pytest.approx(before.lateral_offset_m, abs=1e-9)
    assert f.last_mahalanobis2 > f.cfg.gate_chi2
    assert f.update(meas(0.11, 0.02), 1.75).accepted


def test_reinitialises_after_max_rejections() -> None:
    f = improved(max_rejections=3)
    for i in range(5):
        f.update(meas(0.0), 0.25 * i)
    t = 1.25
    for _ in range(3):
        assert not f.update(meas(1.0, 0.5), t).accepted
        t += 0.25
    est = f.update(meas(1.0, 0.5), t)  # the trail really changed
    assert est.accepted and est.lateral_offset_m == pytest.approx(1.0)
    assert est.heading_error_rad == pytest.approx(0.5) and f.rejections == 0


def test_outliers_that_disagree_with_each_other_never_take_over() -> None:
    """Faults scatter (grass left, a missing chunk right): they must not re-initialise it."""
    f = improved(max_rejections=3)
    for i in range(5):
        f.update(meas(0.0), 0.25 * i)
    t = 1.25
    for k in range(5):  # 1.25 s: within max_coast_s
        z = meas(1.0, 0.5) if k % 2 == 0 else meas(-1.0, -0.5)
        est = f.update(z, t)
        t += 0.25
        assert not est.accepted and est.lateral_offset_m == pytest.approx(0.0, abs=1e-6)
    assert f.rejections == 1
    assert f.update(meas(0.02), t).accepted  # the trail itself is still accepted


def test_rival_votes_let_a_majority_of_rejected_frames_take_over() -> None:
    """A segmenter that sees the turned trail in two frames of three (seen in closed loop).

    The odd frame, near the old estimate, is accepted, so rejections in a row never exceed
    two; the rival's votes, net of the accepted frames, take over within eight frames.
    """
    f = improved(max_rejections=3)
    for i in range(5):
        f.update(meas(0.0), 0.25 * i)
    t = 1.25
    switched_at = None
    for k in range(12):
        z = meas(0.02) if k % 3 == 2 else meas(0.8, -0.4)
        est = f.update(z, t)
        t += 0.25
        if switched_at is None and est.lateral_offset_m > 0.5:
            switched_at = k
    assert switched_at is not None and switched_at <= 7


def test_rival_votes_alternating_frames_do_not_flip_the_estimate() -> None:
    f = improved(max_rejections=3)
    for i in range(5):
        f.update(meas(0.0), 0.25 * i)
    t = 1.25
    for k in range(12):
        est = f.update(meas(0.8, -0.4) if k % 2 == 0 else meas(0.01), t)
        t += 0.25
        assert est.lateral_offset_m == pytest.approx(0.0, abs=0.05)


def test_curvature_prior_tames_a_first_frame_that_saw_a_short_sharp_bend() -> None:
    """Seen in closed loop: one frame fitted 2 1/m over half a metre of trail, and the filter,
    initialised on it, steered the robot off at a 1.15 rad heading."""
    z = replace(meas(0.12, -0.07, 2.0, conf=0.8), chord_m=(0.46, 1.03))
    raw = improved(curvature_prior_1_m=0.0).update(z, 0.0)
    tamed = improved(curvature_prior_1_m=0.5).update(z, 0.0)
    assert raw.curvature_1_m == pytest.approx(2.0)
    assert abs(tamed.curvature_1_m) < 0.25 * abs(raw.curvature_1_m)
    # Only the curvature is tamed: over the chord the frame saw, the arc the filter starts
    # from still gives the frame's offset and heading; over the nominal chord it turns less.
    assert tamed.at_body is not None and raw.at_body is not None
    arc = np.array([*tamed.at_body, tamed.curvature_1_m])
    np.testing.assert_allclose(chord_measurement(arc, 0.46, 1.03)[0][:2], [0.12, -0.07], atol=1e-6)
    assert abs(tamed.heading_error_rad) < abs(raw.heading_error_rad)


def test_lost_after_max_coast() -> None:
    f = improved(max_coast_s=1.0)
    f.update(meas(0.2), 0.0)
    coast = f.update(None, 0.9)
    assert coast.valid and 0 < coast.confidence < 1
    lost = f.update(None, 1.1)
    assert not lost.valid and lost.confidence == 0.0 and lost.lateral_offset_m == 0.0
    # The next observation re-initialises, even far from the old estimate.
    again = f.update(meas(-0.5), 1.3)
    assert again.valid and again.accepted and again.lateral_offset_m == pytest.approx(-0.5)


@pytest.mark.parametrize(
    ("motion", "valid_at_s", "lost_at_s"),
    [
        (BodyMotion(1.0, 0.0, 0.0), 0.5, 1.0),  # 0.75 m: lost between 0.5 and 1.0 m travelled
        (BodyMotion(0.5, 0.0, 0.0), 1.25, 1.75),  # the same distance takes twice as long
        (BodyMotion(0.0, 0.0, 1.0), 0.5, 0.75),  # turning on the spot: 0.6 rad
        (BodyMotion(0.05, 0.0, 0.0), 2.75, 3.25),  # barely moving: the 3 s limit
    ],
)
def test_coasting_ends_after_a_distance_a_turn_or_a_time(
    motion: BodyMotion, valid_at_s: float, lost_at_s: float
) -> None:
    f = improved()  # max_coast_m 0.75, max_coast_heading_rad 0.6, max_coast_s 3.0
    f.update(meas(0.0), 0.0, motion)
    coast = f.update(None, valid_at_s, motion)
    assert coast.valid and 0.0 < coast.confidence < 1.0
    assert not f.update(None, lost_at_s, motion).valid


def test_coasting_confidence_falls_with_distance_not_time() -> None:
    slow, fast = improved(), improved()
    for f, v in ((slow, 0.3), (fast, 0.9)):
        f.update(meas(0.0), 0.0, BodyMotion(v, 0.0, 0.0))
    a = slow.update(None, 0.5, BodyMotion(0.3, 0.0, 0.0)).confidence
    b = fast.update(None, 0.5, BodyMotion(0.9, 0.0, 0.0)).confidence
    assert a > b > 0.0


def test_low_confidence_moves_estimate_less() -> None:
    hi, lo = improved(), improved()
    for f in (hi, lo):
        for i in range(4):
            f.update(meas(0.0), 0.25 * i)
    a = hi.update(meas(0.1, conf=1.0), 1.0).lateral_offset_m
    b = lo.update(meas(0.1, conf=0.2), 1.0).lateral_offset_m
    assert 0 < b < a


def test_latency_compensation() -> None:
    f = improved(latency_s=0.5)
    est = f.update(meas(0.3), 0.0, BodyMotion(vy_m_s=0.2))
    assert est.lateral_offset_m == pytest.approx(0.2) and est.stamp_s == pytest.approx(0.5)
    # The state itself is not moved by the latency prediction.
    est = f.update(None, 0.0, BodyMotion())
    assert est.lateral_offset_m == pytest.approx(0.3)


def test_mirror_symmetry() -> None:
    a, b = improved(latency_s=0.2), improved(latency_s=0.2)
    ms = [(0.2, 0.1, 0.05), (0.25, 0.08, 0.04), (0.9, -0.5, 0.3), (0.22, 0.07, 0.05)]
    for i, (d, psi, k) in enumerate(ms):
        ea = a.update(meas(d, psi, k), 0.25 * i, BodyMotion(0.5, 0.05, 0.1))
        eb = b.update(meas(-d, -psi, -k), 0.25 * i, BodyMotion(0.5, -0.05, -0.1))
        assert eb.lateral_offset_m == pytest.approx(-ea.lateral_offset_m, abs=1e-12)
        assert eb.heading_error_rad == pytest.approx(-ea.heading_error_rad, abs=1e-12)
        assert eb.accepted == ea.accepted


def test_nan_observation_and_motion_ignored() -> None:
    f = improved()
    f.update(meas(0.2), 0.0)
    est = f.update(meas(math.nan), 0.25, BodyMotion(math.nan, 0.0, 0.0))
    assert est.valid and not est.accepted and est.lateral_offset_m == pytest.approx(0.2)
    assert not f.update(meas(0.1), math.inf).valid


def test_make_filter() -> None:
    assert isinstance(make_filter(FilterConfig(kind="none")), PerFramePath)
    p = make_filter(FilterConfig(kind="paper"))
    assert isinstance(p, PaperCompensation) and not isinstance(p, PerFramePath)
    assert isinstance(make_filter(FilterConfig(kind="improved")), MotionKalmanFilter)
    with pytest.raises(ConfigError, match="kind"):
        make_filter(FilterConfig(kind="kalman"))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="gate_chi2"):
        improved(gate_chi2=0.0)


@pytest.mark.parametrize("edge_point_gate", [0.0, 6.63])
def test_edge_hypotheses_keep_the_trail_when_grass_on_one_side_is_taken_for_it(
    edge_point_gate: float,
) -> None:
    """A confident, persistent false edge on the right: the untouched left edge keeps the trail.

    The frame's midline fails the gate. With edge points, the centreline rebuilt from the
    points inside theirs also keeps the far rows' false right edges (the prediction is
    uncertain that far ahead), so the left-edge hypothesis, nearer the prediction, is fused.
    """
    from trailnav.camera import Camera
    from trailnav.config import CameraConfig, GeometryConfig
    from trailnav.navigation.geometry import TrailGeometry

    from ..conftest import draw_ground_trail
    from ..test_geometry import widened_right

    cam = Camera.from_config(CameraConfig())
    clean = draw_ground_trail(cam, 640, 480, 0.1, 0.0)
    faulty = widened_right(cam)
    geo = TrailGeometry(GeometryConfig(), cam)
    # The fault's midline measures the trail 0.4 m to the right of where it is: beyond the gate.
    assert geo.observe(faulty).lateral_offset_m == pytest.approx(-0.3, abs=0.05)
    f = improved(edge_point_gate_chi2=edge_point_gate)
    t = 0.0
    for _ in range(6):
        est = f.update(geo.observe(clean, t), t)
        t += 0.25
    assert f.width_m == pytest.approx(1.0, abs=0.05)
    for _ in range(7):  # 1.75 s of the same fault, seen with full confidence
        est = f.update(replace(geo.observe(faulty, t), confidence=1.0), t)
        t += 0.25
        assert est.accepted and f.last_source == "left"  # measured from the untouched edge
        assert est.heading_error_rad == pytest.approx(0.0, abs=0.02)
    assert est.lateral_offset_m == pytest.approx(0.1, abs=0.03)
    with pytest.raises(ConfigError, match="edge_sigma_scale"):
        improved(edge_sigma_scale=0.5)
    with pytest.raises(ConfigError, match="width_memory"):
        improved(width_memory=0.0)


def grass_on_a_trail(
    *patches: tuple[float, float, float],
) -> tuple[TrailGeometry, np.ndarray, np.ndarray]:
    """A 1 m straight trail 0.1 m left of the robot, and a copy with grass taken for trail.

    Each patch ``(offset_m, x_start_m, x_end_m)`` is another 1 m trail centred ``offset_m``
    left, between those distances ahead, added to the traversable pixels. Returns the geometry
    (the default 640x480 camera), the clean class map and the faulty one.
    """
    from trailnav.camera import Camera
    from trailnav.config import CameraConfig, GeometryConfig
    from trailnav.types import TRAVERSABLE

    from ..conftest import draw_ground_trail

    cam = Camera.from_config(CameraConfig())
    clean = draw_ground_trail(cam, 640, 480, 0.1, 0.0)
    faulty = clean.copy()
    for offset, x0, x1 in patches:
        grass = draw_ground_trail(cam, 640, 480, offset, 0.0, x_start_m=x0, x_end_m=x1)
        faulty[grass == TRAVERSABLE] = TRAVERSABLE
    return TrailGeometry(GeometryConfig(), cam), clean, faulty


def tracking(
    geo: TrailGeometry, clean: np.ndarray, **kw: object
) -> tuple[MotionKalmanFilter, float]:
    """An improved filter (settings ``kw``) after 1.5 s of confident clean frames; the next t."""
    f = improved(**kw)
    t = 0.0
    for _ in range(6):
        f.update(replace(geo.observe(clean, t), confidence=1.0), t)
        t += 0.25
    return f, t


def test_edge_points_keep_most_of_a_false_edge_near_the_robot_out_of_the_estimate() -> None:
    """Grass taken for trail along the right edge, 0.5-1.6 m ahead and 0.3 m out, for 1 s.

    The frame's midline is biased 0.3 m to the right but passes the frame's gate, so without
    edge points the estimate follows it; with them, the near rows' right edges fail their own
    gate (the prediction is precise that close) and the estimate stays nearer the trail.
    """
    geo, clean, faulty = grass_on_a_trail((-0.2, 0.5, 1.6))
    assert geo.observe(faulty).lateral_offset_m == pytest.approx(-0.2, abs=0.05)
    error = {}
    for gate in (0.0, 6.63):
        f, t = tracking(geo, clean, edge_point_gate_chi2=gate)
        for _ in range(4):
            est = f.update(replace(geo.observe(faulty, t), confidence=1.0), t)
            t += 0.25
            assert est.accepted and f.last_source == ("edges" if gate else "midline")
        error[gate] = abs(est.lateral_offset_m - 0.1)
        assert f.width_m == pytest.approx(1.0, abs=0.05)
    assert error[0.0] > 0.25  # the whole frame's midline, fused
    assert error[6.63] < 0.7 * error[0.0]
    with pytest.raises(ConfigError, match="edge_point_gate_chi2"):
        improved(edge_point_gate_chi2=-1.0)
    with pytest.raises(ConfigError, match="edge_point_sigma_m"):
        improved(edge_point_sigma_m=0.0)


def test_edge_points_compete_with_the_edge_hypotheses_when_the_midline_fails() -> None:
    """Grass along the right edge near the robot and along the left edge far ahead.

    Both one-edge measurements carry one of the two false edges and the midline fails the
    gate; the centreline rebuilt from the edge points inside their gates (the near left and
    the far right edges) is the explanation nearest the prediction, and it is fused.
    """
    geo, clean, faulty = grass_on_a_trail((-0.3, 0.5, 1.6), (0.6, 2.0, 4.0))
    error, source = {}, {}
    for gate in (0.0, 6.63):
        f, t = tracking(geo, clean, edge_point_gate_chi2=gate)
        est = f.update(replace(geo.observe(faulty, t), confidence=1.0), t)
        assert est.accepted and f.last_mahalanobis2 > f.cfg.gate_chi2  # the midline failed
        error[gate] = math.hypot(est.lateral_offset_m - 0.1, est.heading_error_rad)
        source[gate] = f.last_source
    assert source == {0.0: "left", 6.63: "edges"}
    assert error[6.63] < 0.7 * error[0.0]


def test_governor_slows_the_robot_when_the_path_is_observed_rarely() -> None:
    every, half = improved(), improved()  # 0.4 m per accepted observation
    go = BodyMotion(1.0, 0.0, 0.0)
    for i in range(40):  # 4 Hz for 10 s; ``half`` gets every other frame (the rest dropped)
        a = every.update(meas(0.0), 0.25 * i, go)
        if i % 2 == 0:
            b = half.update(meas(0.0), 0.25 * i, go)
    assert a.max_speed_m_s == pytest.approx(0.4 / 0.25)  # above the robot's speeds
    assert b.max_speed_m_s == pytest.approx(0.4 / 0.5)
    # While nothing is accepted the limit falls with the time since the last observation.
    coast = every.update(None, 10.25, go)  # two frames since the last accepted one
    assert coast.valid and coast.max_speed_m_s == pytest.approx(0.4 / 0.5)
    off = improved(walk_per_observation_m=0.0)
    for i in range(3):
        assert off.update(meas(0.0), 0.5 * i, go).max_speed_m_s == math.inf


def test_exception_bad_governor_settings() -> None:
    with pytest.raises(ConfigError, match="walk_per_observation_m"):
        improved(walk_per_observation_m=-0.1)
    with pytest.raises(ConfigError, match="observation_interval_tc_s"):
        improved(observation_interval_tc_s=0.0)
