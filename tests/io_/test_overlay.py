from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.io import overlay
from trailnav.io.overlay import draw_overlay
from trailnav.navigation.filters.arc import chord_measurement, predict_path
from trailnav.types import PathEstimate


def test_path_curve_is_drawn_through_the_bend() -> None:
    # An estimate of a left bend (curvature 0.3, the body on the centreline): the white curve
    # must pass over the arc's points 1.2-2.5 m ahead, not the chord line plus a second bend.
    cam = Camera.from_config(CameraConfig(width_px=320, height_px=240))
    arc = np.array([0.0, 0.0, 0.3])
    z, _ = chord_measurement(arc, 1.0, 2.5)
    est = PathEstimate(True, float(z[0]), float(z[1]), 0.3, 1.0, 0.0, chord_m=(1.0, 2.5))
    img = draw_overlay(np.zeros((240, 320, 3), np.uint8), None, cam, None, est, [], scale=1)
    white = np.all(img == 255, axis=2)
    for x in (1.2, 1.75, 2.5):
        y = predict_path(0.0, 0.0, 0.3, x, 0.0, 0.0)[0]
        uv, ok = cam.ground_to_pixel(np.array([x]), np.array([y]))
        assert ok[0]
        u, v = uv[0]
        r = 3
        patch = white[int(v) - r : int(v) + r + 1, int(u) - r : int(u) + r + 1]
        assert patch.any(), f"no path drawn near the trail point {x} m ahead at ({u:.0f}, {v:.0f})"


STATUS = "tracking: vx 0.60 vy -0.04 m/s  yaw +0.01 rad/s"


def test_status_text_is_drawn_once_per_line(monkeypatch) -> None:
    calls: list[str] = []
    put_text = overlay.cv2.putText

    def counting(img, text, *args, **kwargs):
        calls.append(text)
        return put_text(img, text, *args, **kwargs)

    monkeypatch.setattr(overlay.cv2, "putText", counting)
    cam = Camera.from_config(CameraConfig(width_px=320, height_px=240))
    lines = ["t   2.5 s  improved  model", STATUS]
    draw_overlay(np.full((240, 320, 3), 120, np.uint8), None, cam, None, None, lines, scale=2)
    assert calls == lines


def test_status_text_outline_stays_on_its_glyphs() -> None:
    # A black outline drawn as a second, thicker text runs ahead of the white one (OpenCV
    # advances each glyph by its stroke thickness): the line then reads as two, and dark pixels
    # reach beyond the white text's end. Drawn once, every dark pixel touches a white one and
    # nothing changes beyond the text's own width.
    grey = 120
    img = np.full((60, 640, 3), grey, np.uint8)
    overlay.draw_text(img, [STATUS])
    (width, height), baseline = cv2.getTextSize(STATUS, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    changed = np.any(img != grey, axis=2)
    cols = np.flatnonzero(changed.any(axis=0))
    rows = np.flatnonzero(changed.any(axis=1))
    assert cols.size and cols.min() >= 8 - 2 and cols.max() <= 8 + width + 2
    assert rows.min() >= 20 - height - 2 and rows.max() <= 20 + baseline + 2
    white = np.all(img >= grey + 60, axis=2)
    dark = np.all(img <= grey - 60, axis=2)
    assert white.sum() > 100 and dark.sum() > 100
    # within 2 px: the outline is 1 px wide around the glyphs' anti-aliased rims
    near_white = cv2.dilate(white.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert np.all(near_white[dark]), "outline pixels away from the white glyphs: drawn twice"


def test_demo_video_frame_writes_the_status_line_once(tmp_path, monkeypatch) -> None:
    from trailnav.experiments import video
    from trailnav.experiments.grid import ExperimentConfig
    from trailnav.sim.world import ClosedLoopConfig

    texts: list[list[str]] = []
    draw = video.draw_overlay

    def recording(*args, **kwargs):
        texts.append(list(args[5]))
        return draw(*args, **kwargs)

    monkeypatch.setattr(video, "draw_overlay", recording)
    cfg = ExperimentConfig(
        trails=1, speeds_m_s=(0.6,), filters=("improved",), perceptions=("oracle",),
        loop=replace(ClosedLoopConfig(), run_length_m=1.5),
    )  # fmt: skip
    res = video.record_run(cfg, tmp_path / "demo.mp4")
    assert len(texts) == res.frames  # one overlay per frame written
    cap = cv2.VideoCapture(str(tmp_path / "demo.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == res.frames
    cap.release()
    for lines in texts:
        status = [ln for ln in lines if ": vx " in ln or ln.startswith("frame dropped")]
        assert len(status) == 1, lines
