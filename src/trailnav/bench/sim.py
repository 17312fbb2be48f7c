"""Simulator benchmark: rendered frames per second on one core, with a baseline in-process.

The baseline is a plain ``cv2.warpPerspective`` of the scene's RGBA ground raster through the
same camera homography at the same poses (the least any ground renderer must do), so the ratio
says what the rest costs (textures, sky, objects, blur, noise).
"""

from __future__ import annotations

import os
import time
from typing import Any

import cv2
import numpy as np

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig
from trailnav.sim.renderer import Renderer, _body_from_world
from trailnav.sim.scene import Scene, build_scene
from trailnav.sim.trail import Trail

__all__ = ["bench_sim"]


def _fps(fn: Any, frames: int) -> float:
    fn(0)  # warm-up (lazy caches)
    t0 = time.perf_counter()
    for i in range(frames):
        fn(i)
    return frames / max(time.perf_counter() - t0, 1e-9)


def _bench_size(
    trail: Trail, scene: Scene, scene_lab: Scene, cam: Camera, w: int, h: int, frames: int
) -> list[dict[str, Any]]:
    size = f"{w}x{h}"
    speed = 0.6
    dt = 1.0 / 30.0
    r_rgb = Renderer(scene, cam, RenderConfig(width_px=w, height_px=h))
    r_lab = Renderer(scene_lab, cam, RenderConfig(width_px=w, height_px=h))

    def pose(i: int) -> tuple[float, float, float]:
        return trail.pose_at(5.0 + (speed * dt * i) % (trail.length_m - 10.0))

    fps_rgb = _fps(lambda i: r_rgb.render(pose(i), i * dt, speed, rgb=True), frames)
    fps_lab = _fps(lambda i: r_lab.render(pose(i), i * dt, speed, rgb=False), frames)
    fps_depth = _fps(
        lambda i: r_rgb.render(pose(i), i * dt, speed, rgb=True, depth=True), max(frames // 2, 1)
    )
    ground = scene.ground_rgb
    assert ground is not None
    cam_wh = cam.scaled_to(w, h)
    raster = scene.raster_from_world()

    def base(i: int) -> None:
        hg = cam_wh.ground_homography() @ _body_from_world(pose(i))
        m = raster @ np.linalg.inv(hg)
        cv2.warpPerspective(ground, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)

    fps_base = _fps(base, frames)
    return [
        {"name": f"render_rgb_{size}", "value": fps_rgb, "unit": "frames/s"},
        {"name": f"render_labels_{size}", "value": fps_lab, "unit": "frames/s"},
        {"name": f"render_rgb_depth_{size}", "value": fps_depth, "unit": "frames/s"},
        {"name": f"baseline_warp_rgba_{size}", "value": fps_base, "unit": "frames/s"},
        {"name": f"render_rgb_vs_baseline_{size}", "value": fps_rgb / fps_base, "unit": "ratio"},
    ]


def bench_sim(frames: int = 200, seed: int = 0) -> list[dict[str, Any]]:
    """Measure the renderer on one core.

    Sets ``cv2.setNumThreads(1)`` for the duration (OpenMP / BLAS threads should be limited by
    the caller through ``OMP_NUM_THREADS=1``; the CLI does so). The robot walks along the
    trail at 0.6 m/s with the trot disturbance and motion blur on.

    Args:
        frames: frames per measurement.
        seed: trail and scene seed.

    Returns:
        A list of ``{"name", "value", "unit"}`` records: frames/s for RGB + labels and for
        labels only at 320x240 and 640x480, the baseline warp, the ratio to it, and the scene
        build times (label-only and RGB) in ms.
    """
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        out: list[dict[str, Any]] = []
        trail = Trail(TrailConfig(length_m=60.0), seed)
        t0 = time.perf_counter()
        scene_lab = build_scene(trail, SceneConfig(), seed, rgb=False)
        t_lab = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        scene = build_scene(trail, SceneConfig(), seed, rgb=True)
        t_rgb = (time.perf_counter() - t0) * 1e3
        cam = Camera.from_config(CameraConfig())
        for w, h in ((320, 240), (640, 480)):
            out += _bench_size(trail, scene, scene_lab, cam, w, h, frames)
        out += [
            {"name": "build_scene_labels_60m", "value": t_lab, "unit": "ms"},
            {"name": "build_scene_rgb_60m", "value": t_rgb, "unit": "ms"},
            {
                "name": "omp_num_threads",
                "value": float(os.environ.get("OMP_NUM_THREADS", "0")),
                "unit": "threads (0: unset)",
            },
        ]
        return out
    finally:
        cv2.setNumThreads(threads)
