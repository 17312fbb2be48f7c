"""Trail geometry: from a class map to trail edges, midpoints, heading and lateral offset.

This is the paper's "pose adjustment" (Sec. IV-D) plus a metric version of it.

Pipeline (all pure functions, in the modules beside this one; :class:`TrailGeometry` only
caches per-size tables):

1. :func:`validate_class_map` checks dtype, shape and value set at the boundary
   (:mod:`~trailnav.navigation.observation`).
2. :func:`sample_grid` picks the sampled columns and rows: the map is subsampled with a stride of
   about ``width / downsample_width_px`` (nearest, as the paper downsamples), with the sampled
   columns placed mirror-symmetrically about the image centre so that ``np.fliplr`` of a map gives
   exactly the mirrored result (:mod:`~trailnav.navigation.runs`, as are steps 3 and 4).
3. :func:`find_runs` finds every traversable run in every sampled row at once (numpy diff and
   nonzero over the whole subsampled map).
4. :func:`track_trail` walks the rows from the bottom up: it starts with the run nearest the image
   centre (the robot looks straight ahead) and in every next row keeps the run that continues the
   previous one (overlap with the previous run widened by ``join_tolerance_px``; the largest
   overlap wins, then the one closest to the previous midpoint; an exact mirror-symmetric tie
   stops the walk rather than being broken towards one side). A trail-coloured blob beside the
   trail is therefore never picked unless it touches the trail.
5. Edges, midpoints, border and edge-jump flags, the paper's pixel yaw (:func:`paper_yaw`), the
   midpoints on the ground plane and a weighted polynomial fit ``y(x)`` in the body frame
   (:func:`fit_path`), which gives lateral offset, heading error and curvature in SI units.
   The per-row work is a plain Python loop over the few dozen tracked rows (``_measure_rows``
   in :mod:`~trailnav.navigation.rows`; the formulas are in :mod:`~trailnav.navigation.fits`):
   at that size numpy's fixed cost per call, not arithmetic, is what a frame pays.
   :func:`observe_trail` (:mod:`~trailnav.navigation.observation`) runs the steps on one map.

This module holds :class:`TrailGeometry` (its settings check themselves: :class:`GeometryConfig`)
and re-exports the pipeline's public functions, so all of them import from here.

Conventions: image ``u`` right, ``v`` down. The paper's formula is evaluated with image x to the
right and y counted *upwards* from the start point (rows above it are positive), so
``yaw_pixel_rad > 0`` when the trail leads to the right of the image. Everything in the body frame
follows REP 103 (x forward, y left, angles positive to the left), so ``heading_error_rad`` and
``yaw_metric_rad`` are positive when the trail leads to the left.

Pixel edges of a run are placed half-way between the last non-trail sample and the first trail
sample (the true edge lies somewhere between them); a run that reaches the first or last sampled
column gets the image border (``0`` or ``W - 1``) and is flagged ``*_at_border``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import ForkConfig, GeometryConfig
from trailnav.config.forks import Choice
from trailnav.navigation.fits import chord_span, fit_path, paper_yaw, path_at_body
from trailnav.navigation.observation import empty_observation, observe_trail, validate_class_map
from trailnav.navigation.rows import _size_tables, _SizeTables
from trailnav.navigation.runs import (
    Runs,
    TrackedTrail,
    find_runs,
    sample_grid,
    subsample,
    track_trail,
)
from trailnav.types import Branch, TrailObservation

__all__ = [
    "Runs",
    "TrackedTrail",
    "TrailGeometry",
    "chord_span",
    "empty_observation",
    "find_runs",
    "fit_path",
    "observe_trail",
    "paper_yaw",
    "path_at_body",
    "sample_grid",
    "subsample",
    "track_trail",
    "validate_class_map",
]


class TrailGeometry:
    """Holds a :class:`GeometryConfig` and a camera; measures the trail in class maps.

    Per-size tables (sampled grid, scaled camera) are cached, so maps of any resolution can be
    mixed.

    Args:
        cfg: geometry settings.
        camera: the camera at its native resolution; scaled to every class map's size.
        fork: how forks are seen (None: not looked for; the run overlapping the trail most
            is followed through a split).
    """

    _MAX_CACHED_SIZES = 8

    def __init__(self, cfg: GeometryConfig, camera: Camera, fork: ForkConfig | None = None) -> None:
        self.cfg = cfg
        self.camera = camera
        self.fork = fork
        self._tables: dict[tuple[int, int], _SizeTables] = {}
        self.width_m: float | None = None  # trail width remembered across frames

    def reset(self) -> None:
        """Forget the remembered trail width."""
        self.width_m = None

    def set_camera(self, camera: Camera) -> None:
        """Measure with ``camera`` from now on (a CameraInfo or TF update on the robot)."""
        if camera != self.camera:
            self.camera = camera
            self._tables.clear()

    def observe(
        self,
        class_map: npt.NDArray[np.integer],
        stamp_s: float = 0.0,
        confidence: npt.NDArray[np.floating] | None = None,
        choose: Callable[[tuple[Branch, ...]], int | None] | None = None,
        shares_trunk: bool = False,
        keep_side: Choice | None = None,
    ) -> TrailObservation:
        """Measure the trail in ``class_map``; see :func:`observe_trail` (its arguments).

        Raises:
            GeometryError: bad class map or confidence map.
        """
        shape = getattr(class_map, "shape", None)
        tab = None
        if isinstance(shape, tuple) and len(shape) == 2 and min(shape) >= 2:
            key = (int(shape[1]), int(shape[0]))
            tab = self._tables.get(key)
            if tab is None:
                if len(self._tables) >= self._MAX_CACHED_SIZES:
                    self._tables.clear()
                tab = _size_tables(self.cfg, self.camera, key[0], key[1])
                self._tables[key] = tab
        obs = observe_trail(
            class_map,
            self.cfg,
            self.camera,
            stamp_s,
            confidence,
            prior_width_m=self.width_m,
            fork=self.fork,
            choose=choose,
            shares_trunk=shares_trunk,
            keep_side=keep_side,
            _tables=tab,
        )
        if obs.found and obs.width_m > 0 and not obs.kept_side:
            # Remember the width where both edges are seen (it changes slowly along a trail);
            # not from a frame kept to a side, whose rows there were cut to the width.
            a = self.cfg.width_memory_weight
            self.width_m = (
                obs.width_m
                if self.width_m is None
                else ((1.0 - a) * self.width_m + a * obs.width_m)
            )
        return obs
