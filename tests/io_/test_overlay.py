from __future__ import annotations

import numpy as np

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.io.overlay import draw_overlay
from trailnav.navigation.filter import chord_measurement, predict_path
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
