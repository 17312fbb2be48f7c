"""Perception faults injected into ground-truth class maps (the ``oracle+faults`` mode).

The three failures a trail segmenter makes in practice, each at its own rate:

- a *false trail blob*: grass beside the trail taken for trail (the paper's Fig. 4). The blob
  touches the trail edge in the middle distance, so a geometry that follows the
  connected trail run is dragged sideways by it — this is the case compensation must correct.
  A segmenter that mistakes a grass patch does so for as long as the patch is in view, so a
  blob is an *episode*: it starts with probability ``blob_rate`` per frame and stays, on the
  same side with the same size, for ``blob_duration_s`` (drawn per episode);
- a *false edge* (wedge): the grass along one edge taken for trail over a growing width with
  distance, as when the verge is the trail's colour or a side track branches off. The edge it
  makes is smooth, so no edge-jump test catches it, and it turns the midpoints (and the heading
  the robot sees) towards that side; an episode like the blob (``wedge_rate``,
  ``wedge_duration_s``);
- a *missing chunk*: part of the trail taken for grass (shadow, wet patch), per frame;
- a *dropped frame*: no class map at all (camera hiccup, segmenter overrun), per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.config import check_fields, check_pair, check_probability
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
        wedge_rate: probability per frame that a false-edge episode starts.
        wedge_spread_frac: (min, max) width the false edge adds at the farthest trail row, as
            a fraction of the image width.
        wedge_start_frac: (min, max) image row where the false edge leaves the real one, as a
            fraction of the height from the top.
        wedge_duration_s: (min, max) duration of a false-edge episode.
    """

    blob_rate: float = 0.0
    missing_rate: float = 0.0
    drop_rate: float = 0.0
    blob_size_frac: tuple[float, float] = (0.2, 0.45)
    blob_duration_s: tuple[float, float] = (0.0, 0.5)
    blob_row_frac: tuple[float, float] = (0.25, 0.6)
    wedge_rate: float = 0.0
    wedge_spread_frac: tuple[float, float] = (0.1, 0.35)
    wedge_start_frac: tuple[float, float] = (0.7, 0.95)
    wedge_duration_s: tuple[float, float] = (0.0, 0.5)

    def __post_init__(self) -> None:
        check_fields(
            self, check_probability, "blob_rate", "missing_rate", "drop_rate", "wedge_rate"
        )
        for name in ("blob_duration_s", "wedge_duration_s"):
            check_pair(name, getattr(self, name), lo=0.0)
        for name in ("blob_size_frac", "blob_row_frac", "wedge_spread_frac", "wedge_start_frac"):
            check_pair(name, getattr(self, name), lo=0.0, hi=1.0)

    @classmethod
    def uniform(cls, rate: float, duration_s: tuple[float, float] = (0.0, 0.5)) -> FaultConfig:
        """Blob and false-edge episodes, missing chunks and dropped frames, each at ``rate``.

        ``duration_s`` is the (min, max) length of the blob and false-edge episodes. Short
        episodes (the default, up to two frames at 4 Hz) are the sporadic bad frames that
        temporal smoothing averages out; episodes of a second or two are a grass patch that
        stays in view while the robot walks past it, which a memoryless planner follows.

        >>> FaultConfig.uniform(0.1, (1.0, 2.0)).wedge_duration_s
        (1.0, 2.0)
        """
        d = (float(duration_s[0]), float(duration_s[1]))
        return cls(
            blob_rate=rate,
            missing_rate=rate,
            drop_rate=rate,
            wedge_rate=rate,
            blob_duration_s=d,
            wedge_duration_s=d,
        )


class FaultInjector:
    """Applies faults to class maps; deterministic given its generator."""

    def __init__(self, cfg: FaultConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self._rng = rng
        self._blob_until = -math.inf
        self._blob_shape: BlobShape | None = None
        self._wedge_until = -math.inf
        self._wedge_shape: tuple[float, float, float] | None = None
        self._t = 0.0  # time of the current frame
        self._missing_now = False  # the current frame loses a chunk of trail

    def apply(
        self, labels: npt.NDArray[np.uint8], t_s: float = 0.0
    ) -> tuple[npt.NDArray[np.uint8] | None, list[str]]:
        """A faulty copy of ``labels`` seen at ``t_s`` (None: dropped) and the faults applied."""
        if self.begin_frame(t_s):
            return None, ["drop"]
        return self.corrupt(labels)

    def begin_frame(self, t_s: float) -> bool:
        """Start the frame seen at ``t_s``: episodes start or end; True when it is dropped.

        A dropped frame never reaches perception (as a camera hiccup on the robot); any other
        frame's class map goes through :meth:`corrupt`.
        """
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
        if c.wedge_rate > 0 and t_s > self._wedge_until and rng.random() < c.wedge_rate:
            self._wedge_until = t_s + rng.uniform(*c.wedge_duration_s)
            self._wedge_shape = (
                rng.uniform(*c.wedge_start_frac),  # row where it leaves the real edge
                1.0 if rng.random() < 0.5 else -1.0,  # side
                rng.uniform(*c.wedge_spread_frac),  # width added at the far end
            )
        self._t = t_s
        self._missing_now = bool(draws[1] < c.missing_rate)
        return bool(draws[2] < c.drop_rate)

    def corrupt(self, labels: npt.NDArray[np.uint8]) -> tuple[npt.NDArray[np.uint8], list[str]]:
        """The current frame's ``labels`` with its faults drawn on a copy, and their names.

        Without faults, ``labels`` itself and an empty list. The frame is the one started by
        the last :meth:`begin_frame`.
        """
        t_s = self._t
        faults: list[str] = []
        out = labels
        if t_s <= self._blob_until and self._blob_shape is not None:
            out = out.copy()
            self._blob(out, self._blob_shape)
            faults.append("blob")
        if t_s <= self._wedge_until and self._wedge_shape is not None:
            out = out.copy() if out is labels else out
            self._wedge(out, self._wedge_shape)
            faults.append("wedge")
        if self._missing_now:
            self._missing_now = False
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

    @staticmethod
    def _wedge(labels: npt.NDArray[np.uint8], shape: tuple[float, float, float]) -> None:
        """Widen the trail outwards from one edge, linearly from the start row to the far end."""
        h, w = labels.shape
        v_frac, side, spread_frac = shape
        trav = labels == TRAVERSABLE
        rows = np.flatnonzero(trav.any(axis=1))
        if rows.size == 0:
            return
        v0 = min(int(v_frac * h), int(rows.max()))
        v_top = int(rows.min())
        if v0 <= v_top:
            return
        spread = spread_frac * w
        for v in range(v_top, v0):
            cols = np.flatnonzero(trav[v])
            if cols.size == 0:
                continue
            add = round(spread * (v0 - v) / (v0 - v_top))
            if side > 0:
                e = int(cols.max())
                labels[v, e + 1 : min(w, e + 1 + add)] = TRAVERSABLE
            else:
                e = int(cols.min())
                labels[v, max(0, e - add) : e] = TRAVERSABLE

    def _missing(self, labels: npt.NDArray[np.uint8]) -> None:
        h, w = labels.shape
        rng = self._rng
        v0 = int(rng.uniform(0.4, 0.85) * h)
        dh = int(rng.uniform(0.08, 0.25) * h)
        u0 = int(rng.uniform(0.0, 0.6) * w)
        du = int(rng.uniform(0.2, 0.6) * w)
        chunk = labels[v0 : v0 + dh, u0 : u0 + du]
        chunk[chunk == TRAVERSABLE] = UNTRAVERSABLE
