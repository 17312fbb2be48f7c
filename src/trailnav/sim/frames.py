"""Camera frames rendered along a seeded garden trail: the one renderer loop every caller uses.

The camera rides the trail's centreline at a constant speed with the trot disturbance, one frame
every ``1 / fps`` seconds, as the robot's camera would see a walk down the trail. Benchmarks,
int8 calibration, the ROS benchmarks and the ``sim:SEED`` source all draw their frames here.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.sim.config import RenderConfig, TrailConfig
from trailnav.sim.renderer import Rendered, Renderer
from trailnav.sim.scene import build_scene
from trailnav.sim.trail import Trail

__all__ = ["trail_frames", "trail_images"]


def trail_frames(
    seed: int,
    n: int,
    size: tuple[int, int] = (640, 480),
    *,
    speed_m_s: float = 0.6,
    fps: float = 4.0,
    start_m: float = 1.0,
    camera: CameraConfig | None = None,
) -> Iterator[Rendered]:
    """``n`` frames (RGB image and exact labels) along trail ``seed``.

    Args:
        seed: trail and scene seed.
        n: number of frames.
        size: (width, height) of the frames; the camera's intrinsics are scaled to it.
        speed_m_s: how fast the camera moves along the centreline (also drives the trot).
        fps: frames per second of travel.
        start_m: arc length of the first frame.
        camera: the camera model and mounting (default: ``CameraConfig()``).

    Frame ``i`` is taken at ``t = i / fps`` from ``start_m + speed_m_s * t`` along the trail;
    the trail is long enough for all of them.
    """
    w, h = size
    length = max(TrailConfig().length_m, start_m + speed_m_s * n / fps + 10.0)
    trail = Trail(TrailConfig(length_m=length), seed)
    cam = Camera.from_config(camera or CameraConfig()).scaled_to(w, h)
    renderer = Renderer(
        build_scene(trail, None, seed, rgb=True), cam, RenderConfig(width_px=w, height_px=h)
    )
    for i in range(n):
        t = i / fps
        yield renderer.render(trail.pose_at(start_m + speed_m_s * t), t, speed_m_s, rgb=True)


def trail_images(
    n: int, size: tuple[int, int] = (640, 480), seed: int = 2, *, start_m: float = 2.0
) -> list[npt.NDArray[np.uint8]]:
    """The RGB images of :func:`trail_frames` (0.6 m/s, 4 frames/s), as a list."""
    out = []
    for frame in trail_frames(seed, n, size, start_m=start_m):
        assert frame.image is not None
        out.append(np.asarray(frame.image, np.uint8))
    return out
