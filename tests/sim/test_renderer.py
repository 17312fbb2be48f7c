import math
from dataclasses import replace

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.errors import ConfigError, SimError
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig
from trailnav.sim.preview import render_preview
from trailnav.sim.render_post import trot_disturbance
from trailnav.sim.renderer import Renderer
from trailnav.sim.scene import CITY_TRAIL, CITYSCAPES_TO_CLASS, Occluder, build_scene
from trailnav.sim.trail import Trail

CAM = Camera.from_config(CameraConfig())
SMALL = RenderConfig(width_px=160, height_px=120)
FAST = SceneConfig(resolution_m_px=0.05, margin_m=6.0)
OPEN = replace(FAST, occluders=False, backdrop=False)


@pytest.fixture(scope="module")
def trail() -> Trail:
    return Trail(TrailConfig(length_m=20.0), seed=11)


@pytest.fixture(scope="module")
def scene(trail: Trail):
    return build_scene(trail, FAST, seed=11, rgb=True)


def test_smoke_straight_ahead_on_the_trail(trail: Trail) -> None:
    r = Renderer(build_scene(trail, OPEN, seed=1, rgb=False), CAM, SMALL)
    f = r.render(trail.pose_at(2.0), t_s=0.0, speed_m_s=0.0, rgb=False)
    assert f.image is None and f.depth_m is None
    assert f.labels.shape == (120, 160) and f.labels.dtype == np.uint8
    assert set(np.unique(f.labels).tolist()) <= {0, 1, 2}
    assert np.all(f.labels[-10:, 70:90] == 0)  # trail at the bottom centre
    assert np.all(f.labels[0] == 2)  # sky at the top
    assert f.camera.width == 160


def test_same_inputs_same_frame_and_noise_changes_with_time(scene, trail: Trail) -> None:
    r = Renderer(scene, CAM, SMALL)
    pose = trail.pose_at(5.0)
    a = r.render(pose, t_s=1.0, speed_m_s=0.5)
    b = Renderer(scene, CAM, SMALL).render(pose, t_s=1.0, speed_m_s=0.5)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.labels, b.labels)
    c = r.render(pose, t_s=1.25, speed_m_s=0.0)
    d = r.render(pose, t_s=1.5, speed_m_s=0.0)
    np.testing.assert_array_equal(c.labels, d.labels)  # standing still: same view
    assert not np.array_equal(c.image, d.image)  # but fresh sensor noise


def test_labels_from_label_only_scene_equal_rgb_labels(scene, trail: Trail) -> None:
    lab = Renderer(build_scene(trail, FAST, seed=11, rgb=False), CAM, SMALL)
    rgb = Renderer(scene, CAM, SMALL)
    for s in (1.0, 7.0, 13.0):
        pose = trail.pose_at(s, 0.2)
        np.testing.assert_array_equal(
            lab.render(pose, s, 0.7, rgb=False).labels, rgb.render(pose, s, 0.7).labels
        )


def test_labels_agree_with_colours(trail: Trail) -> None:
    scene = build_scene(trail, OPEN, seed=4, rgb=True)
    r = Renderer(scene, CAM, RenderConfig(width_px=320, height_px=240))
    sky_b, ground_b, grass_g = [], [], []
    for s in (3.0, 9.0, 15.0):
        x, y, yaw = trail.pose_at(s)
        f = r.render((x, y, yaw + 0.6), t_s=s, speed_m_s=0.3)  # looking half off the trail
        img = f.image.astype(float)
        bright_blue = img[..., 2] - 0.5 * (img[..., 0] + img[..., 1]) + img.mean(-1)
        sky_b.append(bright_blue[f.labels == 2].mean())
        ground_b.append(bright_blue[f.labels != 2].mean())
        # untraversable ground (grass) is greener than the trail
        g_minus_r = img[..., 1] - img[..., 0]
        grass_g.append(g_minus_r[f.labels == 1].mean() - g_minus_r[f.labels == 0].mean())
    assert np.mean(sky_b) > np.mean(ground_b) + 20
    assert np.mean(grass_g) > 5


def test_occluder_in_front_is_untraversable_in_labels_and_drawn(trail: Trail) -> None:
    x, y, yaw = trail.pose_at(3.0)
    bush = Occluder.make(
        "bush", x + 2.0 * math.cos(yaw), y + 2.0 * math.sin(yaw), 1.2, 1.0, rgb=True
    )
    base = build_scene(trail, OPEN, seed=3, rgb=True)
    with_bush = replace(base, occluders=(bush,))
    cfg = replace(SMALL, noise_std=0.0, exposure_jitter=0.0, depth=True)
    f0 = Renderer(base, CAM, cfg).render((x, y, yaw), 0.0, 0.0)
    f1 = Renderer(with_bush, CAM, cfg).render((x, y, yaw), 0.0, 0.0)
    hit = f1.labels != f0.labels
    assert hit.sum() > 200
    assert np.all(f1.labels[hit] == 1)
    assert f1.labels[25, 80] == 1  # the bush stands straight ahead, above the near trail
    changed = (f1.image.astype(int) != f0.image).any(-1)
    assert np.all(changed[hit] | (np.abs(f1.image[hit].astype(int) - f0.image[hit]).sum(-1) < 30))
    # its depth is about its distance from the camera (2 m from the body, camera 0.2 m ahead)
    assert float(np.median(f1.depth_m[hit])) == pytest.approx(1.8, abs=0.15)


def test_trot_disturbance_zero_when_standing_and_growing_with_speed() -> None:
    cfg = TrotConfig()
    ts = np.linspace(0.0, 1.0, 101)
    assert all(trot_disturbance(t, 0.0, cfg) == (0.0, 0.0, 0.0) for t in ts)
    amps = []
    for v in (0.2, 0.5, 1.0):
        d = np.array([trot_disturbance(t, v, cfg) for t in ts])
        amps.append(np.abs(d).max(0))
    assert np.all(np.diff(np.array(amps), axis=0) > 0)
    # 4 Hz bob: dz repeats every 0.25 s
    assert trot_disturbance(0.1, 0.8, cfg)[0] == pytest.approx(trot_disturbance(0.35, 0.8, cfg)[0])


def test_motion_blur_grows_with_speed(scene, trail: Trail) -> None:
    cfg = RenderConfig(width_px=320, height_px=240, noise_std=0.0, exposure_jitter=0.0)
    still = TrotConfig(bob_m_per_m_s=0, pitch_deg_per_m_s=0, roll_deg_per_m_s=0)
    r = Renderer(scene, CAM, cfg, still)
    pose = trail.pose_at(6.0)

    def sharpness(v: float) -> float:
        img = r.render(pose, 0.0, v).image.astype(float)
        return float(np.abs(np.diff(img, axis=0)).mean())

    assert sharpness(0.0) > sharpness(0.6) > sharpness(1.2)


def test_depth_increases_upward_on_the_ground(trail: Trail) -> None:
    r = Renderer(build_scene(trail, OPEN, seed=1, rgb=False), CAM, replace(SMALL, depth=True))
    f = r.render(trail.pose_at(2.0), rgb=False)
    col = f.depth_m[:, 80]
    ground = f.labels[:, 80] != 2
    assert np.all(np.isinf(col[~ground]))
    g = col[ground]
    assert np.all(np.diff(g) < 0)  # rows go down, depth shrinks
    # bottom row: the ray meets the ground where the camera model says
    pts, _ = f.camera.pixel_to_ground([80.0], [119.0])
    q = (np.array([pts[0, 0], pts[0, 1], 0.0]) - f.camera.position_body) @ f.camera.rotation
    assert g[-1] == pytest.approx(q[2], rel=1e-3)  # optical-axis depth


def test_city_labels_follow_cityscapes_ids() -> None:
    street = Trail(CITY_TRAIL, seed=2)
    city = build_scene(street, SceneConfig(domain="city", resolution_m_px=0.1), seed=2, rgb=False)
    cam = Camera.from_config(CameraConfig(height_m=1.2, pitch_deg=5.0))
    f = Renderer(city, cam, SMALL).render(
        street.pose_at(30.0, -1.5), rgb=False, cityscapes_ids=True
    )
    assert f.cityscapes_ids is not None
    np.testing.assert_array_equal(CITYSCAPES_TO_CLASS[f.cityscapes_ids], f.labels)
    ids = set(np.unique(f.cityscapes_ids).tolist())
    assert {7, 23} <= ids and ids & {11, 26, 21, 17}
    assert f.cityscapes_ids[-1, 80] == 7  # road below the camera


def test_preview_writes_a_png(tmp_path) -> None:
    out = tmp_path / "sheet.png"
    sheet = render_preview(str(out), seeds=(0, 1), width_px=64, height_px=48, trail_length_m=8.0)
    assert out.stat().st_size > 1000
    assert sheet.shape == (48, 4 * 64, 3)


def test_exception(scene, trail: Trail) -> None:
    r = Renderer(scene, CAM, SMALL)
    with pytest.raises(SimError, match="pose_xy_yaw"):
        r.render((float("nan"), 0.0, 0.0))
    with pytest.raises(SimError, match="pose_xy_yaw"):
        r.render((1.0, 2.0))  # type: ignore[arg-type]
    with pytest.raises(SimError, match="speed_m_s"):
        r.render(trail.pose_at(1.0), speed_m_s=float("inf"))
    with pytest.raises(SimError, match="cityscapes_ids"):
        r.render(trail.pose_at(1.0), cityscapes_ids=True)
    lab = Renderer(build_scene(trail, FAST, seed=1, rgb=False), CAM, SMALL)
    with pytest.raises(SimError, match="rgb=False"):
        lab.render(trail.pose_at(1.0), rgb=True)
    with pytest.raises(ConfigError, match="^width_px: "):
        Renderer(scene, CAM, RenderConfig(width_px=0))
