from __future__ import annotations

import math

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import GeometryConfig, NavigationConfig
from trailnav.errors import ConfigError, GeometryError
from trailnav.navigation.geometry import (
    TrailGeometry,
    find_runs,
    fit_path,
    paper_yaw,
    path_at_body,
    sample_grid,
    subsample,
    validate_class_map,
)
from trailnav.types import TRAVERSABLE

from .conftest import draw_ground_trail

# Tiny maps: every column and every row sampled, single-pixel runs allowed.
TINY = GeometryConfig(
    downsample_width_px=160, row_step_px=1, min_run_width_px=1, join_tolerance_px=1, min_rows=2
)


def tiny(rows: list[str]) -> np.ndarray:
    """'.' trail (0), 'g' grass (1), 's' sky (2), '?' ignore (255); top row first."""
    lut = {".": 0, "g": 1, "s": 2, "?": 255}
    return np.array([[lut[c] for c in r] for r in rows], dtype=np.uint8)


def test_smoke_tiny_map_tracks_runs(camera: Camera) -> None:
    m = tiny(
        [
            "gggg..gg",
            "ggg..ggg",
            "ggg..ggg",
            "gg...ggg",
            "gg....gg",
            "g.....gg",
        ]
    )
    obs = TrailGeometry(TINY, camera).observe(m)
    assert obs.found
    np.testing.assert_array_equal(obs.rows_v, [5, 4, 3, 2, 1, 0])
    # Edges half-way between the last grass sample and the first trail sample.
    np.testing.assert_allclose(obs.left_u, [0.5, 1.5, 1.5, 2.5, 2.5, 3.5])
    np.testing.assert_allclose(obs.right_u, [5.5, 5.5, 4.5, 4.5, 4.5, 5.5])
    np.testing.assert_allclose(obs.mid_u, (obs.left_u + obs.right_u) / 2)
    assert obs.start_px == (3.0, 5.0)
    assert not obs.left_at_border.any() and not obs.right_at_border.any()


def test_blob_beside_trail_is_not_picked(camera: Camera) -> None:
    # A trail-coloured blob on the right, not connected to the trail, in rows 1-3.
    m = tiny(
        [
            "g..ggggg",
            "g..gg..g",
            "g..gg..g",
            "g..gg..g",
            "g..ggggg",
            "g..ggggg",
        ]
    )
    obs = TrailGeometry(TINY, camera).observe(m)
    assert obs.rows_v.size == 6
    assert np.all(obs.right_u < 4.0)
    np.testing.assert_allclose(obs.mid_u, 1.5)


def test_start_run_nearest_centre_and_largest_overlap(camera: Camera) -> None:
    m = tiny(
        [
            "g.....gg",  # one wide run overlapping both
            "..g...gg",  # the run overlapping the trail most wins
            "gg..gg..",
            "gg..gg..",  # start: the run containing the centre column (3.5) is 2-3
        ]
    )
    obs = TrailGeometry(TINY, camera).observe(m)
    np.testing.assert_allclose(obs.left_u[:3], [1.5, 1.5, 2.5])
    np.testing.assert_allclose(obs.right_u[:3], [3.5, 3.5, 5.5])


def test_mirror_symmetric_fork_stops_tracking(camera: Camera) -> None:
    m = tiny(
        [
            "g..gg..g",
            "g..gg..g",
            "gg....gg",
            "gg....gg",
        ]
    )
    obs = TrailGeometry(TINY, camera).observe(m)
    assert obs.rows_v.tolist() == [3, 2]  # the fork is not resolved towards one side


def test_border_marking_and_weights(camera: Camera) -> None:
    m = tiny(
        [
            "gg...ggg",
            "gg...ggg",
            "g.....gg",
            "......gg",
            "......gg",
            "........",
        ]
    )
    cfg = GeometryConfig(
        downsample_width_px=160, row_step_px=1, min_run_width_px=1, min_rows=2, max_range_m=50
    )
    obs = TrailGeometry(cfg, camera).observe(m)
    assert obs.left_at_border.tolist() == [True, True, True, False, False, False]
    assert obs.right_at_border.tolist() == [True, False, False, False, False, False]
    assert obs.left_u[0] == 0.0 and obs.right_u[0] == 7.0
    # Bottom row cut by both borders: no centre information. Rows cut by one border weigh less.
    assert obs.weights[0] == 0.0
    assert np.all(obs.weights[1:3] < obs.weights[3:5].min())


def test_edge_jump_flagged(camera: Camera) -> None:
    m = tiny(
        [
            "gg..gggggggggggg",
            "gg..gggggggggggg",
            "gg...........ggg",  # something trail-coloured joins the trail on the right
            "gg..gggggggggggg",
            "gg..gggggggggggg",
            "gg..gggggggggggg",
        ]
    )
    obs = TrailGeometry(TINY, camera).observe(m)
    assert obs.edge_consistent.tolist() == [True, True, True, False, False, True]


def test_straight_centred_trail_zero_offset_and_heading(camera: Camera) -> None:
    m = draw_ground_trail(camera, 640, 480, 0.0, 0.0)
    obs = TrailGeometry(GeometryConfig(), camera).observe(m)
    assert obs.found
    assert abs(obs.lateral_offset_m) < 0.01
    assert abs(obs.heading_error_rad) < math.radians(0.5)
    assert abs(obs.yaw_pixel_rad) < 1e-2 and abs(obs.yaw_metric_rad) < 1e-2
    assert obs.confidence > 0.3


@pytest.mark.parametrize(
    ("offset_m", "heading_deg", "curvature"),
    [
        (0.3, 0.0, 0.0),
        (-0.25, 0.0, 0.0),
        (0.0, 12.0, 0.0),
        (0.15, -8.0, 0.0),
        (-0.2, 5.0, 0.0),
        (0.1, 0.0, 0.15),
        (0.0, -5.0, -0.2),
    ],
)
@pytest.mark.parametrize(("w", "h"), [(640, 480), (320, 240)])
def test_metric_geometry_recovers_projected_ground_trail(
    camera: Camera, offset_m: float, heading_deg: float, curvature: float, w: int, h: int
) -> None:
    # The key test: a trail drawn on the ground and projected through the camera.
    psi = math.radians(heading_deg)
    m = draw_ground_trail(camera, w, h, offset_m, psi, curvature, trail_width_m=0.8)
    cfg = GeometryConfig()
    obs = TrailGeometry(cfg, camera).observe(m)
    assert obs.found
    # Offset and heading are those of the path's chord between near_m and far_m brought back to
    # the body (for a straight trail: exactly the trail's offset and heading).
    truth = np.array([offset_m, math.tan(psi), 0.5 * curvature])
    want_off, want_head, _ = path_at_body(truth, cfg.near_m, cfg.far_m, 0.0, 40.0)
    assert obs.lateral_offset_m == pytest.approx(want_off, abs=0.03)
    assert math.degrees(obs.heading_error_rad) == pytest.approx(math.degrees(want_head), abs=2.0)
    if curvature == 0.0:
        assert want_off == pytest.approx(offset_m) and want_head == pytest.approx(psi)
    if curvature == 0.0:
        assert abs(obs.curvature_1_m) < 0.05
    else:
        assert obs.curvature_1_m * curvature > 0  # the turn's direction is right
    if heading_deg == 0.0 and curvature == 0.0:
        assert abs(obs.yaw_metric_rad) < math.radians(2.0)
    # Pixel outputs are in the coordinates of the input map.
    assert obs.image_width == w and obs.image_height == h
    assert np.all((obs.left_u >= 0) & (obs.right_u <= w - 1))
    assert obs.rows_v[0] == h - 1


def test_trail_left_in_image_positive_offset_and_paper_yaw_sign(camera: Camera) -> None:
    # A parallel trail left of the robot: offset positive (REP 103, left +). In the image its
    # midpoints run from the left towards the vanishing point at the centre, so the paper's
    # pixel yaw (x right, rows counted upwards) is positive: it leads to the right of the image.
    obs = TrailGeometry(GeometryConfig(), camera).observe(
        draw_ground_trail(camera, 640, 480, 0.4, 0.0, trail_width_m=0.6)
    )
    assert obs.lateral_offset_m > 0.3
    assert obs.yaw_pixel_rad > 0
    # A trail that starts in front of the robot and leads to the left leads left in the image
    # too: negative pixel yaw, positive metric yaw and heading.
    psi = math.radians(20)
    obs = TrailGeometry(GeometryConfig(), camera).observe(
        draw_ground_trail(camera, 640, 480, -0.6 * math.tan(psi), psi, trail_width_m=0.6)
    )
    assert obs.yaw_pixel_rad < 0 and obs.yaw_metric_rad > 0 and obs.heading_error_rad > 0


def test_mirrored_map_gives_mirrored_observation(camera: Camera) -> None:
    m = draw_ground_trail(camera, 640, 480, 0.2, math.radians(7), 0.1, trail_width_m=1.2)
    geo = TrailGeometry(GeometryConfig(), camera)
    a = geo.observe(m)
    b = geo.observe(np.ascontiguousarray(np.fliplr(m)))
    np.testing.assert_array_equal(b.mid_u, 639 - a.mid_u)
    np.testing.assert_array_equal(b.left_at_border, a.right_at_border)
    assert b.lateral_offset_m == pytest.approx(-a.lateral_offset_m, abs=1e-12)
    assert b.heading_error_rad == pytest.approx(-a.heading_error_rad, abs=1e-12)
    assert b.curvature_1_m == pytest.approx(-a.curvature_1_m, abs=1e-12)
    assert b.yaw_pixel_rad == pytest.approx(-a.yaw_pixel_rad, abs=1e-12)
    assert b.confidence == a.confidence


def test_views_and_read_only_maps_measure_like_the_plain_map(camera: Camera) -> None:
    # A strided view, a read-only buffer (as a bag message decodes to) and an int64 argmax are
    # what callers hand in; each must give exactly the plain map's observation.
    m = draw_ground_trail(camera, 640, 480, 0.3, math.radians(-12), 0.2, trail_width_m=1.0)
    conf = np.random.default_rng(0).random(m.shape).astype(np.float32)
    geo = TrailGeometry(GeometryConfig(), camera)
    ref = geo.observe(m, confidence=conf)
    frozen = m.copy()
    frozen.flags.writeable = False
    wide = np.zeros((480, 1280), np.uint8)
    wide[:, ::2] = m
    strided = wide[:, ::2]  # a view, not contiguous
    wide_conf = np.zeros((480, 1280), np.float32)
    wide_conf[:, 1::2] = conf
    assert not strided.flags.c_contiguous
    for other in (frozen, strided, m.astype(np.int64)):
        got = geo.observe(other, confidence=wide_conf[:, 1::2])
        for name in ("mid_u", "weights", "mid_body_m", "edges_body_m", "edge_valid"):
            np.testing.assert_array_equal(getattr(got, name), getattr(ref, name))
        assert (got.lateral_offset_m, got.heading_error_rad, got.confidence) == (
            ref.lateral_offset_m,
            ref.heading_error_rad,
            ref.confidence,
        )


def test_confidence_map_lowers_confidence(camera: Camera) -> None:
    m = draw_ground_trail(camera, 320, 240, 0.0, 0.0, trail_width_m=0.6)
    geo = TrailGeometry(GeometryConfig(), camera)
    full = geo.observe(m, confidence=np.ones(m.shape, np.float32)).confidence
    sure = geo.observe(m, confidence=np.full(m.shape, 0.8, np.float32)).confidence
    assert sure == pytest.approx(0.8 * full)
    # Below full_pixel_confidence (0.7) the plausibility falls, to 0 at 0.5 (chance: 1/3).
    unsure = geo.observe(m, confidence=np.full(m.shape, 0.6, np.float32))
    assert unsure.confidence == pytest.approx(0.6 * full)
    assert unsure.plausibility == pytest.approx(0.5)
    assert "pixel confidence 0.60" in unsure.implausible
    assert geo.observe(m, confidence=np.full(m.shape, 0.5, np.float32)).plausibility == 0.0
    assert geo.observe(m, confidence=np.full(m.shape, 0.8, np.float32)).plausibility == 1.0
    assert geo.observe(m).confidence == pytest.approx(full)


def test_exception_bad_inputs(camera: Camera) -> None:
    geo = TrailGeometry(GeometryConfig(), camera)
    good = np.zeros((48, 64), np.uint8)
    with pytest.raises(GeometryError, match="integer dtype"):
        geo.observe(good.astype(np.float32))
    with pytest.raises(GeometryError, match="integer dtype"):
        geo.observe(good.astype(bool))
    with pytest.raises(GeometryError, match="2-D"):
        geo.observe(np.zeros((48, 64, 3), np.uint8))
    bad = good.copy()
    bad[3, 4] = 7
    with pytest.raises(GeometryError, match=r"\[7\]"):
        geo.observe(bad)
    with pytest.raises(GeometryError, match="not a class id"):
        geo.observe(np.full((4, 4), -1, np.int64))
    with pytest.raises(GeometryError, match="2x2"):
        geo.observe(np.zeros((1, 10), np.uint8))
    with pytest.raises(GeometryError, match="numpy array"):
        geo.observe([[0, 1], [1, 0]])  # type: ignore[arg-type]
    with pytest.raises(GeometryError, match="confidence"):
        geo.observe(good, confidence=np.ones((10, 10)))
    # Other integer dtypes with valid values are accepted (an argmax gives int64).
    assert validate_class_map(good.astype(np.int64)).dtype == np.uint8
    ignore = good.copy()
    ignore[0, 0] = 255
    validate_class_map(ignore)


def test_exception_bad_config(camera: Camera) -> None:
    with pytest.raises(ConfigError, match="row_step_px"):
        TrailGeometry(GeometryConfig(row_step_px=0), camera)
    with pytest.raises(ConfigError, match="max_range_m"):
        TrailGeometry(GeometryConfig(max_range_m=-1.0), camera)


def test_empty_map_not_found_without_nan(camera: Camera) -> None:
    geo = TrailGeometry(GeometryConfig(), camera)
    for fill in (1, 2, 255):
        obs = geo.observe(np.full((480, 640), fill, np.uint8))
        assert not obs.found and obs.confidence == 0.0
        assert obs.rows_v.size == 0 and obs.mid_body_m.shape == (0, 2) and obs.start_px is None
        for v in (
            obs.lateral_offset_m,
            obs.heading_error_rad,
            obs.curvature_1_m,
            obs.yaw_pixel_rad,
            obs.yaw_metric_rad,
        ):
            assert v == 0.0


def test_all_trail_map_found_at_border_low_confidence(camera: Camera) -> None:
    obs = TrailGeometry(GeometryConfig(), camera).observe(np.zeros((480, 640), np.uint8))
    assert obs.found
    assert obs.left_at_border.all() and obs.right_at_border.all()
    assert obs.confidence < 0.05
    assert obs.lateral_offset_m == pytest.approx(0.0, abs=1e-9)
    assert np.isfinite(obs.mid_body_m).all() and np.isfinite(obs.weights).all()


def test_a_trail_wider_than_the_near_view_keeps_its_confidence(camera: Camera) -> None:
    """A 2.2 m trail runs off both image borders near the robot, as it must; its far edges
    measure it. Those rows do not count against the confidence (the controller walks at full
    speed above ``min_confidence``), while the same rows cut where the trail would fit in the
    view do, and a map that is trail everywhere stays near zero (above)."""
    geo = TrailGeometry(GeometryConfig(), camera)
    wide = draw_ground_trail(camera, 640, 480, 0.0, 0.0, 0.0, 2.2)
    obs = geo.observe(wide, 0.0, np.full(wide.shape, 0.9))
    both = obs.left_at_border & obs.right_at_border
    assert both.mean() > 0.3  # the near rows see no edge
    assert obs.confidence >= NavigationConfig().controller.min_confidence
    narrow = draw_ground_trail(camera, 640, 480, 0.0, 0.0, 0.0, 0.8)
    assert geo.observe(narrow, 0.0, np.full(narrow.shape, 0.9)).confidence > 0.5


def test_sample_grid_symmetric() -> None:
    for w in (2, 3, 8, 63, 64, 320, 321, 640, 1280):
        cols, rows, stride = sample_grid(w, 10, 160, 2)
        np.testing.assert_array_equal(w - 1 - cols[::-1], cols)
        assert np.all(np.diff(cols) > 0) and cols[0] >= 0 and cols[-1] <= w - 1
        assert rows[0] == 9 and np.all(np.diff(rows) == -2 * stride)
        assert abs(cols.size - w / stride) <= 2.0
    assert sample_grid(640, 480, 160, 2)[2] == 4


def test_subsample_and_find_runs_agree_with_a_plain_scan() -> None:
    rng = np.random.default_rng(3)
    for w, h in ((2, 5), (9, 7), (64, 48), (321, 40), (640, 480)):
        m = rng.choice(np.array([0, 1, 2], np.uint8), size=(h, w), p=[0.6, 0.3, 0.1])
        cols, _, stride = sample_grid(w, h, 160, 2)
        step = 2 * stride
        grid = subsample(m, cols, step)
        np.testing.assert_array_equal(grid, m[::-1][::step][:, cols])
        trav = grid == TRAVERSABLE
        for min_width in (1, 2, 3):
            runs = find_runs(trav, min_width)
            for k, row in enumerate(trav.tolist()):
                expected, j = [], 0
                while j < len(row):
                    if row[j]:
                        start = j
                        while j < len(row) and row[j]:
                            j += 1
                        if j - start >= min_width:
                            expected.append((start, j))
                    else:
                        j += 1
                lo, hi = runs.row_start[k], runs.row_start[k + 1]
                assert list(zip(runs.start[lo:hi], runs.end[lo:hi], strict=True)) == expected
    # Columns that are not two regular halves (here: one column) fall back to indexing.
    m = rng.integers(0, 3, (6, 5)).astype(np.uint8)
    np.testing.assert_array_equal(subsample(m, np.array([2]), 1), m[::-1][:, [2]])


def test_paper_yaw_and_fit_path() -> None:
    assert paper_yaw(np.array([0.0, 1.0]), np.array([0.0, 1.0])) == pytest.approx(math.pi / 4)
    assert paper_yaw(np.array([5.0]), np.array([1.0])) == 0.0
    x = np.linspace(0.5, 5.0, 20)
    y = 0.1 - 0.2 * x + 0.05 * x * x
    np.testing.assert_allclose(fit_path(x, y, np.ones_like(x), 2), [0.1, -0.2, 0.05], atol=1e-9)
    # Few points: lower order, zero-padded.
    c = fit_path(np.array([1.0, 2.0]), np.array([1.0, 3.0]), np.ones(2), 2)
    np.testing.assert_allclose(c, [-1.0, 2.0, 0.0], atol=1e-9)
    assert fit_path(np.zeros(0), np.zeros(0), np.zeros(0), 2).size == 0


def test_fit_path_short_far_stretch_any_order_and_degenerate_yaw() -> None:
    # A short stretch far ahead (a sharp bend seen over 0.2 m at 3 m) is fitted as exactly as a
    # general least-squares solver does it.
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(3.0, 3.2, 12))
    y = 0.3 + 0.4 * x - 0.2 * x * x + rng.normal(0.0, 1e-3, x.size)
    w = rng.uniform(0.2, 1.0, x.size)
    ref = np.polynomial.polynomial.polyfit(x, y, 2, w=np.sqrt(w))
    got = fit_path(x, y, w, 2)
    xs = np.linspace(3.0, 3.2, 5)
    np.testing.assert_allclose(
        np.polynomial.polynomial.polyval(xs, got),
        np.polynomial.polynomial.polyval(xs, ref),
        atol=1e-7,
    )
    # Orders above the closed-form solve still work (the general path).
    x8 = np.linspace(0.5, 4.0, 40)
    c8 = fit_path(x8, 0.2 + 0.1 * x8, np.ones_like(x8), 8)
    assert c8.shape == (9,)
    np.testing.assert_allclose(np.polynomial.polynomial.polyval(x8, c8), 0.2 + 0.1 * x8, atol=1e-6)
    # All points equal: no direction, yaw 0 (not +-pi from rounding).
    assert paper_yaw(np.zeros(7), np.full(7, 0.1)) == 0.0
    assert paper_yaw(np.full(7, 0.1), np.full(7, 0.1)) == 0.0


def widened_right(camera: Camera) -> np.ndarray:
    """A 1 m trail centred 0.1 m left, with grass along its right edge taken for trail.

    The false part is a second, overlapping trail 0.8 m further right: the union runs from
    y = +0.6 (the real left edge) to y = -1.2, so the midline sits 0.4 m right of the centre.
    """
    real = draw_ground_trail(camera, 640, 480, 0.1, 0.0)
    false = draw_ground_trail(camera, 640, 480, -0.7, 0.0)
    return np.where(false == TRAVERSABLE, false, real)
