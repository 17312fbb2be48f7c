"""Shared helpers for the navigation tests: class maps drawn from known ground trails."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE


def draw_ground_trail(
    camera: Camera,
    width_px: int,
    height_px: int,
    offset_m: float,
    heading_rad: float,
    curvature_1_m: float = 0.0,
    trail_width_m: float = 1.0,
    x_start_m: float = 0.1,
    x_end_m: float = 40.0,
) -> np.ndarray:
    """Class map of a trail whose centreline is y(x) = d + tan(psi) x + k x^2 / 2 (body frame).

    Both edges are projected with ``camera.ground_to_pixel`` and filled with cv2.fillPoly
    (sub-pixel precision); grass elsewhere, sky above the horizon.
    """
    cam = camera.scaled_to(width_px, height_px)
    xs = np.linspace(x_start_m + cam.forward_offset_m, x_end_m, 800)
    yc = offset_m + np.tan(heading_rad) * xs + 0.5 * curvature_1_m * xs * xs
    # Offset the edges perpendicular to the centreline so the trail width is the true width.
    slope = np.tan(heading_rad) + curvature_1_m * xs
    nx, ny = -slope / np.hypot(1, slope), 1.0 / np.hypot(1, slope)
    half = trail_width_m / 2
    ul, okl = cam.ground_to_pixel(xs + half * nx, yc + half * ny)
    ur, okr = cam.ground_to_pixel(xs - half * nx, yc - half * ny)
    ok = okl & okr
    poly = np.concatenate([ul[ok], ur[ok][::-1]])
    m = np.full((height_px, width_px), UNTRAVERSABLE, np.uint8)
    hv = cam.horizon_v()
    if hv > 0:
        m[: int(np.ceil(hv))] = SKY
    pts = np.round(poly * 16).astype(np.int32)
    cv2.fillPoly(m, [pts], TRAVERSABLE, lineType=cv2.LINE_8, shift=4)
    return m


@pytest.fixture
def camera() -> Camera:
    """The default D435-like camera at 640x480."""
    return Camera.from_config(CameraConfig())
