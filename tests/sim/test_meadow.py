"""Meadow and forest trails, ground without a trail, views from beside the trail, asset splits."""

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import replace

import cv2
import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.errors import ConfigError
from trailnav.sim import photo as ph
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig
from trailnav.sim.dataset import GenerateConfig, generate
from trailnav.sim.meadow import side_trails
from trailnav.sim.plans import _scene_plan
from trailnav.sim.preview import MEADOW_CASES, render_meadow_preview
from trailnav.sim.renderer import Renderer
from trailnav.sim.scene import build_scene
from trailnav.sim.trail import Trail
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE

FAST = SceneConfig(margin_m=5.0, occluders=False, trail_coloured_grass=False)
NARROW = TrailConfig(length_m=14.0, min_width_m=0.3, max_width_m=0.5, raggedness_m=0.03)


def _cross_widths(scene, trail, step_m=0.01):
    """Traversable width of the ground on cross-sections every 0.5 m along the trail."""
    lat = np.arange(-1.0, 1.0, step_m)
    widths = []
    for s in np.arange(1.0, trail.length_m - 1.0, 0.5):
        pts = np.array([trail.pose_at(float(s), float(v))[:2] for v in lat])
        widths.append((scene.ground_class(pts[:, 0], pts[:, 1]) == TRAVERSABLE).sum() * step_m)
    return np.array(widths)


def test_grass_over_the_edges_narrows_the_traversable_strip():
    trail = Trail(NARROW, seed=4)
    plain = build_scene(trail, FAST, seed=4, rgb=False)
    grown_cfg = replace(FAST, edge_overgrowth_m=0.1)
    grown = build_scene(trail, grown_cfg, seed=4, rgb=False)
    w_plain, w_grown = _cross_widths(plain, trail), _cross_widths(grown, trail)
    res = plain.res_m
    assert w_plain.max() <= NARROW.max_width_m + 2 * res
    assert np.all(w_grown <= w_plain + 1e-9)  # only ever covers the trail
    assert w_grown.mean() < w_plain.mean() - 0.03  # by a few cm on average
    assert (w_grown > 0.1).mean() > 0.9  # partly covered: a walkable strip stays
    # exact labels: the RGB scene's alpha is the label mask, grass painted where covered
    rgb = build_scene(trail, grown_cfg, seed=4, rgb=True)
    np.testing.assert_array_equal(rgb.ground_trav, grown.ground_trav)
    assert rgb.ground_rgb is not None
    np.testing.assert_array_equal(rgb.ground_rgb[..., 3], grown.ground_trav)


def test_narrow_trail_rendered_width_is_within_its_configured_width():
    trail = Trail(NARROW, seed=1)
    cfg = replace(FAST, look="photo", edge_overgrowth_m=0.08, natural_surfaces=True)
    scene = build_scene(trail, cfg, seed=1, rgb=True)
    cam = Camera.from_config(CameraConfig(height_m=0.5, pitch_deg=25.0))
    r = Renderer(scene, cam, RenderConfig(width_px=320, height_px=240))
    frame = r.render(trail.pose_at(3.0), t_s=0.0, speed_m_s=0.0)
    assert frame.image is not None
    seen = 0
    for v in range(150, 240, 10):
        u = np.flatnonzero(frame.labels[v] == TRAVERSABLE)
        if u.size == 0:
            continue
        seen += 1
        pts, ok = frame.camera.pixel_to_ground([u.min() - 0.5, u.max() + 0.5], [v, v])
        assert ok.all()
        assert abs(pts[0, 1] - pts[1, 1]) <= NARROW.max_width_m + 0.03
    assert seen >= 5


def test_two_track_labels_the_whole_corridor_and_paints_grass_between_the_tracks():
    trail = Trail(TrailConfig(length_m=14.0, min_width_m=1.4, max_width_m=1.8), seed=3)
    two = replace(FAST, look="photo", two_track=True, centre_strip_fraction=0.4)
    a = build_scene(trail, two, seed=3, rgb=True)
    b = build_scene(trail, replace(two, two_track=False), seed=3, rgb=True)
    np.testing.assert_array_equal(a.ground_trav, b.ground_trav)  # labels: the corridor
    s = np.arange(1.0, 13.0, 0.1)
    centre = np.array([trail.pose_at(float(v), 0.0)[:2] for v in s])
    track = np.array([trail.pose_at(float(v), 0.5)[:2] for v in s])
    verge = np.array([trail.pose_at(float(v), 1.6)[:2] for v in s])
    assert np.all(a.ground_class(centre[:, 0], centre[:, 1]) == TRAVERSABLE)

    def colour(scene, pts):
        c, r = scene.world_to_raster(pts[:, 0], pts[:, 1])
        rgb = scene.ground_rgb[np.round(r).astype(int), np.round(c).astype(int), :3]
        return rgb.astype(float).mean(0)

    grass, centre_two, centre_one = colour(a, verge), colour(a, centre), colour(b, centre)
    assert np.abs(colour(a, track) - centre_two).sum() > 20  # the strip differs from the tracks
    assert np.abs(centre_two - grass).sum() < np.abs(centre_one - grass).sum()


def test_grass_coloured_trail_is_closer_to_the_grass():
    trail = Trail(NARROW, seed=2)

    def gap(blend):
        sc = build_scene(trail, replace(FAST, look="photo", trail_grass_blend=blend), 2)
        rgb, trav = sc.ground_rgb[..., :3].astype(float), sc.ground_trav
        return np.abs(rgb[trav == 255].mean(0) - rgb[trav == 0].mean(0)).sum()

    assert gap(0.9) < 0.4 * gap(0.0)


def test_side_trails_are_traversable_and_free_of_objects():
    trail = Trail(TrailConfig(length_m=20.0, min_width_m=0.5, max_width_m=0.9), seed=6)
    cfg = SceneConfig(margin_m=6.0, trail_coloured_grass=False, side_trails=2)
    scene = build_scene(trail, cfg, seed=6, rgb=False)
    plain = build_scene(trail, replace(cfg, side_trails=0), seed=6, rgb=False)
    sides = side_trails(trail, cfg, 6)
    assert len(sides) == 2
    assert (scene.ground_trav >= 128).sum() > (plain.ground_trav >= 128).sum()
    for st in sides:
        c, r = scene.world_to_raster(st.xy[:, 0], st.xy[:, 1])
        h, w = scene.shape
        inside = (c > 2) & (c < w - 3) & (r > 2) & (r < h - 3)
        assert inside.sum() > 40  # the branch is in the raster
        cls = scene.ground_class(st.xy[inside, 0], st.xy[inside, 1])
        assert np.all(cls == TRAVERSABLE)
        for o in scene.occluders:
            d = np.hypot(st.xy[:, 0] - o.x_m, st.xy[:, 1] - o.y_m).min()
            assert d >= st.max_half_width_m + 0.5 * o.width_m


@pytest.mark.parametrize("look", ["procedural", "photo"])
def test_ground_without_a_trail_has_no_traversable_pixel(look):
    trail = Trail(TrailConfig(length_m=16.0), seed=5)
    cfg = SceneConfig(look=look, no_trail=True, margin_m=6.0)
    scene = build_scene(trail, cfg, seed=5, rgb=True)
    assert not (scene.ground_trav > 0).any()
    cam = Camera.from_config(CameraConfig(height_m=0.6, pitch_deg=5.0))
    r = Renderer(scene, cam, RenderConfig(width_px=160, height_px=120))
    labels_only = Renderer(build_scene(trail, cfg, seed=5, rgb=False), cam, r.cfg)
    for s, yaw in ((2.0, 0.0), (8.0, 0.8), (12.0, -0.5)):
        x, y, h = trail.pose_at(s)
        f = r.render((x, y, h + yaw), t_s=s, speed_m_s=0.5)
        assert not (f.labels == TRAVERSABLE).any()
        assert (f.labels[-20:] == UNTRAVERSABLE).all() and (f.labels == SKY).any()
        g = labels_only.render((x, y, h + yaw), t_s=s, speed_m_s=0.5, rgb=False)
        np.testing.assert_array_equal(f.labels, g.labels)


def test_asset_splits_are_disjoint_and_cover_all():
    for names in (
        ph.panorama_names,
        lambda s: ph.ground_names("grass", s),
        lambda s: ph.ground_names("trail", s),
    ):
        train, held, every = set(names("train")), set(names("heldout")), set(names("all"))
        assert train and held and not train & held and train | held == every
        # a source is never split: no panorama has photos on both sides
        assert not {ph.asset_source(n) for n in train} & {ph.asset_source(n) for n in held}
    assert ph.ground_names("trail", "heldout", natural=True)
    assert ph.ground_names("trail", "train", natural=True)
    assert "kiara_1_dawn" in ph.panorama_names("train")
    assert "rooitou_park" in ph.panorama_names("heldout")
    with pytest.raises(ConfigError, match="assets"):
        SceneConfig(assets="test")  # type: ignore[arg-type]
    trail = Trail(TrailConfig(length_m=8.0), seed=0)
    for split in ("train", "heldout"):
        for seed in range(6):
            sc = build_scene(trail, SceneConfig(look="photo", assets=split), seed, rgb=False)
            assert sc.panorama in ph.panorama_names(split)  # type: ignore[arg-type]


def test_a_site_is_one_place_in_scenes_of_every_seed(monkeypatch):
    used: list[str] = []
    real = ph.ground_photo
    monkeypatch.setattr(ph, "ground_photo", lambda name: used.append(name) or real(name))

    def look(seed: int, site: int | None) -> tuple[str | None, frozenset[str]]:
        used.clear()
        trail = Trail(TrailConfig(length_m=8.0), seed=seed)
        cfg = SceneConfig(look="photo", assets="heldout", site=site, margin_m=3.0)
        sc = build_scene(trail, cfg, seed)
        assert all(ph.asset_split(n) == "heldout" for n in used)
        return sc.panorama, frozenset(used)

    at_site = {look(seed, 3) for seed in range(4)}
    assert len(at_site) == 1  # the same panorama and ground photographs, trails of their own
    assert len({look(seed, None) for seed in range(4)}) > 1
    assert look(0, 4) != look(0, 3)
    with pytest.raises(ConfigError, match="site"):
        SceneConfig(site=-1)
    # trailnav generate --site: every frame of the set is at the site
    plan = _scene_plan(GenerateConfig(look="photo", assets="heldout", site=3), 5)
    assert plan["scene"]["site"] == 3


def test_meadow_plans_are_narrow_or_two_track():
    cfg = GenerateConfig(look="photo", meadow_fraction=1.0)
    plans = [_scene_plan(cfg, k) for k in range(30)]
    assert all(p["meadow"] for p in plans)
    for p in plans:
        t, s = p["trail"], p["scene"]
        lo, hi = (1.2, 2.0) if s["two_track"] else (0.25, 0.6)
        assert lo <= t["min_width_m"] <= t["max_width_m"] <= hi
        assert s["edge_overgrowth_m"] > 0 and s["natural_surfaces"]
    assert 0 < sum(p["scene"]["two_track"] for p in plans) < 20
    assert any(p["scene"]["side_trails"] for p in plans)
    assert any(p["scene"]["trail_grass_blend"] > 0 for p in plans)
    # the trail scenes of a run without meadows are those of a run with meadow_fraction 0
    base = GenerateConfig(look="photo")
    assert _scene_plan(base, 3) == _scene_plan(replace(base, meadow_fraction=0.0), 3)


def test_negative_fraction_and_views_from_beside_the_trail(tmp_path):
    cfg = GenerateConfig(
        n=10,
        seed=2,
        width_px=64,
        height_px=48,
        frames_per_scene=4,
        negative_fraction=0.3,
        off_trail_fraction=1.0,
        min_box_fraction=0.02,
    )
    m = generate(cfg, tmp_path, progress=False)
    frames = m["frames"]
    assert len(frames) == 10
    negative = [f for f in frames if f.get("negative")]
    assert len(negative) == 3
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    plans = {s["scene_index"]: s for s in manifest["scenes"]}
    for f in frames:
        labels = cv2.imread(str(tmp_path / f["label"]), cv2.IMREAD_GRAYSCALE)
        xml = tmp_path / "annotations" / f"{f['image'][len('images/') : -len('.png')]}.xml"
        objects = ET.parse(xml)
        names = [o.findtext("name") for o in objects.getroot().iter("object")]
        if f.get("negative"):
            assert not (labels == TRAVERSABLE).any() and "path" not in names
        else:
            assert (labels == TRAVERSABLE).any() and "path" in names
            turn = abs(math.remainder(f["yaw_offset_rad"], math.pi))  # looking along or back
            assert math.radians(20) - 1e-9 <= turn <= math.radians(70) + 1e-9
            beside = 0.5 * plans[f["scene"]]["trail"]["min_width_m"] + 0.15
            assert abs(f["lateral_m"]) >= beside - 1e-9  # beyond the trail's edge
    assert all(plans[f["scene"]]["scene"]["no_trail"] for f in negative)
    with pytest.raises(ConfigError, match="negative_fraction"):
        GenerateConfig(negative_fraction=1.5)


def test_smoke_meadow_preview(tmp_path):
    out = tmp_path / "sheet.png"
    sheet = render_meadow_preview(str(out), MEADOW_CASES[-2:], width_px=64, height_px=48)
    assert sheet.shape == (48, 256, 3) and out.is_file()


def test_frames_through_one_camera_keep_the_scenes(tmp_path):
    """``camera``: every frame seen as a robot's camera sees it (a 0.30 m camera pitched 20 deg
    down: the horizon 17 px above the middle of a 64x48 frame, 69 deg wide); the scenes, with
    or without a trail, are those of random cameras."""
    base = GenerateConfig(
        look="photo", n=6, seed=3, width_px=64, height_px=48, frames_per_scene=3,
        negative_fraction=0.5, off_trail_fraction=0.5,
    )  # fmt: skip
    robot = replace(base, camera=(0.30, 20.0, 69.0))
    for k in range(2):
        a, b = _scene_plan(base, k), _scene_plan(robot, k)
        assert {**a, "cameras": None} == {**b, "cameras": None}
        assert all(
            c == {"hfov_deg": 69.0, "height_m": 0.30, "pitch_deg": 20.0, "roll_deg": 0.0}
            for c in b["cameras"]
        )
    m = generate(robot, tmp_path, progress=False)
    assert any(f.get("negative") for f in m["frames"])
    for f in m["frames"]:
        labels = cv2.imread(str(tmp_path / f["label"]), cv2.IMREAD_GRAYSCALE)
        assert not (labels[12:] == SKY).any()  # below the horizon (row 6.5, the trot's tilt)
        assert (labels[:4] == SKY).any() or (labels[:4] == UNTRAVERSABLE).all()
    with pytest.raises(ConfigError, match=r"camera\[0\]"):
        GenerateConfig(camera=(5.0, 20.0, 69.0))
