"""A Y-fork drawn on the ground: its class map, and a camera frame of it the colour test model
(``tests/helpers/onnxtools.conv_model`` with ``10 * np.eye(3)``) reads back as that map."""

from __future__ import annotations

import math

import numpy as np
from tests.navigation.conftest import draw_ground_trail

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE

from .scenes import GRASS, TRAIL
from .scenes import SKY as SKY_RGB


def fork_map(
    camera: Camera,
    width: int = 640,
    height: int = 480,
    fork_m: float = 1.5,
    left_deg: float = 25.0,
    right_deg: float = 20.0,
    end_m: float = 15.0,
    trail_width_m: float = 1.0,
) -> np.ndarray:
    """A trail straight ahead that forks ``fork_m`` ahead into two branches as wide, leading
    ``left_deg`` to the left and ``right_deg`` to the right up to ``end_m`` ahead."""
    w = trail_width_m
    m = draw_ground_trail(camera, width, height, 0.0, 0.0, trail_width_m=w, x_end_m=fork_m + 0.3)
    for deg in (left_deg, -right_deg):
        t = math.tan(math.radians(deg))
        b = draw_ground_trail(
            camera,
            width,
            height,
            -t * fork_m,
            math.radians(deg),
            trail_width_m=w,
            x_start_m=fork_m,
            x_end_m=end_m,
        )
        m[b == TRAVERSABLE] = TRAVERSABLE
    return m


def fork_image(width: int, height: int) -> np.ndarray:
    """The default camera's view of :func:`fork_map` in the test colours, with +-20 grey levels
    of fixed texture (so that it passes the scene check as a camera image would)."""
    m = fork_map(Camera.from_config(CameraConfig()), width, height)
    img = np.zeros((height, width, 3), np.int16)
    for cls, rgb in ((TRAVERSABLE, TRAIL), (UNTRAVERSABLE, GRASS), (SKY, SKY_RGB)):
        img[m == cls] = rgb
    texture = np.random.default_rng(7).integers(-20, 21, (height, width, 1))
    return np.clip(img + texture, 0, 255).astype(np.uint8)
