"""Synthetic camera frames whose colours a 1x1-convolution test model reads as classes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

GRASS, TRAIL, SKY = (40, 220, 40), (220, 40, 40), (170, 170, 255)


def scene(kind: str, width: int, height: int) -> np.ndarray:
    """A bright sky above the horizon, grass, a trail bending ``kind`` (left / right).

    Each class is one colour (the test model reads its dominant channel) with a fixed texture
    of +-20 grey levels, so that the frame passes the scene check as a camera image would
    (texture on the ground, a sky brighter than the ground); every call gives the same image.
    """
    img = np.zeros((height, width, 3), np.int16)
    img[:] = GRASS
    horizon = height // 3
    img[:horizon] = SKY
    rows = np.arange(horizon, height)
    t = (height - rows) / (height - horizon)  # 0 at the bottom, 1 at the horizon
    shift = (-1 if kind == "left" else 1) * 0.45 * width * t**1.5
    centre = width / 2 + shift
    half = (0.4 * width) * (1 - 0.6 * t)  # 0.5-0.6 m on the ground with the default camera
    cols = np.arange(width)
    for r, c, h in zip(rows, centre, half, strict=True):
        img[r, (cols > c - h) & (cols < c + h)] = TRAIL
    texture = np.random.default_rng(7).integers(-20, 21, (height, width, 1))
    return np.clip(img + texture, 0, 255).astype(np.uint8)


def gradient(width: int, height: int) -> np.ndarray:
    """A smooth colour gradient (blue to yellow, left to right): no camera image of a scene."""
    t = np.linspace(0.0, 1.0, width)[None, :, None]
    row = np.array([0, 0, 255]) * (1 - t) + np.array([255, 255, 0]) * t
    return np.repeat(row, height, axis=0).astype(np.uint8)


def camera_noise(img: np.ndarray, rng: np.random.Generator, sigma: float = 2.0) -> np.ndarray:
    """``img`` with a camera's sensor noise in its sky: no two frames of a live camera are
    bit-identical (the scene check takes identical frames while walking for a frozen camera).
    The noise stays a few rows above the horizon, so the class maps of the ground, which the
    tests replay from ``img`` itself, are those of ``img``."""
    out = img.copy()
    top = max(0, img.shape[0] // 3 - 4)
    noisy = img[:top] + rng.normal(0.0, sigma, img[:top].shape)
    out[:top] = np.clip(noisy, 0, 255).astype(np.uint8)
    return out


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

    from trailnav.config import NavigationConfig, SceneConfig
    from trailnav.navigation.pipeline import NavigationPipeline
    from trailnav.segmentation.backends import load_segmenter
    from trailnav.types import BodyMotion, Frame

    # The node's frames carried sensor noise in their sky and this replay's are ``img`` itself
    # (the same class maps): the frozen-camera rule, which the noise held off there, is too.
    still = NavigationConfig(scene=SceneConfig(frozen_after_s=10.0))
    pipe = NavigationPipeline(load_segmenter(str(model), "cpu"), still)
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
