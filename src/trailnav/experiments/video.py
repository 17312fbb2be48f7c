"""Annotated videos of closed-loop runs.

Each frame: the camera view with the class map blended in the paper's colours (traversable
blue, untraversable green, sky red), the trail edges and midpoints the geometry found, the
filtered path drawn back into the image, a heading arrow, the command, and a top-down inset of
the trail, the robot footprint and its trajectory.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.experiments.grid import cell_setup, model_segmenter
from trailnav.io.overlay import draw_overlay, open_video
from trailnav.sim.world import FrameRecord

__all__ = ["record_run"]


def _inset(
    trail: Any, pose: tuple[float, float, float], trajectory: list[tuple[float, float]], size: int
) -> npt.NDArray[np.uint8]:
    """Top-down view (RGB) of the trail around the robot, 10 m across, robot heading up."""
    img = np.full((size, size, 3), (60, 120, 50), np.uint8)
    px_m = size / 10.0
    x0, y0, yaw = pose
    c, s_ = math.cos(yaw), math.sin(yaw)

    def to_px(xy: npt.NDArray[np.float64]) -> npt.NDArray[np.int32]:
        d = xy - np.array([x0, y0])
        fwd = d[:, 0] * c + d[:, 1] * s_
        left = -d[:, 0] * s_ + d[:, 1] * c
        return np.stack([size / 2 - left * px_m, size * 0.7 - fwd * px_m], 1).astype(np.int32)

    left_xy, right_xy = trail.edges()
    poly = np.concatenate([to_px(left_xy), to_px(right_xy)[::-1]])
    cv2.fillPoly(img, [poly], (190, 170, 130))
    cv2.polylines(img, [to_px(trail.xy)], False, (230, 230, 230), 1)
    if len(trajectory) > 1:
        cv2.polylines(img, [to_px(np.asarray(trajectory))], False, (255, 40, 40), 2)
    hw, hl = 0.125 * px_m, 0.20 * px_m
    cu, cv_ = size / 2, size * 0.7
    body = np.array(
        [[cu - hw, cv_ - hl], [cu + hw, cv_ - hl], [cu + hw, cv_ + hl], [cu - hw, cv_ + hl]]
    )
    cv2.fillPoly(img, [body.astype(np.int32)], (30, 30, 200))
    cv2.rectangle(img, (0, 0), (size - 1, size - 1), (255, 255, 255), 1)
    return img


def record_run(cfg: Any, path: Path) -> Any:
    """Run the first cell of experiment ``cfg`` with recording on and write the mp4 to ``path``.

    The run has the grid's scene (``--look``, ``--assets``), loop, robot, trail and trot
    configuration.

    Returns the run's :class:`~trailnav.sim.world.RunResult`.
    """
    perception = cfg.perceptions[0]
    setup = cell_setup(cfg, perception, cfg.filters[0], cfg.speeds_m_s[0])
    loop, nav = setup.loop, setup.navigation
    segmenter = model_segmenter(cfg.model_path, None) if perception == "model" else None
    if loop.render_width_px < 320:  # a watchable video: 320x240 frames shown at 640x480
        loop = replace(loop, render_width_px=320, render_height_px=240)
    scale = 2 if loop.render_width_px <= 400 else 1
    size = (loop.render_width_px * scale, loop.render_height_px * scale)
    writer = open_video(path, loop.perception_hz, size)
    trajectory: list[tuple[float, float]] = []
    inset = size[1] // 3

    def record(fr: FrameRecord) -> None:
        trajectory.append(fr.pose[:2])
        out = fr.output
        text = [f"t {fr.t_s:5.1f} s  {nav.filter.kind}  {perception}"]
        if out is not None:
            cmd = out.command
            text.append(
                f"{cmd.status.value}: vx {cmd.vx:.2f} vy {cmd.vy:+.2f} m/s  "
                f"yaw {cmd.yaw_rate:+.2f} rad/s"
            )
        else:
            text.append("frame dropped: command held")
        if fr.faults:
            text.append("faults: " + ", ".join(fr.faults))
        img = draw_overlay(
            fr.rendered.image,
            fr.class_map,
            fr.camera,
            out.observation if out else None,
            out.estimate if out else None,
            text,
            scale,
        )
        img[-inset - 4 : -4, -inset - 4 : -4] = _inset(fr.trail, fr.pose, trajectory, inset)
        writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))

    try:
        res = replace(setup, loop=loop).run(cfg.seed0, segmenter, record=record)
    finally:
        writer.release()
    return res
