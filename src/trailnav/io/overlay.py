"""Drawing what the navigation saw and decided over a camera image, and writing it to video.

The overlay: the class map blended in the paper's colours (traversable blue, untraversable
green, sky red), trail edges (cyan) and midpoints (orange) from the geometry, the filtered path
projected back into the image (white), a heading arrow (magenta) and lines of text.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.io.images import SinkError
from trailnav.types import CLASS_COLORS_RGB, IGNORE, PathEstimate, TrailObservation

__all__ = ["annotate", "colorize", "draw_overlay", "draw_text", "open_video"]

_LUT = np.zeros((256, 3), np.uint8)
for _i, _c in enumerate(CLASS_COLORS_RGB):
    _LUT[_i] = _c
_LUT[IGNORE] = (0, 0, 0)


def colorize(class_map: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """Class map (H, W) -> RGB (H, W, 3) in the paper's colours."""
    return _LUT[class_map]


def open_video(path: Path, fps: float, size: tuple[int, int]) -> cv2.VideoWriter:
    """An mp4 writer; raises SimError when OpenCV cannot write the file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, size)
    if not writer.isOpened():
        raise SinkError(f"{path}: OpenCV cannot open an mp4 writer here")
    return writer


def draw_overlay(
    image: npt.NDArray[np.uint8] | None,
    class_map: npt.NDArray[np.uint8] | None,
    camera: Camera,
    observation: TrailObservation | None,
    estimate: PathEstimate | None,
    text: list[str],
    scale: int = 2,
) -> npt.NDArray[np.uint8]:
    """The annotated camera view (RGB), ``scale`` times the class map's size."""
    h, w = camera.height, camera.width
    base = image if image is not None else np.full((h, w, 3), 90, np.uint8)
    if class_map is not None:
        base = np.asarray(cv2.addWeighted(base, 0.6, colorize(class_map), 0.4, 0.0), np.uint8)
    else:
        base = (base * 0.4).astype(np.uint8)
    big = np.ascontiguousarray(
        cv2.resize(base, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST), np.uint8
    )
    s = float(scale)
    if observation is not None and observation.found:
        for v, lu, ru in zip(
            observation.rows_v, observation.left_u, observation.right_u, strict=True
        ):
            cv2.circle(big, (int(lu * s), int(v * s)), 2, (255, 255, 0), -1)
            cv2.circle(big, (int(ru * s), int(v * s)), 2, (255, 255, 0), -1)
        # Midpoints as the metric geometry uses them (rows cut by a border rebuilt from the
        # visible edge), projected back into the image; rows carrying no weight are left out.
        used = observation.weights > 0
        if observation.mid_body_m.shape[0] == used.size and np.any(used):
            pts = observation.mid_body_m[used]
            uv, ok = camera.ground_to_pixel(pts[:, 0], pts[:, 1])
            for u, v in uv[ok]:
                if 0 <= u < w and 0 <= v < h:
                    cv2.circle(big, (int(u * s), int(v * s)), 3, (255, 140, 0), -1)
    if estimate is not None and estimate.valid:
        # The estimate's look-ahead line is the chord over chord_m: the path bends away from
        # it by kappa (x - a) (x - b) / 2 (see PathEstimate).
        xs = np.linspace(0.3, 6.0, 30)
        a, b = estimate.chord_m
        ys = (
            estimate.lateral_offset_m
            + math.tan(estimate.heading_error_rad) * xs
            + 0.5 * estimate.curvature_1_m * (xs - a) * (xs - b)
        )
        uv, ok = camera.ground_to_pixel(xs, ys)
        pts = (uv[ok] * s).astype(np.int32)
        if len(pts) > 1:
            cv2.polylines(big, [pts], False, (255, 255, 255), 2, cv2.LINE_AA)
        base_pt = (int(w * s / 2), int(h * s - 10))
        a = estimate.heading_error_rad
        tip = (int(base_pt[0] - 60 * math.sin(a)), int(base_pt[1] - 60 * math.cos(a)))
        cv2.arrowedLine(big, base_pt, tip, (255, 0, 255), 3, tipLength=0.25)
    draw_text(big, text)
    return big


_FONT = cv2.FONT_HERSHEY_SIMPLEX
_FONT_SCALE = 0.5
_OUTLINE = np.ones((3, 3), np.uint8)  # a 1 px black outline around every glyph


def draw_text(
    image: npt.NDArray[np.uint8], lines: list[str], origin: tuple[int, int] = (8, 20)
) -> None:
    """Write ``lines`` into ``image`` (RGB, in place): white, outlined in black, 18 px apart.

    Each line is drawn once, as a glyph mask, and the outline is that mask grown by a pixel,
    so the two cannot drift apart. (A second, thicker ``cv2.putText`` for the outline does:
    OpenCV advances each glyph by its stroke thickness, so a thick black copy runs ahead of the
    white text and the line reads as two.)
    """
    h, w = image.shape[:2]
    for i, line in enumerate(lines):
        x, y = origin[0], origin[1] + 18 * i
        (tw, th), baseline = cv2.getTextSize(line, _FONT, _FONT_SCALE, 1)
        x0, y0 = max(x - 2, 0), max(y - th - 2, 0)
        x1, y1 = min(x + tw + 2, w), min(y + baseline + 2, h)
        if x1 <= x0 or y1 <= y0:
            continue
        glyphs = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.putText(glyphs, line, (x - x0, y - y0), _FONT, _FONT_SCALE, 255, 1, cv2.LINE_AA)
        fill = glyphs.astype(np.float32)[..., None] / 255.0  # (h, w, 1)
        outline = cv2.dilate(glyphs, _OUTLINE).astype(np.float32)[..., None] / 255.0
        under = image[y0:y1, x0:x1].astype(np.float32) * (1.0 - outline)  # (h, w, 3)
        image[y0:y1, x0:x1] = np.round(under * (1.0 - fill) + 255.0 * fill).astype(np.uint8)


def annotate(image: npt.NDArray[np.uint8], output: Any, camera: Camera) -> npt.NDArray[np.uint8]:
    """The overlay of one :class:`~trailnav.navigation.pipeline.PipelineOutput` on its frame.

    The frame is resized to the class map's size (the segmenter's input size); ``camera`` is the
    pipeline's camera, scaled here to that size.
    """
    cmd = output.command
    text = [f"{cmd.status.value}: vx {cmd.vx:.2f} vy {cmd.vy:+.2f} yaw {cmd.yaw_rate:+.2f}"]
    seg = output.segmentation
    if seg is None:  # a fault before segmentation: the frame, dimmed, and the reason
        cam = camera.scaled_to(image.shape[1], image.shape[0])
        scale = 2 if image.shape[1] <= 400 else 1  # as below: the same size as other frames
        return draw_overlay(image, None, cam, None, None, [*text, cmd.reason[:80]], scale=scale)
    h, w = seg.class_map.shape
    small = image if image.shape[:2] == (h, w) else cv2.resize(image, (w, h))
    planner = output.planner
    return draw_overlay(
        np.asarray(small, np.uint8),
        seg.class_map,
        camera.scaled_to(w, h),
        planner.observation if planner else None,
        planner.estimate if planner else None,
        text,
        scale=2 if w <= 400 else 1,
    )
