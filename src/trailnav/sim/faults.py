"""Perception faults injected into ground-truth class maps (the ``oracle+faults`` mode).

The three failures a trail segmenter makes in practice, each at its own rate:

- a *false trail blob*: grass beside the trail taken for trail (the paper's Fig. 4). The blob
  touches the trail edge in the middle distance, so a geometry that follows the
  connected trail run is dragged sideways by it — this is the case compensation must correct.
  A segmenter that mistakes a grass patch does so for as long as the patch is in view, so a
  blob is an *episode*: it starts with probability ``blob_rate`` per frame and stays, on the
  same side with the same size, for ``blob_duration_s`` (drawn per episode);
- a *missing chunk*: part of the trail taken for grass (shadow, wet patch), per frame;
- a *dropped frame*: no class map at all (camera hiccup, segmenter overrun), per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError
from trailnav.types import TRAVERSABLE, UNTRAVERSABLE

__all__ = ["FaultConfig", "FaultInjector"]

BlobShape = tuple[float, float, float, float, float]


@dataclass(frozen=True)
class FaultConfig:
    """Rates and sizes of injected faults.

    Attributes:
        blob_rate: probability per frame that a false-trail-blob episode starts.
        missing_rate: probability per frame of a missing chunk of trail.
        drop_rate: probability per frame that the frame is dropped.
        blob_size_frac: blob radius as a fraction of the image width (min, max).
        blob_duration_s: (min, max) duration of a blob episode.
        blob_row_frac: (min, max) image row of the blob's centre, as a fraction of the height
            from the top: the middle distance, where the trail's direction is measured and a
            patch of grass taken for trail turns the path the robot sees (the paper's Fig. 4).
    """

    blob_rate: float = 0.0
    missing_rate: float = 0.0
    drop_rate: float = 0.0
    blob_size_frac: tuple[float, float] = (0.2, 0.45)
    blob_duration_s: tuple[float, float] = (0.0, 0.5)
    blob_row_frac: tuple[float, float] = (0.25, 0.6)

    @classmethod
    def uniform(cls, rate: float) -> FaultConfig:
        """Blob episodes, missing chunks and dropped frames, each at ``rate`` per frame."""
        return cls(blob_rate=rate, missing_rate=rate, drop_rate=rate)


class FaultInjector:
    """Applies faults to class maps; deterministic given its generator."""

    def __init__(self, cfg: FaultConfig, rng: np.random.Generator) -> None:
        for name in ("blob_rate", "missing_rate", "drop_rate"):
            r = getattr(cfg, name)
            if not (math.isfinite(r) and 0.0 <= r <= 1.0):
                raise SimError(f"faults.{name}: expected a probability in [0, 1], got {r!r}")
        lo, hi = cfg.blob_duration_s
        if not 0.0 <= lo <= hi:
            raise SimError(f"faults.blob_duration_s: expected 0 <= min <= max, got {(lo, hi)}")
        self.cfg = cfg
        self._rng = rng
        self._blob_until = -math.inf
        self._blob_shape: BlobShape | None = None

    def apply(
        self, labels: npt.NDArray[np.uint8], t_s: float = 0.0
    ) -> tuple[npt.NDArray[np.uint8] | None, list[str]]:
        """A faulty copy of ``labels`` seen at ``t_s`` (None: dropped) and the faults applied."""
        c, rng = self.cfg, self._rng
        draws = rng.random(3)
        if t_s > self._blob_until and draws[0] < c.blob_rate:
            self._blob_until = t_s + rng.uniform(*c.blob_duration_s)
            self._blob_shape = (
                rng.uniform(*self.cfg.blob_row_frac),  # row of the blob centre
                1.0 if rng.random() < 0.5 else -1.0,  # side
                rng.uniform(*c.blob_size_frac),  # radius (fraction of the width)
                rng.uniform(0.4, 0.9),  # aspect ratio
                rng.uniform(-30.0, 30.0),  # angle (degrees)
            )
        if draws[2] < c.drop_rate:
            return None, ["drop"]
        faults: list[str] = []
        out = labels
        if t_s <= self._blob_until and self._blob_shape is not None:
            out = out.copy()
            self._blob(out, self._blob_shape)
            faults.append("blob")
        if draws[1] < c.missing_rate:
            out = out.copy() if out is labels else out
            self._missing(out)
            faults.append("missing")
        return out, faults

    @staticmethod
    def _blob(labels: npt.NDArray[np.uint8], shape: BlobShape) -> None:
        """Draw the episode's blob against this frame's trail edge."""
        h, w = labels.shape
        v_frac, side, r_frac, aspect, angle = shape
        v = int(v_frac * h)
        row = np.flatnonzero(labels[v] == TRAVERSABLE)
        edge = (row.max() if side > 0 else row.min()) if row.size else w // 2
        r = r_frac * w
        centre = (int(edge + side * 0.8 * r), v)
        cv2.ellipse(labels, centre, (int(r), int(r * aspect)), angle, 0, 360, TRAVERSABLE, -1)

    def _missing(self, labels: npt.NDArray[np.uint8]) -> None:
        h, w = labels.shape
        rng = self._rng
        v0 = int(rng.uniform(0.4, 0.85) * h)
        dh = int(rng.uniform(0.08, 0.25) * h)
        u0 = int(rng.uniform(0.0, 0.6) * w)
        du = int(rng.uniform(0.2, 0.6) * w)
        chunk = labels[v0 : v0 + dh, u0 : u0 + du]
        chunk[chunk == TRAVERSABLE] = UNTRAVERSABLE
