"""The scene check: views that are not a trail scene never get TRACKING, and stop when they last.

Each hostile view is made from a committed real trail photo (or from nothing), segmented by the
bundled model, and streamed at 4 Hz with a camera's sensor noise (about one grey level), as a
live camera would send it; the frozen camera re-sends one image bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from trailnav.config import NavigationConfig, SceneConfig
from trailnav.errors import ConfigError
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.navigation.scene import SceneCheck
from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path
from trailnav.types import TRAVERSABLE, UNTRAVERSABLE, CommandStatus, Frame

REAL = Path(__file__).parents[1] / "data" / "real_photos" / "images"
CFG = NavigationConfig()
SPEED = CFG.controller.speed_m_s
PERIOD = 0.25


@pytest.fixture(scope="module")
def seg() -> OnnxSegmenter:
    return OnnxSegmenter(bundled_model_path("int8"))


def photo(name: str) -> np.ndarray:
    return np.ascontiguousarray(cv2.imread(str(REAL / name))[:, :, ::-1])


def gradient(horizontal: bool) -> np.ndarray:
    yy, xx = np.mgrid[0:480, 0:640]
    t = (xx / 639.0 if horizontal else yy / 479.0)[..., None]
    return (np.array([0, 0, 255]) * (1 - t) + np.array([255, 255, 0]) * t).astype(np.uint8)


def stripes(width_px: int) -> np.ndarray:
    xx = np.mgrid[0:480, 0:640][1]
    bright = ((xx // width_px) % 2 == 1)[..., None]
    return np.where(bright, np.uint8(200), np.uint8(40)) * np.ones((1, 1, 3), np.uint8)


def lower_black(img: np.ndarray, fraction: float) -> np.ndarray:
    out = img.copy()
    out[int((1 - fraction) * img.shape[0]) :] = 0
    return out


def side_black(img: np.ndarray) -> np.ndarray:
    out = img.copy()
    out[:, : img.shape[1] // 2] = 0
    return out


HOSTILE = {
    "horizontal gradient": lambda: gradient(True),
    "vertical gradient": lambda: gradient(False),
    "trail rotated 90 deg": lambda: np.ascontiguousarray(np.rot90(photo("findpath_1.jpg"))),
    "trail upside down": lambda: np.ascontiguousarray(photo("findpath_2.jpg")[::-1, ::-1]),
    "lower half black (lens cap)": lambda: lower_black(photo("findpath_1.jpg"), 0.5),
    "left half black (lens cap)": lambda: side_black(photo("wvn_mountain_bike_trail_raw.jpg")),
    "lower third black": lambda: lower_black(photo("orfd_1623721491895.jpg"), 1 / 3),
    "lower half blown out": lambda: 255 - lower_black(255 - photo("findpath_3.jpg"), 0.5),
    "stripes 40 px": lambda: stripes(40),
    "stripes 120 px": lambda: stripes(120),
    "all black": lambda: np.zeros((480, 640, 3), np.uint8),
}


def stream(seg, image: np.ndarray, n: int, *, noise: float = 1.0, cfg=CFG) -> list:
    pipe = NavigationPipeline(seg, cfg)
    rng = np.random.default_rng(0)
    out = []
    for k in range(n):
        img = image
        if noise:
            img = np.clip(image + rng.normal(0.0, noise, image.shape), 0, 255).astype(np.uint8)
        out.append(pipe.step(Frame(img, PERIOD * k, k)).command)
    return out


@pytest.mark.parametrize("case", list(HOSTILE))
def test_a_view_that_is_not_a_trail_never_tracks_and_walks_at_most_half_speed(seg, case):
    cmds = stream(seg, HOSTILE[case](), 8)
    for c in cmds:
        assert c.status is not CommandStatus.TRACKING, (case, c)
        assert c.vx <= 0.5 * SPEED + 1e-9, (case, c)


def test_a_scene_failure_that_lasts_stops_the_robot_until_a_trail_returns(seg):
    stop_after = CFG.scene.stop_after_s
    cmds = stream(seg, gradient(True), 12)
    for k, c in enumerate(cmds):
        if PERIOD * k >= stop_after:
            assert c.status is CommandStatus.STOPPED and c.vx == c.vy == c.yaw_rate == 0.0, c
            assert "not a trail scene for" in c.reason and "no texture" in c.reason, c.reason
        else:
            assert c.status is not CommandStatus.TRACKING and "not a trail scene" in c.reason
    # A trail in view again: the robot walks on, ramping up from standstill.
    pipe = NavigationPipeline(seg, CFG)
    trail = photo("findpath_1.jpg")
    rng = np.random.default_rng(1)
    seq = [gradient(True)] * 8 + [trail] * 8
    out = []
    for k, img in enumerate(seq):
        noisy = np.clip(img + rng.normal(0.0, 1.0, img.shape), 0, 255).astype(np.uint8)
        out.append(pipe.step(Frame(noisy, PERIOD * k, k)).command)
    assert out[7].status is CommandStatus.STOPPED
    assert out[-1].status is CommandStatus.TRACKING and out[-1].vx == pytest.approx(SPEED)


@pytest.mark.parametrize("case", ["trail rotated 90 deg", "trail upside down"])
def test_a_view_that_keeps_not_looking_like_a_trail_stops_the_robot(seg, case):
    """Views the scene rules pass but the geometry doubts or loses: a crawl, then a stop."""
    cmds = stream(seg, HOSTILE[case](), 12)
    late = [c for k, c in enumerate(cmds) if PERIOD * k >= CFG.scene.stop_after_s]
    assert all(c.status is CommandStatus.STOPPED and c.vx == 0.0 for c in late), late
    why = late[-1].reason
    stops_for = ("not like a trail for", "not a trail scene for", "trail lost for")
    assert any(r in why for r in stops_for), why


def test_a_bad_stamp_does_not_switch_the_frozen_rule_off(seg):
    trail = photo("findpath_1.jpg")
    pipe = NavigationPipeline(seg, CFG)
    cmds = []
    for k in range(16):
        stamp = float("nan") if k == 3 else PERIOD * k
        cmds.append(pipe.step(Frame(trail, stamp, k)).command)
    assert cmds[-1].status is CommandStatus.STOPPED, cmds[-1]


def test_a_frozen_camera_slows_then_stops_a_walking_robot(seg):
    """The same image bit for bit with fresh stamps: a camera driver re-sending its last frame."""
    trail = photo("findpath_1.jpg")
    cmds = stream(seg, trail, 16, noise=0.0)
    frozen, stop = CFG.scene.frozen_after_s, CFG.scene.stop_after_s
    assert cmds[1].status is CommandStatus.TRACKING  # a real trail, and the image is new
    for k, c in enumerate(cmds):
        if PERIOD * (k - 1) >= frozen + stop:  # walking from the first frame's command on
            assert c.status is CommandStatus.STOPPED and c.vx == 0.0, (k, c)
        elif PERIOD * (k - 1) >= frozen:
            assert c.status is not CommandStatus.TRACKING and c.vx <= 0.5 * SPEED + 1e-9
            assert "camera image unchanged" in c.reason, c.reason
    # A live camera before the same trail: its sensor noise alone keeps it moving.
    live = stream(seg, trail, 16, noise=1.0)
    assert all(c.status is CommandStatus.TRACKING for c in live[1:]), live


def test_a_standing_robot_before_a_still_view_is_not_a_frozen_camera() -> None:
    check = SceneCheck(SceneConfig())
    img = photo("findpath_1.jpg")
    cm = np.full(img.shape[:2], UNTRAVERSABLE, np.uint8)
    cm[300:, 200:400] = TRAVERSABLE
    for k in range(20):
        assert check.check(img, cm, PERIOD * k, moving=False) == ""
    walked = [check.check(img, cm, PERIOD * (20 + k), moving=True) for k in range(6)]
    assert walked[2] == "" and "camera image unchanged for 1.00 s while walking" in walked[3]


@pytest.mark.parametrize("name", sorted(p.name for p in REAL.glob("*.jpg")))
def test_every_committed_real_photo_passes_the_scene_check(seg, name):
    img = photo(name)
    noisy = np.clip(img + np.random.default_rng(0).normal(0.0, 1.0, img.shape), 0, 255)
    noisy = noisy.astype(np.uint8)
    check = SceneCheck(SceneConfig())
    assert check.check(noisy, seg.segment(noisy).class_map, 0.0, moving=True) == ""


def test_the_rules_can_be_switched_off_and_the_stop_time_is_bounded() -> None:
    off = SceneCheck(SceneConfig(enabled=False))
    black = np.zeros((480, 640, 3), np.uint8)
    assert off.check(black, np.zeros((480, 640), np.uint8), 0.0, moving=True) == ""
    with pytest.raises(ConfigError, match=r"stop_after_s: expected a finite number in \[0, 10\] s"):
        SceneConfig(stop_after_s=1e300)


def test_camvid_and_simulator_frames_pass_the_scene_check(seg, camvid_root):
    """The thresholds hold beyond the committed photos: real urban frames (CamVid test, never
    trained on) and rendered garden frames are trail scenes for every rule."""
    from trailnav.data.io import read_spread
    from trailnav.sim.frames import trail_images

    frames = read_spread(camvid_root / "test" / "images", 60) + trail_images(20, (320, 240))
    failed = []
    for k, img in enumerate(frames):
        why = SceneCheck(SceneConfig()).check(img, seg.segment(img).class_map, 0.0, moving=True)
        if why:
            failed.append((k, why))
    assert failed == []
