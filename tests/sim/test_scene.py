from dataclasses import replace

import numpy as np
import pytest

from trailnav.errors import ConfigError, SimError
from trailnav.sim.config import SceneConfig, TrailConfig
from trailnav.sim.scene import CITY_TRAIL, CITYSCAPES_IDS, build_scene
from trailnav.sim.trail import Trail

FAST = SceneConfig(resolution_m_px=0.05, margin_m=6.0)


@pytest.fixture(scope="module")
def trail() -> Trail:
    return Trail(TrailConfig(length_m=18.0), seed=2)


@pytest.fixture(scope="module")
def rgb_scene(trail: Trail):
    return build_scene(trail, FAST, seed=5, rgb=True)


def test_same_seed_same_scene_different_seed_differs(trail: Trail, rgb_scene) -> None:
    again = build_scene(trail, FAST, seed=5, rgb=True)
    np.testing.assert_array_equal(rgb_scene.ground_rgb, again.ground_rgb)
    assert [(o.kind, o.x_m, o.y_m) for o in rgb_scene.occluders] == [
        (o.kind, o.x_m, o.y_m) for o in again.occluders
    ]
    other = build_scene(trail, FAST, seed=6, rgb=True)
    assert not np.array_equal(rgb_scene.ground_rgb, other.ground_rgb)


def test_label_only_scene_has_the_same_geometry(trail: Trail, rgb_scene) -> None:
    lab = build_scene(trail, FAST, seed=5, rgb=False)
    assert lab.ground_rgb is None and lab.look is None and not lab.has_rgb
    np.testing.assert_array_equal(lab.ground_trav, rgb_scene.ground_trav)
    assert len(lab.occluders) == len(rgb_scene.occluders) > 0
    for a, b in zip(lab.occluders, rgb_scene.occluders, strict=True):
        assert (a.kind, a.x_m, a.y_m) == (b.kind, b.x_m, b.y_m)
        np.testing.assert_array_equal(a.alpha, b.alpha)
        assert b.rgb is not None and b.rgb.shape[:2] == b.alpha.shape


def test_ground_class_matches_the_trail_polygon(trail: Trail) -> None:
    scene = build_scene(trail, replace(FAST, trail_coloured_grass=False), seed=1, rgb=False)
    rng = np.random.default_rng(0)
    s = rng.uniform(0.5, trail.length_m - 0.5, 400)
    lat = rng.uniform(-1.5, 1.5, 400)
    pts = np.array([trail.pose_at(a, b)[:2] for a, b in zip(s, lat, strict=True)])
    pr = trail.project(pts[:, 0], pts[:, 1])
    gap = np.minimum(pr.half_width_left_m - pr.lateral_m, pr.lateral_m + pr.half_width_right_m)
    clear = np.abs(gap) > 2 * scene.res_m  # away from the edge by two raster cells
    inside = trail.contains(pts[:, 0], pts[:, 1])
    cls = scene.ground_class(pts[:, 0], pts[:, 1])
    assert clear.sum() > 300
    np.testing.assert_array_equal(cls[clear], np.where(inside[clear], 0, 1))


def test_objects_stand_beside_the_trail_not_on_it(trail: Trail, rgb_scene) -> None:
    xy = np.array([[o.x_m, o.y_m] for o in rgb_scene.occluders])
    pr = trail.project(xy[:, 0], xy[:, 1])
    side = np.where(pr.lateral_m > 0, pr.half_width_left_m, pr.half_width_right_m)
    half = np.array([o.width_m / 2 for o in rgb_scene.occluders])
    assert np.all(np.abs(pr.lateral_m) - side >= half)
    assert {o.kind for o in rgb_scene.occluders} >= {"bush", "tree"}


def test_trail_coloured_grass_is_untraversable_but_looks_like_trail(trail: Trail) -> None:
    cfg = replace(FAST, grass_patch_rate_per_m=0.4, shadows=False, lighting_variation=0.0)
    on = build_scene(trail, cfg, seed=3, rgb=True)
    off = build_scene(trail, replace(cfg, trail_coloured_grass=False), seed=3, rgb=True)
    assert np.all(on.ground_trav <= off.ground_trav)  # patches only remove traversable area
    changed = (on.ground_rgb[..., :3].astype(int) - off.ground_rgb[..., :3]).any(-1)
    patch = changed & (on.ground_trav < 128) & (off.ground_trav == 0)
    assert patch.sum() > 100
    rgb = on.ground_rgb[..., :3].astype(float)
    trail_mean = rgb[on.ground_trav == 255].mean(0)
    grass_mean = rgb[(off.ground_trav == 0) & ~changed].mean(0)
    patch_mean = rgb[patch].mean(0)
    assert np.linalg.norm(patch_mean - trail_mean) < np.linalg.norm(patch_mean - grass_mean)


def test_shadows_darken_colours_only(trail: Trail) -> None:
    cfg = replace(FAST, shadow_rate_per_m=0.5, lighting_variation=0.0)
    sh = build_scene(trail, cfg, seed=4, rgb=True)
    no = build_scene(trail, replace(cfg, shadows=False), seed=4, rgb=True)
    np.testing.assert_array_equal(sh.ground_trav, no.ground_trav)
    on_trail = sh.ground_trav == 255
    assert sh.ground_rgb[on_trail, :3].mean() < no.ground_rgb[on_trail, :3].mean() - 2


def test_city_street_has_road_sidewalk_buildings() -> None:
    street = Trail(CITY_TRAIL, seed=1)
    cfg = SceneConfig(domain="city", resolution_m_px=0.1)
    city = build_scene(street, cfg, seed=1, rgb=False)
    assert city.ground_ids is not None and city.ground_trav is None
    x, y, _ = street.pose_at(30.0)
    assert int(city.ground_class(x, y)) == 0
    ids = set(np.unique(city.ground_ids).tolist())
    assert {CITYSCAPES_IDS["road"], CITYSCAPES_IDS["sidewalk"]} <= ids
    kinds = {o.kind for o in city.occluders}
    assert {"building", "car"} <= kinds


def test_exception(trail: Trail) -> None:
    with pytest.raises(ConfigError, match="^domain: "):
        build_scene(trail, SceneConfig(domain="moon"), seed=0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="^resolution_m_px: "):
        build_scene(trail, SceneConfig(resolution_m_px=0.0), seed=0)
    with pytest.raises(SimError, match="seed"):
        build_scene(trail, FAST, seed=-3)
    with pytest.raises(SimError, match="curvature"):
        build_scene(Trail(TrailConfig(length_m=30.0), seed=0), SceneConfig(domain="city"), seed=0)
