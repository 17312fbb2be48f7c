"""Is what the camera sees a trail scene at all? An image-level check before any geometry.

The geometry judges the trail it tracks (width, bend, fill, length seen; its plausibility). Some
views must be refused before that: a covered lens, a blank or blown-out view, a smooth
gradient, a camera that is tilted, rolled or upside down, a frozen camera driver re-sending one
image. A segmenter still paints a class map on each of them, often with confidence, and a
traversable blob in it can look like a trail. :class:`SceneCheck` looks at the image and the
class map together (each rule in :class:`~trailnav.config.SceneConfig`):

- **texture**: real ground has texture at every scale the camera sees; blocks of the lower image
  whose mean absolute Laplacian (on an 80 px wide grey thumbnail,
  whose averaging leaves little of a camera's sensor noise) is below ``flat_laplacian``, or
  whose second derivative along one image axis is below ``flat_directional`` (stripes, a
  one-way gradient), are featureless. More than ``max_flat_fraction`` of them: "no texture".
- **sky below**: the segmenter's sky in the bottom third of the image, more than
  ``max_low_sky_fraction`` of it: a camera that looks up, or is rolled or upside down.
- **dark sky**: the sky darker than the ground (the ratio of their mean brightness below
  ``min_sky_brightness_ratio``): inverted colours, a night view, a tilted camera whose sky is
  ground. In daylight the sky is the brightest part of an outdoor view.
- **frozen**: the image (thumbnail) does not change by more than ``frozen_max_diff`` grey levels
  for ``frozen_after_s`` while the robot moves: a camera driver that re-sends its last frame.

A failed check is a frame that shows no trail scene: the planner does not feed it to the filter,
commands at most the crawl of a frame that does not look like a trail (DEGRADED), and stops
the robot when the failure lasts ``stop_after_s`` (as it does when the geometry keeps doubting
the trail it tracks).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.config import SceneConfig
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE

__all__ = ["SceneCheck"]

_THUMB_W, _THUMB_H = 80, 60
_BLOCK = 4


class SceneCheck:
    """Image-level check of each frame, with the memory the frozen-camera rule needs.

    Args:
        cfg: the rules and thresholds.
        image_checks: judge the image too (texture, brightness, frozen); False where the image
            is not what the class map was made from (the simulator's ground-truth perception,
            which renders no camera image).
    """

    def __init__(self, cfg: SceneConfig, *, image_checks: bool = True) -> None:
        self.cfg = cfg
        self.image_checks = image_checks
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame (a new run)."""
        self._last_thumb: npt.NDArray[np.float32] | None = None
        self._frozen_s = 0.0
        self._last_stamp: float | None = None

    def check(
        self,
        image: npt.NDArray[np.uint8],
        class_map: npt.NDArray[np.integer],
        stamp_s: float,
        *,
        moving: bool,
    ) -> str:
        """Why ``image`` (with its ``class_map``) is not a trail scene; "" when it is.

        Args:
            image: the RGB uint8 (H, W, 3) frame.
            class_map: the segmenter's (H, W) class ids of it.
            stamp_s: its capture stamp (for the frozen-camera rule).
            moving: whether the robot walks (commanded or measured) since the last frame.
        """
        cfg = self.cfg
        if not cfg.enabled:
            return ""
        reasons: list[str] = []
        h = class_map.shape[0]
        sky = class_map == SKY
        low_sky = float(sky[2 * h // 3 :].mean()) if h >= 3 else 0.0
        if low_sky > cfg.max_low_sky_fraction:
            reasons.append(f"sky in {100 * low_sky:.0f} % of the lower third")
        if self.image_checks:
            grey = np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), np.uint8)
            # In float: a steep smooth gradient rounded to 8 bits has a Laplacian of its steps.
            thumb = np.asarray(
                cv2.resize(
                    grey.astype(np.float32), (_THUMB_W, _THUMB_H), interpolation=cv2.INTER_AREA
                ),
                np.float32,
            )
            flat = self._flat_fraction(thumb)
            if flat > cfg.max_flat_fraction:
                reasons.append(f"no texture in {100 * flat:.0f} % of the ground view")
            ratio = self._sky_brightness_ratio(grey, class_map, sky)
            if ratio is not None and ratio < cfg.min_sky_brightness_ratio:
                reasons.append(f"the sky {ratio:.2f} times as bright as the ground")
            frozen = self._frozen_for(thumb, stamp_s, moving)
            if frozen >= cfg.frozen_after_s:
                reasons.append(f"camera image unchanged for {frozen:.2f} s while walking")
        return "; ".join(reasons)

    def _flat_fraction(self, thumb: npt.NDArray[np.float32]) -> float:
        """The featureless fraction of the lower ``ground_rows_fraction`` of the thumbnail."""
        rows = round(self.cfg.ground_rows_fraction * _THUMB_H) // _BLOCK * _BLOCK
        if rows < _BLOCK:
            return 0.0
        low = thumb[_THUMB_H - rows - 1 :]  # one row more: the derivatives' border is its own

        def block_mean(d: npt.NDArray[Any]) -> npt.NDArray[np.float32]:
            a = np.abs(np.asarray(d, np.float32)[1:])
            return a.reshape(rows // _BLOCK, _BLOCK, _THUMB_W // _BLOCK, _BLOCK).mean(axis=(1, 3))

        lap = block_mean(cv2.Laplacian(low, cv2.CV_32F, ksize=3))
        dxx = block_mean(cv2.Sobel(low, cv2.CV_32F, 2, 0, ksize=3))
        dyy = block_mean(cv2.Sobel(low, cv2.CV_32F, 0, 2, ksize=3))
        flat = (lap < self.cfg.flat_laplacian) | (np.minimum(dxx, dyy) < self.cfg.flat_directional)
        return float(flat.mean())

    def _sky_brightness_ratio(
        self,
        grey: npt.NDArray[np.uint8],
        class_map: npt.NDArray[np.integer],
        sky: npt.NDArray[np.bool_],
    ) -> float | None:
        """Mean brightness of the ``sky`` mask over that of the ground; None when too little."""
        if grey.shape != class_map.shape:
            grey = np.asarray(cv2.resize(grey, (class_map.shape[1], class_map.shape[0])), np.uint8)
        ground = (class_map == TRAVERSABLE) | (class_map == UNTRAVERSABLE)
        if sky.mean() < self.cfg.min_sky_fraction or not ground.any():
            return None
        g = float(grey[ground].mean())
        return float(grey[sky].mean()) / max(g, 1.0)

    def _frozen_for(self, thumb: npt.NDArray[np.float32], stamp_s: float, moving: bool) -> float:
        """How long the image has stood still while the robot walked (seconds)."""
        if not math.isfinite(stamp_s):
            return self._frozen_s  # no time to measure by; the memory is kept as it is
        last, self._last_thumb = self._last_thumb, thumb
        prev_stamp, self._last_stamp = self._last_stamp, stamp_s
        if last is None or prev_stamp is None or stamp_s <= prev_stamp:
            self._frozen_s = 0.0
            return 0.0
        if float(np.abs(thumb - last).mean()) > self.cfg.frozen_max_diff:
            self._frozen_s = 0.0
        elif moving:
            self._frozen_s += stamp_s - prev_stamp
        return self._frozen_s
