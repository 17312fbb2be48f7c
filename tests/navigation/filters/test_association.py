"""Data association: the measurement helpers, the edge points, the choice and the rival."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import GeometryConfig, ImprovedFilterConfig
from trailnav.errors import GeometryError
from trailnav.navigation.filters.arc import chord_measurement, predict_path
from trailnav.navigation.filters.association import (
    Candidate,
    Prediction,
    Rival,
    associate,
    centreline_measurement,
    checked_chord,
    edge_point_centreline,
    one_edge_measurement,
)
from trailnav.navigation.filters.kalman import innovation
from trailnav.navigation.geometry import TrailGeometry, empty_observation
from trailnav.types import TrailObservation

from ..conftest import draw_ground_trail
from ..test_geometry import widened_right

GEO = GeometryConfig()
CFG = ImprovedFilterConfig()
NOMINAL = (GEO.near_m, GEO.far_m)
R = np.array([CFG.sigma_offset_m, CFG.sigma_heading_rad, CFG.sigma_curvature_1_m]) ** 2
P = np.diag([0.01, 0.002, 0.001])  # a settled estimate: 10 cm, 2.6 deg, 0.03 1/m


def straight_edges(
    offset_m: float,
    width_m: float = 1.0,
    rows: int = 10,
    shift_right: dict[int, float] | None = None,
) -> TrailObservation:
    """A frame of a straight trail along x (1-3 m ahead); ``shift_right`` moves right edges."""
    x = np.linspace(1.0, 3.0, rows)
    yl, yr = offset_m + 0.5 * width_m + 0 * x, offset_m - 0.5 * width_m + 0 * x
    for i, dy in (shift_right or {}).items():
        yr[i] += dy
    edges = np.stack([x, yl, x, yr], axis=1)
    return replace(
        empty_observation(160, 120),
        found=True,
        edges_body_m=edges,
        edge_valid=np.ones((rows, 2), dtype=bool),
        width_m=width_m,
    )


def gated(obs: TrailObservation, z: np.ndarray, x: np.ndarray) -> Candidate:
    return Candidate("midline", z, R, NOMINAL, innovation(x, P, z, NOMINAL, R), obs.width_m)


def test_checked_chord_keeps_ordered_finite_chords_only() -> None:
    assert checked_chord((0.5, 2.0), NOMINAL) == (0.5, 2.0)
    assert checked_chord((0.0, 0.0), NOMINAL) == (0.0, 0.0)
    for bad in ((2.0, 1.0), (-0.1, 1.0), (math.nan, 2.0), (1.0, math.inf)):
        assert checked_chord(bad, NOMINAL) == NOMINAL, bad


def test_centreline_measurement_of_a_straight_line() -> None:
    x = np.linspace(1.0, 3.0, 9)
    meas = centreline_measurement(x, 0.2 + 0.1 * x, np.ones_like(x), GEO)
    assert meas is not None
    (offset, heading, curvature), chord = meas
    assert offset == pytest.approx(0.2, abs=1e-9)
    assert heading == pytest.approx(math.atan(0.1), abs=1e-9)
    assert curvature == pytest.approx(0.0, abs=1e-9)
    assert chord == pytest.approx(NOMINAL)  # the points cover the whole nominal chord
    seen = centreline_measurement(x[:3], 0.2 + 0.1 * x[:3], np.ones(3), GEO)
    assert seen is not None and seen[1] == pytest.approx((1.0, 1.5))  # only what was seen
    assert centreline_measurement(x, np.full_like(x, math.nan), np.ones_like(x), GEO) is None


def test_edge_points_rebuild_the_centreline_without_a_false_edge() -> None:
    state = np.array([0.1, 0.0, 0.0])
    clean = edge_point_centreline(straight_edges(0.1), Prediction(state, P, 1.0), R, CFG, GEO)
    assert clean is not None
    (z, chord), noise, width = clean
    assert z == pytest.approx((0.1, 0.0, 0.0), abs=1e-9) and chord == pytest.approx(NOMINAL)
    assert width == pytest.approx(1.0) and noise == pytest.approx(R)  # every row has both edges
    # Grass along the right edge in the four nearest rows: their right edges fail the gate,
    # their left edges place the centre; the estimate stays on the trail.
    grass = straight_edges(0.1, shift_right={i: -0.4 for i in range(4)})
    got = edge_point_centreline(grass, Prediction(state, P, 1.0), R, CFG, GEO)
    assert got is not None
    (z, _), noise, width = got
    assert z[0] == pytest.approx(0.1, abs=1e-9) and z[1] == pytest.approx(0.0, abs=1e-9)
    assert width == pytest.approx(1.0)  # from the rows with both edges inside
    share = 4 / 10  # of the rows, measured by one edge
    assert noise == pytest.approx(R * (1.0 + (CFG.edge_sigma_scale**2 - 1.0) * share))
    # The midline of the same frame is pulled 0.2 m to the right in those rows.
    mid = 0.5 * (grass.edges_body_m[:, 1] + grass.edges_body_m[:, 3])
    assert mid[:4] == pytest.approx(np.full(4, -0.1))


def test_edge_points_need_a_width_and_enough_rows_inside() -> None:
    state = np.array([0.1, 0.0, 0.0])
    obs = straight_edges(0.1)

    def points(x: np.ndarray, width_m: float, frame: TrailObservation = obs) -> object:
        return edge_point_centreline(frame, Prediction(x, P, width_m), R, CFG, GEO)

    assert points(state, 0.0) is None  # no width yet
    assert points(state, 0.5 * GEO.min_trail_width_m) is None  # narrower than any trail
    assert points(np.array([1.5, 0.0, 0.0]), 1.0) is None  # 1.4 m off: no edge agrees
    assert points(state, 1.0, empty_observation(8, 8)) is None
    assert points(state, 1.0) is not None


def test_associate_fuses_the_cleaned_midline_or_the_nearest_explanation() -> None:
    state = np.array([0.1, 0.0, 0.0])
    obs = straight_edges(0.1, shift_right={i: -0.4 for i in range(4)})
    near = gated(obs, np.array([0.05, 0.0, 0.0]), state)  # the midline, biased but inside
    assert near.gate.m2 <= CFG.gate_chi2
    chosen = associate(obs, near, Prediction(state, P, 1.0), CFG, GEO, NOMINAL)
    assert chosen is not None and chosen.source == "edges"
    assert chosen.z[0] == pytest.approx(0.1, abs=1e-9) and chosen.width_m == pytest.approx(1.0)
    off = replace(CFG, edge_point_gate_chi2=0.0)  # no edge points: the midline itself
    assert associate(obs, near, Prediction(state, P, 1.0), off, GEO, NOMINAL) is near
    # A midline far outside its gate: the cleaned centreline is fused instead.
    wild = gated(obs, np.array([0.9, 0.4, 0.0]), state)
    assert wild.gate.m2 > CFG.gate_chi2
    chosen = associate(obs, wild, Prediction(state, P, 1.0), CFG, GEO, NOMINAL)
    assert chosen is not None and chosen.source == "edges"
    # Without a remembered width there is nothing else to try: rejected.
    assert associate(obs, wild, Prediction(state, P, 0.0), CFG, GEO, NOMINAL) is None


def test_rival_agreeing_rejections_win_and_accepted_frames_take_votes() -> None:
    rival = Rival(CFG.gate_chi2, max_rejections=2)
    z = np.array([0.8, -0.3, 0.0])
    assert not rival.reject(z, R, NOMINAL) and rival.votes == 1
    assert not rival.reject(z, R, NOMINAL) and rival.votes == 2
    rival.outvoted()
    assert rival.votes == 1 and rival.arc is not None
    assert not rival.reject(z, R, NOMINAL) and rival.votes == 2
    assert rival.reject(z, R, NOMINAL) and rival.votes == 3  # more than max_rejections
    # A rejected frame elsewhere starts a new rival with one vote.
    assert not rival.reject(-z, R, NOMINAL) and rival.votes == 1
    assert chord_measurement(rival.arc, *NOMINAL)[0] == pytest.approx(-z, abs=1e-9)
    rival.outvoted()
    assert rival.votes == 0 and rival.arc is None


def test_rival_moves_with_the_body() -> None:
    rival = Rival(CFG.gate_chi2, max_rejections=3)
    rival.move(0.5, 0.0, 0.1)  # no rival: nothing to move
    assert rival.arc is None
    rival.reject(np.array([0.3, 0.1, 0.2]), R, NOMINAL)
    assert rival.arc is not None
    before = rival.arc.copy()
    rival.move(0.5, 0.05, 0.1)
    np.testing.assert_array_equal(rival.arc, predict_path(*before.tolist(), 0.5, 0.05, 0.1)[:3])


def test_one_edge_measurement_ignores_grass_taken_for_trail_on_the_other_side(
    camera: Camera,
) -> None:
    cfg = GeometryConfig()
    obs = TrailGeometry(cfg, camera).observe(widened_right(camera), 0.0)
    assert obs.found and obs.lateral_offset_m == pytest.approx(-0.3, abs=0.05)
    assert obs.edge_valid[:, 0].sum() >= cfg.min_rows and obs.edge_valid[:, 1].sum() >= cfg.min_rows
    left = one_edge_measurement(obs, "left", 1.0, cfg)
    right = one_edge_measurement(obs, "right", 1.0, cfg)
    assert left is not None and right is not None
    (d_left, psi_left, _), chord = left
    assert d_left == pytest.approx(0.1, abs=0.03) and abs(psi_left) < 0.03  # the real trail
    assert right[0][0] == pytest.approx(-0.7, abs=0.08)  # the false edge's explanation
    assert chord[0] >= cfg.near_m - 1e-9 and chord[1] <= cfg.far_m + 1e-9
    # Mirrored map, mirrored answer.
    mirrored = TrailGeometry(cfg, camera).observe(widened_right(camera)[:, ::-1].copy(), 0.0)
    m_right = one_edge_measurement(mirrored, "right", 1.0, cfg)
    assert m_right is not None and m_right[0][0] == pytest.approx(-d_left, abs=1e-6)


def test_one_edge_measurement_needs_an_edge_and_a_width(camera: Camera) -> None:
    cfg = GeometryConfig()
    obs = TrailGeometry(cfg, camera).observe(draw_ground_trail(camera, 640, 480, 0.0, 0.0), 0.0)
    assert one_edge_measurement(obs, "left", 0.0, cfg) is None
    assert one_edge_measurement(obs, "left", float("nan"), cfg) is None
    assert one_edge_measurement(empty_observation(640, 480), "left", 1.0, cfg) is None
    # All trail: both edges are the image border's, so neither measures anything.
    every = TrailGeometry(cfg, camera).observe(np.zeros((480, 640), np.uint8), 0.0)
    assert one_edge_measurement(every, "right", 1.0, cfg) is None
    with pytest.raises(GeometryError, match="side"):
        one_edge_measurement(obs, "middle", 1.0, cfg)
