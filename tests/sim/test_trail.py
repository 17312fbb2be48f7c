import math

import numpy as np
import pytest

from trailnav.errors import ConfigError, SimError
from trailnav.sim.config import TrailConfig
from trailnav.sim.trail import Trail


@pytest.fixture(scope="module")
def trail() -> Trail:
    return Trail(TrailConfig(length_m=40.0), seed=7)


def test_same_seed_same_trail_and_different_seeds_differ() -> None:
    a = Trail(TrailConfig(length_m=30.0), seed=3)
    b = Trail(TrailConfig(length_m=30.0), seed=3)
    c = Trail(TrailConfig(length_m=30.0), seed=4)
    np.testing.assert_array_equal(a.xy, b.xy)
    np.testing.assert_array_equal(a.half_width_left_m, b.half_width_left_m)
    assert not np.allclose(a.xy, c.xy)


@pytest.mark.parametrize("seed", range(6))
def test_curvature_and_width_bounded_along_the_whole_trail(seed: int) -> None:
    cfg = TrailConfig(length_m=60.0)
    t = Trail(cfg, seed=seed)
    assert np.all(np.abs(t.curvature_1_m) <= cfg.max_curvature_1_m)
    # the geometric curvature of the sampled centreline matches the profile
    d_heading = np.diff(np.unwrap(np.arctan2(*np.diff(t.xy, axis=0).T[::-1])))
    assert np.all(np.abs(d_heading) / t.step_m <= cfg.max_curvature_1_m + 1e-6)
    total = t.half_width_left_m + t.half_width_right_m
    assert total.min() >= cfg.min_width_m - 1e-9
    assert total.max() <= cfg.max_width_m + 1e-9
    assert t.width_m.max() - t.width_m.min() > 0.1  # it does vary
    # arc length is the sum of the steps
    assert np.sum(np.hypot(*np.diff(t.xy, axis=0).T)) == pytest.approx(cfg.length_m, rel=1e-3)


def test_start_pose_points_along_the_trail(trail: Trail) -> None:
    x, y, yaw = trail.start_pose()
    assert (x, y) == pytest.approx(tuple(trail.xy[0]))
    ahead = trail.xy[20] - trail.xy[0]
    assert math.atan2(ahead[1], ahead[0]) == pytest.approx(yaw, abs=0.05)


def test_project_centreline_and_edges_with_sign(trail: Trail) -> None:
    s = np.array([3.0, 12.5, 25.0, 37.0])
    for si in s:
        x, y, yaw = trail.pose_at(si)
        pr = trail.project(x, y)
        assert float(pr.s_m) == pytest.approx(si, abs=0.01)
        assert float(pr.lateral_m) == pytest.approx(0.0, abs=1e-3)
        assert float(pr.heading_rad) == pytest.approx(yaw, abs=1e-3)
        wl, wr = float(pr.half_width_left_m), float(pr.half_width_right_m)
        # left edge is +w_left, right edge -w_right
        xl, yl, _ = trail.pose_at(si, wl)
        xr, yr, _ = trail.pose_at(si, -wr)
        assert float(trail.project(xl, yl).lateral_m) == pytest.approx(wl, abs=0.02)
        assert float(trail.project(xr, yr).lateral_m) == pytest.approx(-wr, abs=0.02)
        # "left" is counter-clockwise of the heading
        xp, yp = x - 0.3 * math.sin(yaw), y + 0.3 * math.cos(yaw)
        assert float(trail.project(xp, yp).lateral_m) > 0


def test_project_vectorised_and_hint_agree(trail: Trail) -> None:
    rng = np.random.default_rng(0)
    s = rng.uniform(0.5, 39.5, 200)
    lat = rng.uniform(-1.5, 1.5, 200)
    pts = np.array([trail.pose_at(a, b)[:2] for a, b in zip(s, lat, strict=True)])
    pr = trail.project(pts[:, 0], pts[:, 1])
    assert pr.s_m.shape == (200,)
    np.testing.assert_allclose(pr.lateral_m, lat, atol=0.02)
    for i in range(0, 200, 25):
        ph = trail.project(pts[i, 0], pts[i, 1], s_hint=float(s[i]) + 1.0)
        assert float(ph.s_m) == pytest.approx(float(pr.s_m[i]), abs=1e-9)
    # a wrong hint far away falls back to the global search
    far = trail.project(pts[0, 0], pts[0, 1], s_hint=float(s[0]) + 20.0)
    assert float(far.s_m) == pytest.approx(float(pr.s_m[0]), abs=1e-9)


def test_contains_inside_outside_and_ends(trail: Trail) -> None:
    x, y, yaw = trail.pose_at(20.0)
    assert bool(trail.contains(x, y))
    wl = float(trail.project(x, y).half_width_left_m)
    xo, yo, _ = trail.pose_at(20.0, wl + 0.2)
    assert not bool(trail.contains(xo, yo))
    # behind the start cap
    x0, y0, yaw0 = trail.start_pose()
    assert not bool(trail.contains(x0 - 0.5 * math.cos(yaw0), y0 - 0.5 * math.sin(yaw0)))
    assert trail.end_reached(trail.length_m - 0.1)
    assert not trail.end_reached(trail.length_m / 2)


def test_exception() -> None:
    with pytest.raises(ConfigError, match="^length_m: "):
        Trail(TrailConfig(length_m=-1.0))
    with pytest.raises(ConfigError, match="^length_m: "):
        Trail(TrailConfig(length_m=float("nan")))
    with pytest.raises(ConfigError, match="^min_width_m: "):
        Trail(TrailConfig(min_width_m=3.0, max_width_m=1.0))
    with pytest.raises(SimError, match="seed"):
        Trail(seed=-1)
    t = Trail(TrailConfig(length_m=10.0))
    with pytest.raises(SimError, match="finite"):
        t.project(float("nan"), 0.0)


def test_half_width_at_reads_the_side_asked_for() -> None:
    trail = Trail(seed=3)
    i = len(trail.s_m) // 2
    s = float(trail.s_m[i])
    assert trail.half_width_at(s, 1.0) == pytest.approx(trail.half_width_left_m[i])
    assert trail.half_width_at(s, -1.0) == pytest.approx(trail.half_width_right_m[i])
    # the ragged edges differ, so the two sides are told apart somewhere along the trail
    assert any(
        trail.half_width_at(float(t), 1.0) != trail.half_width_at(float(t), -1.0)
        for t in trail.s_m[::10]
    )
