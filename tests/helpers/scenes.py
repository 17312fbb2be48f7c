"""Synthetic camera frames whose colours a 1x1-convolution test model reads as classes."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def scene(kind: str, width: int, height: int) -> np.ndarray:
    """Blue sky above the horizon, green grass, a red trail bending ``kind`` (left / right)."""
    img = np.zeros((height, width, 3), np.uint8)
    img[:, :, 1] = 255
    horizon = height // 3
    img[:horizon] = (0, 0, 255)
    rows = np.arange(horizon, height)
    t = (height - rows) / (height - horizon)  # 0 at the bottom, 1 at the horizon
    shift = (-1 if kind == "left" else 1) * 0.45 * width * t**1.5
    centre = width / 2 + shift
    half = (0.25 * width) * (1 - 0.8 * t)
    cols = np.arange(width)
    for r, c, h in zip(rows, centre, half, strict=True):
        img[r, (cols > c - h) & (cols < c + h)] = (255, 0, 0)
    return img


def replay_offsets(
    model: Path,
    statuses: list[dict],
    img: np.ndarray,
    k: list[float],
    mount: tuple[float, float, float, float] | None = None,
) -> list[float]:
    """The offsets this process computes for a node's frames: the same stamps, camera,
    mounting and odometry as each status says; the filter runs on frame stamps, so a node's
    numbers must come out again.

    Args:
        statuses: the node's status of each processed frame, in order, each with ``odom``
            (vx, vy, yaw rate) added where its ``motion`` is ``odometry``.
        k: the CameraInfo's row-major intrinsics, used where a status says ``camera_info``.
        mount: (height above the ground, pitch, roll, forward offset) where it says ``tf``.
    """
    from dataclasses import replace

    from trailnav.navigation.pipeline import NavigationPipeline
    from trailnav.segmentation.backends import load_segmenter
    from trailnav.types import BodyMotion, Frame

    pipe = NavigationPipeline(load_segmenter(str(model), "cpu"))
    configured = pipe.camera
    h, w = img.shape[:2]
    offsets = []
    for i, s in enumerate(statuses):
        cam = configured
        if s["camera"] == "camera_info":
            cam = cam.with_intrinsics(w, h, k[0], k[4], k[2], k[5])
        if s.get("mount") == "tf" and mount is not None:
            cam = replace(cam.with_pose(*mount[:3]), forward_offset_m=mount[3])
        if pipe.camera != cam:
            pipe.set_camera(cam)
        motion = BodyMotion(*s["odom"]) if s["motion"] == "odometry" else None
        out = pipe.step(Frame(img, s["stamp"], i), motion)
        offsets.append(out.planner.estimate.lateral_offset_m)
    return offsets
