"""The procedural trail: a smooth random centreline with a varying width and ragged edges.

World frame: x east, y north, z up, yaw counter-clockwise from east. The centreline is sampled
every ``TrailConfig.sample_step_m``; between samples everything is linearly interpolated.
Lateral offsets are signed, left of the direction of travel positive (REP 103).

``TrailConfig.kinks`` add turns to the random curvature: smooth bumps of at most
:data:`KINK_CURVATURE_1_M` (:func:`kink_length_m`), the random curvature faded out around them,
so a kinked trail is as followable as any other; a fork's route turns with them. A kink that
gives its radius (a T-junction's or a crossing's sharp turn) peaks at that radius instead.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from trailnav.errors import SimError
from trailnav.sim.config import TrailConfig

__all__ = [
    "KINK_CURVATURE_1_M",
    "Trail",
    "TrailProjection",
    "TrailTracker",
    "kink_length_m",
    "smooth_noise",
]

FloatArray = npt.NDArray[np.float64]
_MAX_ATTEMPTS = 60
KINK_CURVATURE_1_M = 0.25  # the largest curvature of a kink's bump (radius >= 4 m)
_KINK_QUIET_M = 1.0  # the random curvature fades out over this distance around a kink


def kink_length_m(turn_rad: float, max_curvature_1_m: float = KINK_CURVATURE_1_M) -> float:
    """Length of the curvature bump that turns a trail by ``turn_rad``: at least 3 m.

    The bump is ``2 turn / L * sin^2(pi (s - s0) / L)`` over ``[s0, s0 + L]``, whose largest
    curvature ``2 |turn| / L`` stays within ``max_curvature_1_m``.

    >>> round(kink_length_m(math.radians(45.0)), 2)
    6.28
    """
    return max(3.0, 2.0 * abs(turn_rad) / max_curvature_1_m)


def _with_kinks(
    s: FloatArray, kappa: FloatArray, kinks: tuple[tuple[float, ...], ...], peak: float
) -> FloatArray:
    """``kappa`` with each kink's bump added and the random curvature faded out around it.

    A kink's bump peaks at ``peak``, or at ``1 / radius_m`` where the kink gives its radius.
    """
    quiet = np.zeros_like(s)
    bump = np.zeros_like(s)
    for kink in kinks:
        s0, turn = kink[0], kink[1]
        length = kink_length_m(turn, 1.0 / kink[2] if len(kink) > 2 else peak)
        u = (s - s0) / length
        bump += np.where((u >= 0) & (u <= 1), 2.0 * turn / length * np.sin(np.pi * u) ** 2, 0.0)
        outside = np.maximum(s0 - s, s - s0 - length)  # <= 0 on the bump
        r = np.clip(1.0 - outside / _KINK_QUIET_M, 0.0, 1.0)
        quiet = np.maximum(quiet, r * r * (3.0 - 2.0 * r))
    return kappa * (1.0 - quiet) + bump


def smooth_noise(
    rng: np.random.Generator, n: int, step_m: float, wavelength_m: float
) -> FloatArray:
    """Zero-mean, unit-variance Gaussian-filtered noise sampled at ``n`` points ``step_m`` apart.

    Args:
        rng: random generator (consumed deterministically).
        n: number of samples.
        step_m: sample spacing.
        wavelength_m: typical distance between extrema.

    Returns:
        (n,) float64 array.
    """
    sigma = max(wavelength_m / (2.0 * math.pi) / step_m, 0.5)  # in samples
    half = math.ceil(3.0 * sigma)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= math.sqrt(float(np.sum(k**2)))  # unit output variance
    white = rng.standard_normal(n + 2 * half)
    return np.convolve(white, k, mode="valid")[:n]


class TrailProjection(NamedTuple):
    """A world point expressed relative to the trail (arrays, or scalars for scalar input).

    Attributes:
        s_m: arc length of the nearest centreline point, clamped to [0, length].
        lateral_m: signed offset from the centreline, left positive.
        heading_rad: direction of the centreline at ``s_m`` (world yaw).
        half_width_left_m, half_width_right_m: ragged half-widths at ``s_m``.
    """

    s_m: FloatArray
    lateral_m: FloatArray
    heading_rad: FloatArray
    half_width_left_m: FloatArray
    half_width_right_m: FloatArray


class Trail:
    """A trail reproducible from ``(cfg, seed)``.

    Attributes:
        cfg: the configuration.
        seed: the seed it was built from.
        s_m: (N,) arc length of the samples.
        xy: (N, 2) centreline in the world frame.
        heading_rad: (N,) centreline direction (unwrapped).
        curvature_1_m: (N,) signed curvature (left turn positive).
        width_m: (N,) smooth edge-to-edge width before the edge noise.
        half_width_left_m, half_width_right_m: (N,) ragged half-widths on each side.

    Example:
        >>> trail = Trail(TrailConfig(length_m=20.0), seed=3)
        >>> x, y, yaw = trail.start_pose()
        >>> bool(trail.contains(x, y))
        True
    """

    def __init__(self, cfg: TrailConfig | None = None, seed: int = 0) -> None:
        cfg = cfg or TrailConfig()
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise SimError(f"Trail.seed: expected a non-negative integer, got {seed!r}")
        self.cfg = cfg
        self.seed = int(seed)
        for attempt in range(_MAX_ATTEMPTS):
            rng = np.random.default_rng([self.seed, attempt, 0x7A11])
            self._generate(rng)
            if self._self_clear():
                break
        else:
            raise SimError(
                f"Trail: no non-self-crossing trail found for seed {seed} in {_MAX_ATTEMPTS} "
                "tries; shorten TrailConfig.length_m or lower curvature_std_1_m"
            )
        self._tree = cKDTree(self.xy)

    # --------------------------------------------------------------------------- generation
    def _generate(self, rng: np.random.Generator) -> None:
        c = self.cfg
        ds = c.sample_step_m
        n = math.ceil(c.length_m / ds) + 1
        s = np.linspace(0.0, c.length_m, n)
        ds = float(s[1] - s[0])
        z = smooth_noise(rng, n, ds, c.curvature_wavelength_m)
        kappa = c.max_curvature_1_m * np.tanh(c.curvature_std_1_m * z / c.max_curvature_1_m)
        if c.straight_start_m > 0:
            ramp = np.clip(s / c.straight_start_m, 0.0, 1.0)
            kappa *= ramp * ramp * (3.0 - 2.0 * ramp)
        if c.kinks:
            kappa = _with_kinks(s, kappa, c.kinks, min(KINK_CURVATURE_1_M, c.max_curvature_1_m))
        heading = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
        mid = 0.5 * (heading[1:] + heading[:-1])
        steps = np.stack([np.cos(mid), np.sin(mid)], 1) * ds
        xy = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, 0)])

        r = c.raggedness_m
        lo, hi = c.min_width_m + 2 * r, c.max_width_m - 2 * r
        if hi < lo:
            lo = hi = 0.5 * (c.min_width_m + c.max_width_m)
        zw = smooth_noise(rng, n, ds, c.width_wavelength_m)
        width = lo + (hi - lo) * (0.5 + 0.5 * np.tanh(0.9 * zw))
        rag = []
        for _ in range(2):
            zr = 0.75 * smooth_noise(rng, n, ds, c.ragged_wavelength_m) + 0.66 * smooth_noise(
                rng, n, ds, c.ragged_wavelength_m / 3.0
            )
            rag.append(r * np.tanh(zr))
        self.s_m = s
        self.step_m = ds
        self.xy = xy
        self.heading_rad = heading
        self.curvature_1_m = kappa
        self.width_m = width
        self.half_width_left_m = np.maximum(0.5 * width + rag[0], 0.05)
        self.half_width_right_m = np.maximum(0.5 * width + rag[1], 0.05)

    def _self_clear(self) -> bool:
        c = self.cfg
        r = c.min_self_distance_m + c.max_width_m + 2 * c.raggedness_m
        pairs = cKDTree(self.xy).query_pairs(r, output_type="ndarray")
        if len(pairs) == 0:
            return True
        gap = np.abs(pairs[:, 0] - pairs[:, 1]) * self.step_m
        return not bool(np.any(gap > 2.0 * r + math.pi / c.max_curvature_1_m))

    # --------------------------------------------------------------------------- queries
    @property
    def length_m(self) -> float:
        """Length of the centreline."""
        return float(self.s_m[-1])

    def start_pose(self) -> tuple[float, float, float]:
        """World pose ``(x, y, yaw)`` at ``s = 0`` pointing along the trail."""
        return self.pose_at(0.0)

    def pose_at(self, s_m: float, lateral_m: float = 0.0) -> tuple[float, float, float]:
        """World pose at arc length ``s_m`` and lateral offset (left +), heading along the trail."""
        if not (math.isfinite(s_m) and math.isfinite(lateral_m)):
            raise SimError(
                f"Trail.pose_at: s_m and lateral_m must be finite, got {s_m}, {lateral_m}"
            )
        s = min(max(float(s_m), 0.0), self.length_m)
        x = float(np.interp(s, self.s_m, self.xy[:, 0]))
        y = float(np.interp(s, self.s_m, self.xy[:, 1]))
        yaw = float(np.interp(s, self.s_m, self.heading_rad))
        return x - lateral_m * math.sin(yaw), y + lateral_m * math.cos(yaw), yaw

    def half_width_at(self, s_m: float, side: float) -> float:
        """The trail's half width at arc length ``s_m`` on ``side`` (> 0 left, else right)."""
        half = self.half_width_left_m if side > 0 else self.half_width_right_m
        return float(np.interp(s_m, self.s_m, half))

    def end_reached(self, s_m: float, tolerance_m: float = 0.5) -> bool:
        """Whether arc length ``s_m`` is within ``tolerance_m`` of the end."""
        return bool(s_m >= self.length_m - tolerance_m)

    def edges(self) -> tuple[FloatArray, FloatArray]:
        """Left and right ragged edges as (N, 2) world polylines, start to end."""
        nrm = np.stack([-np.sin(self.heading_rad), np.cos(self.heading_rad)], 1)
        left = self.xy + nrm * self.half_width_left_m[:, None]
        right = self.xy - nrm * self.half_width_right_m[:, None]
        return left, right

    def polygon(self) -> FloatArray:
        """The closed trail outline (2N, 2): left edge forward, right edge backward."""
        left, right = self.edges()
        return np.concatenate([left, right[::-1]])

    def bounds(self, margin_m: float = 0.0) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the trail outline grown by ``margin_m``."""
        p = self.polygon()
        lo, hi = p.min(0) - margin_m, p.max(0) + margin_m
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def project(
        self,
        x: npt.ArrayLike,
        y: npt.ArrayLike,
        s_hint: float | None = None,
        window_m: float = 4.0,
    ) -> TrailProjection:
        """Express world points relative to the trail.

        Args:
            x, y: world coordinates (scalars or arrays of the same shape).
            s_hint: optional arc length near the answer (e.g. the last one): only samples
                within ``window_m`` of it are searched, falling back to a global search when
                the nearest sample lies on the window's border.
            window_m: half-length of the searched window around ``s_hint``.

        Returns:
            A :class:`TrailProjection`; its fields are float64 arrays of the input shape
            (NumPy scalars for scalar input).

        Raises:
            SimError: when a coordinate is not finite.
        """
        xa = np.asarray(x, dtype=np.float64)
        ya = np.asarray(y, dtype=np.float64)
        shape = np.broadcast_shapes(xa.shape, ya.shape)
        p = np.stack([np.broadcast_to(xa, shape).ravel(), np.broadcast_to(ya, shape).ravel()], 1)
        if not np.all(np.isfinite(p)):
            raise SimError("Trail.project: x and y must be finite (got NaN or inf)")
        n = len(self.s_m)
        idx: npt.NDArray[np.intp] | None = None
        if s_hint is not None and math.isfinite(s_hint):
            k = round(min(max(s_hint, 0.0), self.length_m) / self.step_m)
            w = max(int(window_m / self.step_m), 2)
            lo, hi = max(k - w, 0), min(k + w + 1, n)
            d2 = np.sum((p[:, None, :] - self.xy[None, lo:hi, :]) ** 2, -1)  # (P, W)
            j = np.argmin(d2, 1)
            on_border = ((j == 0) & (lo > 0)) | ((j == hi - lo - 1) & (hi < n))
            if not np.any(on_border):
                idx = (j + lo).astype(np.intp)
        if idx is None:
            _, idx = self._tree.query(p)
            idx = np.asarray(idx, dtype=np.intp)
        # refine on the two segments around the nearest sample
        best_s = np.empty(len(p))
        best_d = np.full(len(p), np.inf)
        for a in (idx - 1, idx):
            a = np.clip(a, 0, n - 2)
            p0, p1 = self.xy[a], self.xy[a + 1]
            seg = p1 - p0
            t = np.clip(np.sum((p - p0) * seg, 1) / np.sum(seg * seg, 1), 0.0, 1.0)
            d = np.sum((p0 + t[:, None] * seg - p) ** 2, 1)
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_s = np.where(better, self.s_m[a] + t * self.step_m, best_s)
        s = best_s
        heading = np.interp(s, self.s_m, self.heading_rad)
        cx = np.interp(s, self.s_m, self.xy[:, 0])
        cy = np.interp(s, self.s_m, self.xy[:, 1])
        lateral = -np.sin(heading) * (p[:, 0] - cx) + np.cos(heading) * (p[:, 1] - cy)
        wl = np.interp(s, self.s_m, self.half_width_left_m)
        wr = np.interp(s, self.s_m, self.half_width_right_m)

        def shaped(a: FloatArray) -> FloatArray:
            return a.reshape(shape)[()] if shape == () else a.reshape(shape)

        return TrailProjection(shaped(s), shaped(lateral), shaped(heading), shaped(wl), shaped(wr))

    def contains(
        self, x: npt.ArrayLike, y: npt.ArrayLike, s_hint: float | None = None
    ) -> npt.NDArray[np.bool_]:
        """Whether world points lie inside the ragged trail outline (bool array / scalar)."""
        pr = self.project(x, y, s_hint=s_hint)
        xa = np.asarray(x, dtype=np.float64)
        ya = np.asarray(y, dtype=np.float64)
        # along-track check at the ends: the point must not lie beyond the end caps
        along0 = np.cos(self.heading_rad[0]) * (xa - self.xy[0, 0]) + np.sin(
            self.heading_rad[0]
        ) * (ya - self.xy[0, 1])
        along1 = np.cos(self.heading_rad[-1]) * (xa - self.xy[-1, 0]) + np.sin(
            self.heading_rad[-1]
        ) * (ya - self.xy[-1, 1])
        inside = (
            (pr.lateral_m <= pr.half_width_left_m)
            & (pr.lateral_m >= -pr.half_width_right_m)
            & ~((pr.s_m <= 0.0) & (along0 < 0))
            & ~((pr.s_m >= self.length_m) & (along1 > 0))
        )
        return np.asarray(inside)[()] if np.ndim(inside) == 0 else np.asarray(inside)


class TrailTracker:
    """Where the robot is along the trail, by a local search around the last answer.

    The robot moves a few centimetres between checks, so searching +-1 m of centreline
    samples around the previous nearest sample is exact and ~20x cheaper than a global query;
    :meth:`Trail.project` is the fallback when the nearest sample is on the window's border.
    """

    def __init__(self, trail: Trail) -> None:
        self.trail = trail
        self.k = 0
        self.w = max(int(1.0 / trail.step_m), 4)
        self.half_width = 0.5 * trail.width_m

    def query(self, x: float, y: float) -> tuple[float, float, float, float]:
        """(s, lateral offset (left +), centreline heading, smooth half-width) at (x, y)."""
        tr = self.trail
        n = len(tr.s_m)
        lo, hi = max(self.k - self.w, 0), min(self.k + self.w + 1, n)
        seg = tr.xy[lo:hi]
        d2 = (seg[:, 0] - x) ** 2 + (seg[:, 1] - y) ** 2
        j = int(np.argmin(d2))
        if (j == 0 and lo > 0) or (j == hi - lo - 1 and hi < n):
            pr = tr.project(x, y)
            s = float(pr.s_m)
            self.k = min(round(s / tr.step_m), n - 1)
            return (
                s,
                float(pr.lateral_m),
                float(pr.heading_rad),
                float(np.interp(s, tr.s_m, self.half_width)),
            )
        k = lo + j
        self.k = k
        # refine on the segment towards the nearer neighbour
        a = max(min(k if k == 0 else k - 1, n - 2), 0)
        best = (math.inf, 0.0, 0)
        for i in (a, min(a + 1, n - 2)):
            p0, p1 = tr.xy[i], tr.xy[i + 1]
            sx, sy = p1[0] - p0[0], p1[1] - p0[1]
            t = min(max(((x - p0[0]) * sx + (y - p0[1]) * sy) / (sx * sx + sy * sy), 0.0), 1.0)
            dd = (p0[0] + t * sx - x) ** 2 + (p0[1] + t * sy - y) ** 2
            if dd < best[0]:
                best = (dd, t, i)
        _, t, i = best
        s = float(tr.s_m[i] + t * (tr.s_m[i + 1] - tr.s_m[i]))
        hd = float(tr.heading_rad[i] + t * (tr.heading_rad[i + 1] - tr.heading_rad[i]))
        cx = tr.xy[i, 0] + t * (tr.xy[i + 1, 0] - tr.xy[i, 0])
        cy = tr.xy[i, 1] + t * (tr.xy[i + 1, 1] - tr.xy[i, 1])
        lat = -math.sin(hd) * (x - cx) + math.cos(hd) * (y - cy)
        hw = float(self.half_width[i] + t * (self.half_width[i + 1] - self.half_width[i]))
        return s, lat, hd, hw
