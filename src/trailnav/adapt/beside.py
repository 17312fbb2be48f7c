"""The ground beside the walked trail, from the trail's width measured along the whole walk.

A frame's own look at the ground beside the trail is often too little or too alike to label it:
a low camera on a wide trail sees mostly trail, and a trail tinted like the grass beside it
fails the appearance tests of :mod:`~trailnav.adapt.labels`. But every stretch of the trail is
seen in many frames, and in those where it lies :attr:`BesideConfig.measure_from_m` to
:attr:`BesideConfig.measure_to_m` ahead its grown labels are sharp. So:

1. **Measure** (:meth:`WidthProfile.add`): in each frame, the traversable pixels in that range
   give, per :attr:`BesideConfig.bin_m` of the walk's arc length and per side, how far the
   trail reaches from the walked path (a high percentile of their signed offsets).
2. **Profile** (:meth:`WidthProfile.edges`): per bin and side, the median over the frames
   that measured it (at least ``min_frames``). A side whose trail reached the growth limit
   (``max_lateral_m``, less ``open_m``) has no known edge there and gets no labels.
3. **Label** (:func:`beside_mask`): in every frame, ground from ``margin_m`` (plus
   ``margin_per_m`` per metre ahead, for the projection's error at distance) to ``band_m``
   beyond the edge, up to ``max_ahead_m`` ahead, is untraversable, where nothing else labelled
   it and ``edge_gap_px`` from the trail.

Geometry alone decides these labels, not appearance: what is this far outside the trail the
robot walked is not the trail. A side trail or a fork within the band is labelled
untraversable too (it is not the walked trail).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.config import check_fields, check_int, check_nonnegative, check_positive
from trailnav.errors import ConfigError

__all__ = ["BesideConfig", "WidthProfile", "beside_mask"]

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class BesideConfig:
    """How the trail's width is measured along the walk and the ground beside it labelled.

    Attributes:
        enabled: label the ground beside the trail this way.
        measure_from_m, measure_to_m: the range ahead of a frame where its traversable labels
            measure the trail's width.
        bin_m: arc length of one bin of the width profile.
        percentile: the percentile of the traversable pixels' offsets that gives one frame's
            reach of the trail on one side (below 100: a stray pixel does not widen it).
        min_frames: frames that must have measured a bin and side for it to count.
        open_m: a side whose reach is within this of the growth limit has no known edge.
        margin_m: labels start this far outside the edge ...
        margin_per_m: ... plus this much per metre ahead.
        band_m: and reach this far beyond where they start.
        max_ahead_m: only ground this far ahead along the path is labelled.
        edge_gap_px: labels keep this far from traversable pixels (at the labelling size).
    """

    enabled: bool = True
    measure_from_m: float = 0.5
    measure_to_m: float = 2.5
    bin_m: float = 0.25
    percentile: float = 97.0
    min_frames: int = 2
    open_m: float = 0.1
    margin_m: float = 0.2
    margin_per_m: float = 0.05
    band_m: float = 2.0
    max_ahead_m: float = 6.0
    edge_gap_px: int = 2

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ConfigError(f"enabled: {self.enabled!r}; expected true or false")
        check_fields(self, check_positive, "measure_to_m", "bin_m", "band_m", "max_ahead_m")
        check_fields(
            self, check_nonnegative, "measure_from_m", "open_m", "margin_m", "margin_per_m"
        )
        if not self.measure_from_m < self.measure_to_m:
            raise ConfigError(
                f"measure_from_m: {self.measure_from_m!r} must be below measure_to_m "
                f"{self.measure_to_m!r}"
            )
        if not 50.0 <= self.percentile <= 100.0:
            raise ConfigError(f"percentile: {self.percentile!r}; expected 50 to 100")
        check_int("min_frames", self.min_frames, lo=1)
        check_int("edge_gap_px", self.edge_gap_px, lo=0)


class WidthProfile:
    """The trail's reach left and right of the walked path, bin by bin of the walk's arc length.

    Example:
        >>> prof = WidthProfile(BesideConfig(min_frames=1), max_lateral_m=1.2)
        >>> s = np.array([10.1, 10.1, 10.2, 10.2])  # walk arc length of four trail pixels
        >>> prof.add(s, np.array([0.4, 0.5, -0.6, -0.55]))
        >>> bins, left, right = prof.edges()
        >>> bins.tolist(), left.round(2).tolist(), right.round(2).tolist()
        ([40], [0.5], [0.6])
    """

    def __init__(self, cfg: BesideConfig, max_lateral_m: float) -> None:
        self.cfg = cfg
        self.max_lateral_m = float(max_lateral_m)
        self._left: defaultdict[int, list[float]] = defaultdict(list)
        self._right: defaultdict[int, list[float]] = defaultdict(list)

    def add(self, walk_s_m: F64, offset_m: F64) -> None:
        """One frame's traversable pixels in the measuring range: walk arc length, offset."""
        if walk_s_m.size == 0:
            return
        bins = np.floor(walk_s_m / self.cfg.bin_m).astype(np.int64)
        for b in np.unique(bins):
            off = offset_m[bins == b]
            left, right = off[off > 0], -off[off < 0]
            if left.size:
                self._left[int(b)].append(float(np.percentile(left, self.cfg.percentile)))
            if right.size:
                self._right[int(b)].append(float(np.percentile(right, self.cfg.percentile)))

    def edges(self) -> tuple[npt.NDArray[np.int64], F64, F64]:
        """Bins with a known edge on at least one side; reach left and right (NaN: unknown)."""
        keys = sorted(set(self._left) | set(self._right))
        open_from = self.max_lateral_m - self.cfg.open_m

        def reach(samples: list[float]) -> float:
            if len(samples) < self.cfg.min_frames:
                return np.nan
            r = float(np.median(samples))
            return np.nan if r >= open_from else r

        left = np.array([reach(self._left.get(k, [])) for k in keys], np.float64)
        right = np.array([reach(self._right.get(k, [])) for k in keys], np.float64)
        known = ~(np.isnan(left) & np.isnan(right))
        return np.asarray(keys, np.int64)[known], left[known], right[known]


def beside_mask(
    walk_s_m: F32,
    offset_m: F32,
    along_m: F32,
    trail: Mask,
    profile: tuple[npt.NDArray[np.int64], F64, F64],
    cfg: BesideConfig,
) -> Mask:
    """(H, W) the ground beside the trail's known edges in one frame (see the module docs).

    Args:
        walk_s_m: (H, W) the walk's arc length at each ground pixel's nearest path point
            (NaN off the ground).
        offset_m: (H, W) signed offset from the path (left positive, NaN off the ground).
        along_m: (H, W) arc length ahead of the frame's pose (NaN off the ground).
        trail: (H, W) the frame's traversable pixels.
        profile: :meth:`WidthProfile.edges`.
        cfg: the rules' parameters.
    """
    bins, left, right = profile
    out = np.zeros(offset_m.shape, bool)
    if bins.size == 0:
        return out
    ok = np.isfinite(walk_s_m) & np.isfinite(offset_m) & (along_m <= cfg.max_ahead_m)
    b = np.floor(np.where(ok, walk_s_m, 0.0) / cfg.bin_m).astype(np.int64)
    idx = np.searchsorted(bins, b)
    idx_c = np.clip(idx, 0, bins.size - 1)
    ok &= bins[idx_c] == b
    edge = np.where(offset_m > 0, left[idx_c], right[idx_c])  # NaN: no known edge this side
    start = edge + cfg.margin_m + cfg.margin_per_m * np.where(ok, along_m, 0.0)
    dist = np.abs(offset_m)
    with np.errstate(invalid="ignore"):
        out = ok & np.isfinite(edge) & (dist >= start) & (dist <= start + cfg.band_m)
    if cfg.edge_gap_px and trail.any():
        k = 2 * cfg.edge_gap_px + 1
        out &= ~cv2.dilate(trail.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    return out
