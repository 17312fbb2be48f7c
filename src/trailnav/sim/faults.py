"""Perception faults injected into ground-truth class maps (the ``oracle+faults`` mode).

The three failures a trail segmenter makes in practice, each at its own rate per frame:

- a *false trail blob*: grass beside the trail taken for trail (the paper's Fig. 4). The blob
  touches the trail edge in the lower half of the image, so a geometry that follows the
  connected trail run is dragged sideways by it — this is the case compensation must correct;
- a *missing chunk*: part of the trail taken for grass (shadow, wet patch);
- a *dropped frame*: no class map at all (camera hiccup, segmenter overrun).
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


@dataclass(frozen=True)
class FaultConfig:
    """Rates (probability per perception frame) and sizes of injected faults.

    Attributes:
        blob_rate: probability of a false trail blob beside the trail.
        missing_rate: probability of a missing chunk of trail.
        drop_rate: probability that the frame is dropped.
        blob_size_frac: blob radius as a fraction of the image width (min, max).
    """

    blob_rate: float = 0.0
    missing_rate: float = 0.0
    drop_rate: float = 0.0
    blob_size_frac: tuple[float, float] = (0.12, 0.30)

    @classmethod
    def uniform(cls, rate: float) -> FaultConfig:
        """Blob, missing-chunk and dropped-frame faults all at ``rate``."""
        return cls(blob_rate=rate, missing_rate=rate, drop_rate=rate)


class FaultInjector:
    """Applies faults to class maps; deterministic given its generator."""

    def __init__(self, cfg: FaultConfig, rng: np.random.Generator) -> None:
        for name in ("blob_rate", "missing_rate", "drop_rate"):
            r = getattr(cfg, name)
            if not (math.isfinite(r) and 0.0 <= r <= 1.0):
                raise SimError(f"faults.{name}: expected a probability in [0, 1], got {r!r}")
        self.cfg = cfg
        self._rng = rng

    def apply(
        self, labels: npt.NDArray[np.uint8]
    ) -> tuple[npt.NDArray[np.uint8] | None, list[str]]:
        """A faulty copy of ``labels`` (None for a dropped frame) and the faults applied."""
        c, rng = self.cfg, self._rng
        draws = rng.random(3)
        if draws[2] < c.drop_rate:
            return None, ["drop"]
        faults: list[str] = []
        out = labels
        if draws[0] < c.blob_rate:
            out = out.copy()
            self._blob(out)
            faults.append("blob")
        if draws[1] < c.missing_rate:
            out = out.copy() if out is labels else out
            self._missing(out)
            faults.append("missing")
        return out, faults

    def _blob(self, labels: npt.NDArray[np.uint8]) -> None:
        h, w = labels.shape
        rng = self._rng
        v = int(rng.uniform(0.55, 0.9) * h)
        row = np.flatnonzero(labels[v] == TRAVERSABLE)
        side = 1 if rng.random() < 0.5 else -1
        edge = (row.max() if side > 0 else row.min()) if row.size else w // 2
        r = rng.uniform(*self.cfg.blob_size_frac) * w
        cu = edge + side * 0.8 * r
        cv2.ellipse(
            labels,
            (int(cu), v),
            (int(r), int(r * rng.uniform(0.4, 0.9))),
            float(rng.uniform(-30, 30)),
            0,
            360,
            TRAVERSABLE,
            -1,
        )

    def _missing(self, labels: npt.NDArray[np.uint8]) -> None:
        h, w = labels.shape
        rng = self._rng
        v0 = int(rng.uniform(0.4, 0.85) * h)
        dh = int(rng.uniform(0.08, 0.25) * h)
        u0 = int(rng.uniform(0.0, 0.6) * w)
        du = int(rng.uniform(0.2, 0.6) * w)
        chunk = labels[v0 : v0 + dh, u0 : u0 + du]
        chunk[chunk == TRAVERSABLE] = UNTRAVERSABLE
