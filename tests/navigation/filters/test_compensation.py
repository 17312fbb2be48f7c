from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import CompensationConfig, FilterConfig, GeometryConfig, PixelGeometryConfig
from trailnav.errors import ConfigError
from trailnav.navigation.filters import PaperCompensation, PerFramePath
from trailnav.navigation.filters.compensation import attenuation, paper_measurement
from trailnav.navigation.geometry import TrailGeometry, path_at_body
from trailnav.types import TRAVERSABLE, PathEstimate, TrailObservation

from ..conftest import draw_ground_trail


def observe(camera: Camera, offset: float, heading_deg: float = 0.0) -> TrailObservation:
    m = draw_ground_trail(camera, 320, 240, offset, math.radians(heading_deg), trail_width_m=0.8)
    return TrailGeometry(GeometryConfig(), camera).observe(m)


def grass_taken_for_trail(camera: Camera) -> TrailObservation:
    """The paper's failure case: a grass patch right of the trail segmented as trail."""
    m = draw_ground_trail(camera, 320, 240, 0.0, 0.0, trail_width_m=0.8)
    m[40:240, 175:320] = TRAVERSABLE
    return TrailGeometry(GeometryConfig(), camera).observe(m)


@pytest.mark.parametrize("space", ["metric", "pixel"])
def test_single_outlier_moves_paper_estimate_much_less(camera: Camera, space: str) -> None:
    cfg = FilterConfig(kind="paper")
    pixel = PixelGeometryConfig() if space == "pixel" else None
    paper = PaperCompensation(cfg, pixel=pixel)
    learn = PerFramePath(cfg, pixel=pixel)
    good = observe(camera, 0.0)
    for i in range(6):
        a, b = paper.update(good, 0.25 * i), learn.update(good, 0.25 * i)
    # One frame whose trail is 0.6 m off (and turned 20 degrees in metric space): far outside a
    # normal frame's deviation (the attenuation's dead zone is 0.4 m / 0.5 rad; in pixels, 24 px
    # of the bottom row's midpoint per 160 px of width).
    bad = observe(camera, 0.6, -20.0) if space == "metric" else observe(camera, 0.6, 0.0)
    pa, la = paper.update(bad, 1.5), learn.update(bad, 1.5)

    def jump(x: PathEstimate, y: PathEstimate) -> float:
        return abs(x.lateral_offset_m - y.lateral_offset_m) + abs(
            x.heading_error_rad - y.heading_error_rad
        )

    assert jump(la, b) > 0.1  # the outlier really is an outlier
    # Blending alone would give w_new = 0.7; the attenuation cuts it down to the floor.
    assert jump(pa, a) < 0.45 * jump(la, b)
    w1 = paper.last_weights[0]
    assert w1 < cfg.paper.w_new  # attenuated


def test_the_estimate_blends_the_new_frame_with_the_last_estimate(camera: Camera) -> None:
    cfg = FilterConfig(kind="paper", paper=CompensationConfig(w_new=0.6, yaw_w_new=0.7))
    f = PaperCompensation(cfg)
    o1, o2 = observe(camera, 0.0), observe(camera, 0.05)
    e1 = f.update(o1, 0.0)
    assert f.last_weights == (1.0, 0.0, 1.0, 0.0)  # the first frame is taken as is
    e2 = f.update(o2, 0.25)
    w1, w2, w_hat, w = f.last_weights
    assert 0.05 <= w1 <= 0.6 and 0.05 <= w_hat <= 0.7
    m2 = paper_measurement(o2, 2)
    assert m2 is not None
    np.testing.assert_allclose(e2.coeffs, w1 * m2.coeffs + w2 * np.array(e1.coeffs))
    assert e2.heading_error_rad == pytest.approx(w_hat * m2.alpha + w * e1.heading_error_rad)


def test_learning_only_is_the_per_frame_value(camera: Camera) -> None:
    cfg = FilterConfig(kind="none")
    f = PerFramePath(cfg)
    for off in (0.0, 0.2, -0.1):
        obs = observe(camera, off)
        est = f.update(obs, 0.0)
        m = paper_measurement(obs, cfg.paper.poly_order)
        assert m is not None
        g = GeometryConfig()
        want, _, _ = path_at_body(m.coeffs, g.near_m, g.far_m, *m.x_range)
        assert est.valid and est.lateral_offset_m == pytest.approx(want)
        assert est.heading_error_rad == obs.heading_error_rad
        assert est.lateral_offset_m == pytest.approx(off, abs=0.04)


def test_pixel_space_signs_and_scale(camera: Camera) -> None:
    f = PerFramePath(FilterConfig(kind="none"), pixel=PixelGeometryConfig(pixel_offset_scale_m=0.5))
    centred = f.update(observe(camera, 0.0), 0.0)
    assert abs(centred.lateral_offset_m) < 0.01 and abs(centred.heading_error_rad) < 0.01
    assert centred.curvature_1_m == 0.0
    left = f.update(observe(camera, 0.25), 0.0)
    assert left.lateral_offset_m > 0.05  # left + in pixel space too
    turning_left = f.update(observe(camera, -0.6 * math.tan(0.3), math.degrees(0.3)), 0.0)
    assert turning_left.heading_error_rad > 0  # the paper's pixel yaw, sign flipped to REP 103


def test_hold_then_invalid_without_observations(camera: Camera) -> None:
    cfg = FilterConfig(kind="paper", paper=CompensationConfig(max_hold_s=0.6))
    paper, learn = PaperCompensation(cfg), PerFramePath(cfg)
    obs = observe(camera, 0.1)
    paper.update(obs, 0.0)
    learn.update(obs, 0.0)
    held = paper.update(None, 0.5)
    assert held.valid and not held.accepted
    assert held.lateral_offset_m == pytest.approx(paper.update(None, 0.55).lateral_offset_m)
    assert not paper.update(None, 0.7).valid
    assert not learn.update(None, 0.25).valid
    empty = TrailGeometry(GeometryConfig(), camera).observe(np.ones((240, 320), np.uint8))
    assert not learn.update(empty, 0.5).valid
    # After the hold ran out, the next observation restarts the blend from scratch.
    e = paper.update(observe(camera, -0.2), 1.0)
    assert e.valid and e.lateral_offset_m == pytest.approx(-0.2, abs=0.04)


def test_mirror_pixel_space(camera: Camera) -> None:
    cfg, pixel = FilterConfig(kind="paper"), PixelGeometryConfig()
    m = draw_ground_trail(camera, 320, 240, 0.15, 0.1, trail_width_m=0.8)
    geo = TrailGeometry(GeometryConfig(), camera)
    a = PaperCompensation(cfg, pixel=pixel).update(geo.observe(m), 0.0)
    flipped = geo.observe(np.ascontiguousarray(np.fliplr(m)))
    b = PaperCompensation(cfg, pixel=pixel).update(flipped, 0.0)
    assert b.lateral_offset_m == pytest.approx(-a.lateral_offset_m, abs=1e-12)
    assert b.heading_error_rad == pytest.approx(-a.heading_error_rad, abs=1e-12)


def test_attenuation() -> None:
    assert attenuation(0.0, 1.0, 0.0, 1.0) == 1.0
    assert attenuation(0.9, 1.0, 0.0, 1.0) == 1.0  # a normal frame: full weight
    assert attenuation(1.0, 1.0, 1.0, 1.0) == pytest.approx(0.5)
    assert attenuation(10.0, 1.0, 0.0, 1.0) == pytest.approx(0.01)
    assert attenuation(3.0, 1.0, 0.0, 1.0) < attenuation(2.0, 1.0, 0.0, 1.0) < 1.0


def test_exception_bad_config() -> None:
    with pytest.raises(ConfigError, match="w_new"):
        PaperCompensation(FilterConfig(paper=CompensationConfig(w_new=1.5)))
    with pytest.raises(ConfigError, match="history"):
        PaperCompensation(FilterConfig(paper=replace(CompensationConfig(), history=0)))
    with pytest.raises(ConfigError, match="sigma_yaw_rad"):
        PaperCompensation(FilterConfig(paper=CompensationConfig(sigma_yaw_rad=0.0)))


def test_an_outlier_first_after_a_reset_does_not_lock_out_the_trail(camera: Camera) -> None:
    cfg = FilterConfig(kind="paper")
    paper = PaperCompensation(cfg)
    paper.update(observe(camera, 0.35, -12.0), 0.0)  # the very first frame is the outlier
    good = observe(camera, 0.0)
    for i in range(1, 6):
        est = paper.update(good, 0.25 * i)
    # plain blending while there is no history to judge by: 0.3 ** 5 of the outlier is left
    assert abs(est.lateral_offset_m) < 0.02 and abs(est.heading_error_rad) < 0.02


def test_a_real_jump_moves_the_estimate_on_its_first_frame(camera: Camera) -> None:
    # Without the robot's motion in its prediction, an estimate the attenuation holds still goes
    # stale while the robot walks on; so even a frame far outside the dead zone keeps at least
    # min_weight of the weight, and a persistent change is taken over in a few frames.
    cfg = FilterConfig(kind="paper")
    paper = PaperCompensation(cfg)
    before = observe(camera, 0.0)
    for i in range(6):
        est0 = paper.update(before, 0.25 * i)
    after = observe(camera, 0.7)  # the trail really is 0.7 m to the left now
    target = PerFramePath(cfg).update(after, 0.0).lateral_offset_m
    step = target - est0.lateral_offset_m
    est1 = paper.update(after, 1.5)
    assert paper.last_weights[0] == pytest.approx(cfg.paper.min_weight)  # attenuated to the floor
    moved = (est1.lateral_offset_m - est0.lateral_offset_m) / step
    assert cfg.paper.min_weight - 0.02 <= moved < cfg.paper.w_new
    for i in range(2, 6):
        est = paper.update(after, 1.25 + 0.25 * i)
    assert abs(est.lateral_offset_m - target) < 0.05 * abs(step)
