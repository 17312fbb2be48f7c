"""`trailnav run` on views that are not a trail scene: no TRACKING, at most half the speed, a stop.

The frames are written as a folder of PNG images, as a user replays a recorded camera; the
bundled model segments them.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from trailnav.cli.main import main
from trailnav.config import NavigationConfig

REAL = Path(__file__).parents[1] / "data" / "real_photos" / "images"
CFG = NavigationConfig()
FPS = 4


def write_frames(folder: Path, images: list[np.ndarray]) -> Path:
    folder.mkdir()
    for k, img in enumerate(images):
        assert cv2.imwrite(str(folder / f"frame_{k:03d}.png"), img[:, :, ::-1])
    return folder


def noisy(image: np.ndarray, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [
        np.clip(image + rng.normal(0.0, 1.0, image.shape), 0, 255).astype(np.uint8)
        for _ in range(n)
    ]


def replay(tmp_path: Path, images: list[np.ndarray]) -> list[dict]:
    src = write_frames(tmp_path / "frames", images)
    out = tmp_path / "out"
    rc = main(["run", "--source", str(src), "--fps", str(FPS), "--out", str(out), "--no-video"])
    assert rc == 0
    return json.loads((out / "commands.json").read_text())["commands"]


def gradient() -> np.ndarray:
    xx = np.mgrid[0:480, 0:640][1][..., None] / 639.0
    return (np.array([0, 0, 255]) * (1 - xx) + np.array([255, 255, 0]) * xx).astype(np.uint8)


def photo(name: str) -> np.ndarray:
    return np.ascontiguousarray(cv2.imread(str(REAL / name))[:, :, ::-1])


def half_black(img: np.ndarray) -> np.ndarray:
    out = img.copy()
    out[img.shape[0] // 2 :] = 0
    return out


@pytest.mark.parametrize(
    ("view", "stops"),
    [
        pytest.param(gradient, True, id="gradient"),
        pytest.param(lambda: half_black(photo("findpath_1.jpg")), True, id="lens half covered"),
        # Judged by the geometry (a trail 0.07 m wide): not like a trail, then a stop.
        pytest.param(
            lambda: np.ascontiguousarray(np.rot90(photo("findpath_1.jpg"))), True, id="rotated"
        ),
    ],
)
def test_run_never_tracks_a_view_that_is_not_a_trail_and_stops_when_it_lasts(tmp_path, view, stops):
    rows = replay(tmp_path, noisy(view(), 12))
    speed, stop_after = CFG.controller.speed_m_s, CFG.scene.stop_after_s
    frames = [r for r in rows if r.get("frame") is not None and r["frame"] >= 0][:12]
    assert len(frames) == 12
    for r in frames:
        assert r["status"] != "tracking", r
        assert r["vx_m_s"] <= 0.5 * speed + 1e-9, r
    if stops:
        late = [r for r in frames if r["stamp_s"] >= stop_after]
        assert all(r["status"] == "stopped" and r["vx_m_s"] == 0.0 for r in late), late
        why = late[-1]["reason"]
        stops_for = ("not a trail scene for", "not like a trail for", "trail lost for")
        assert any(r in why for r in stops_for), why


def test_run_stops_a_frozen_camera(tmp_path):
    """The same image in every file: the robot is told to walk, but the view never changes."""
    rows = replay(tmp_path, [photo("findpath_1.jpg")] * 16)
    frames = [r for r in rows if r.get("frame") is not None and r["frame"] >= 0][:16]
    assert frames[1]["status"] == "tracking"
    late = [r for r in frames if r["stamp_s"] >= 1.0 + CFG.scene.frozen_after_s + 0.25]
    assert late and all(r["status"] != "tracking" for r in late), late
    assert frames[-1]["status"] == "stopped" and "camera image unchanged" in frames[-1]["reason"]
