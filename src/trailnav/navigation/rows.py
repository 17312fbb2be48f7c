"""Row measurement: per-size tables and the edges, midpoints and weights of the tracked rows.

A run's edges lie on a fixed set of pixel columns, so :func:`_size_tables` computes once per
image size (and camera) the ground point of every possible edge of every sampled row, the
sampled grid and the rows that judge how much of the ground is traversable; a frame only looks
its edges up. :func:`_measure_rows` turns the tracked runs of
:func:`~trailnav.navigation.runs.track_trail` into per-row edges and midpoints in the image and
on the ground, border and edge-jump flags, fit weights, rows cut by one border rebuilt from the
visible edge and the trail's width, and the width itself. Both serve
:func:`~trailnav.navigation.observation.observe_trail`; nothing here is public API.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import GeometryConfig
from trailnav.navigation.fits import _beside_edge, _edge_slope
from trailnav.navigation.runs import TrackedTrail, _column_slices, sample_grid

__all__: list[str] = []  # internal to the trail geometry (observe_trail, TrailGeometry)

_F64 = npt.NDArray[np.float64]
_I64 = npt.NDArray[np.intp]
_B = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class _SizeTables:
    """Per-image-size tables reused from frame to frame.

    A run's edges lie on a fixed set of pixel columns (:func:`sample_grid`), so the ground point of
    every possible edge of every sampled row is computed once per size (:func:`_edge_ground`)
    and a frame only looks its edges up.
    """

    cols: _I64
    col_slices: tuple[slice, slice]  # cols as two strided slices (sample_grid's are)
    rows_px: list[float]
    rows_int: list[int]
    stride: int
    left_px: list[float]
    right_px: list[float]
    max_start_row: int
    n_expected: int
    # [row][start]: (x, y, ok) of a run's left edge on the ground (ok: the ray meets the ground
    # ahead); right edges are looked up by [row][end]. Python lists: a frame reads a few dozen.
    ground_left: list[list[tuple[float, float, bool]]]
    ground_right: list[list[tuple[float, float, bool]]]
    from_sample: _B  # (n + 1, n): from_sample[s, j] = j >= s
    before_sample: _B  # (n + 1, n): before_sample[e, j] = j < e
    row_range: _I64  # 0 .. R
    # (row, weight): the sampled rows that judge the fill of the ground (_ground_area).
    ground_area: list[tuple[int, float]]
    # [row]: the ground's width from the left to the right image border, m (0: not ground)
    view_width_m: list[float]


def _size_tables(cfg: GeometryConfig, camera: Camera, width: int, height: int) -> _SizeTables:
    cam = camera.scaled_to(width, height)
    cols, rows, stride = sample_grid(width, height, cfg.downsample_width_px, cfg.row_step_px)
    n = cols.size
    slices = _column_slices(cols)
    assert slices is not None  # sample_grid gives at least 2 columns, in two regular halves
    colsf = cols.astype(np.float64)
    # left_px[s]: run starting at sample s; right_px[e]: run ending before sample e.
    left = np.empty(n)
    left[0] = 0.0
    left[1:] = 0.5 * (colsf[:-1] + colsf[1:])
    right = np.empty(n + 1)
    right[0] = 0.0  # unused (a run has at least one sample)
    right[1:n] = 0.5 * (colsf[:-1] + colsf[1:])
    right[n] = width - 1.0
    start_limit_v = (height - 1) - cfg.start_search_fraction * height
    max_start_row = max(0, int(np.count_nonzero(rows >= start_limit_v)) - 1)
    rows_f = rows.astype(np.float64)
    pts, valid = cam.pixel_to_ground(np.full(rows.size, cam.cx), rows_f)
    in_range = valid & (np.nan_to_num(pts[:, 0], nan=np.inf) <= cfg.max_range_m)
    ground_left = _edge_ground(cam, rows_f, left)
    ground_right = _edge_ground(cam, rows_f, right)
    view = np.array(
        [gl[0][1] - gr[-1][1] for gl, gr in zip(ground_left, ground_right, strict=True)]
    )
    ok = np.array(
        [gl[0][2] and gr[-1][2] for gl, gr in zip(ground_left, ground_right, strict=True)]
    )
    return _SizeTables(
        ground_area=_ground_area(pts[:, 0], in_range, view, cfg.max_trail_width_m),
        view_width_m=np.where(ok, view, 0.0).tolist(),
        cols=cols,
        col_slices=slices,
        rows_px=rows_f.tolist(),
        rows_int=rows.tolist(),
        stride=stride,
        left_px=left.tolist(),
        right_px=right.tolist(),
        max_start_row=max_start_row,
        n_expected=int(np.count_nonzero(in_range)),
        ground_left=ground_left,
        ground_right=ground_right,
        from_sample=np.arange(n)[None, :] >= np.arange(n + 1)[:, None],
        before_sample=np.arange(n)[None, :] < np.arange(n + 1)[:, None],
        row_range=np.arange(rows.size + 1),
    )


def _ground_area(
    x: _F64,
    in_range: _B,
    view_width_m: _F64,
    max_trail_width_m: float,
) -> list[tuple[int, float]]:
    """``(row, weight)`` of the sampled rows that judge the fill of the ground (weights sum to 1).

    The rows in range whose view on the ground is wider than ``max_trail_width_m`` (nearer ones
    a plausible trail fills from border to border; all rows in range if none is that wide),
    each weighed by the depth of ground it stands for (half the distance to each neighbour):
    the fill is then averaged over distance ahead, not over image rows, which crowd near the
    horizon.
    """
    wide = in_range & (view_width_m > max_trail_width_m)
    ks = np.flatnonzero(wide if np.count_nonzero(wide) >= 2 else in_range)
    if ks.size < 2:
        return [(int(k), 1.0 / ks.size) for k in ks]
    spacing = np.abs(np.gradient(x[ks]))
    total = float(spacing.sum())
    if not (math.isfinite(total) and total > 0):
        return [(int(k), 1.0 / ks.size) for k in ks]
    return [(int(k), float(a) / total) for k, a in zip(ks.tolist(), spacing.tolist(), strict=True)]


def _edge_ground(cam: Camera, rows_f: _F64, u: _F64) -> list[list[tuple[float, float, bool]]]:
    """Ground points ``[row][column] = (x, y, ok)`` of pixel columns ``u`` in rows ``rows_f``.

    The ray through pixel (u, v) is ``a(v) + (u - cx) b`` in the body frame (linear in u for a
    fixed row); written in ``u - cx`` so that a mirrored image gives exactly negated ``y``.
    Invalid points (at or above the horizon) hold finite placeholders.
    """
    rot = cam.rotation
    bx, by, bz = (float(v) for v in rot[:, 0] / cam.fx)
    ra = rot[:, 1:2] * ((rows_f - cam.cy) / cam.fy)[None, :] + rot[:, 2:3]  # (3, R)
    uc = (u - cam.cx)[None, :]  # (1, U)
    dz = ra[2][:, None] + bz * uc
    ok = dz < -1e-9
    t = cam.height_m / -np.minimum(dz, -1e-9)
    gx = cam.forward_offset_m + t * (ra[0][:, None] + bx * uc)
    gy = t * (ra[1][:, None] + by * uc)
    return [
        list(zip(x, y, o, strict=True))
        for x, y, o in zip(gx.tolist(), gy.tolist(), ok.tolist(), strict=True)
    ]


@dataclass
class _Rows:
    """Per tracked row (bottom first), what :func:`observe_trail` measures, as Python lists."""

    rows_v: list[float]
    left: list[float]
    right: list[float]
    mid: list[float]
    left_at_border: list[bool]
    right_at_border: list[bool]
    consistent: list[bool]
    gx: list[float]  # the midpoint on the ground (0 where not valid)
    gy: list[float]
    weights: list[float]
    valid: list[bool]
    n_valid: int
    edges: list[tuple[float, float, float, float]]
    edge_valid: list[tuple[bool, bool]]
    width_m: float
    n_width_rows: int  # rows whose width went into width_m


def _measure_rows(
    tr: TrackedTrail,
    tab: _SizeTables,
    cfg: GeometryConfig,
    prior_width_m: float | None,
    foreign_rows: int = 0,
) -> _Rows:
    """Edges, midpoints on the ground, flags and weights of the tracked rows.

    ``foreign_rows``: in the first (bottom) rows, a run ending at the image border ends at
    another branch of a fork instead (:func:`~trailnav.navigation.observation.observe_trail`
    sets the trunk's edges on the other branches' sides so): the centre is half a width from
    the visible edge, not bounded by the run's midpoint.

    A loop over the few dozen tracked rows in pure Python: numpy's fixed cost per call, paid
    some sixty times a frame, would be most of the geometry's time.
    """
    n = len(tr.row_index)
    n_cols = tab.cols.size
    frac, stride, max_range = cfg.max_edge_jump_frac, tab.stride, cfg.max_range_m
    lpx, rpx, gl_tab, gr_tab = tab.left_px, tab.right_px, tab.ground_left, tab.ground_right
    rows_v = [tab.rows_px[k] for k in tr.row_index]
    left = [lpx[j] for j in tr.start]
    right = [rpx[j] for j in tr.end]
    lb = [j == 0 for j in tr.start]
    rb = [j == n_cols for j in tr.end]
    gl = [gl_tab[k][j] for k, j in zip(tr.row_index, tr.start, strict=True)]
    gr = [gr_tab[k][j] for k, j in zip(tr.row_index, tr.end, strict=True)]
    mid, consistent, valid, gx, gy, weights = [], [], [], [], [], []
    edges: list[tuple[float, float, float, float]] = []
    edge_valid: list[tuple[bool, bool]] = []
    bw = cfg.border_weight
    for i in range(n):
        lo, hi = left[i], right[i]
        # Edge jumps from the row below (tolerance: a fraction of the width + 1 stride).
        steady_l = steady_r = True
        if i:
            tol = frac * (right[i - 1] - left[i - 1]) + stride
            steady_l = abs(lo - left[i - 1]) <= tol
            steady_r = abs(hi - right[i - 1]) <= tol
        mid.append(0.5 * (lo + hi))
        consistent.append(steady_l and steady_r)
        # Ground plane: both edges looked up (every (row, run boundary) pair is in the tables).
        xl, yl, ok_l = gl[i]
        xr, yr, ok_r = gr[i]
        valid.append(ok_l and ok_r)
        # Each edge on its own (one_edge_measurement): the trail's, on the ground, in range,
        # steady.
        ev_l = ok_l and not lb[i] and steady_l and xl <= max_range
        ev_r = ok_r and not rb[i] and steady_r and xr <= max_range
        edge_valid.append((ev_l, ev_r))
        edges.append(
            (xl if ev_l else 0.0, yl if ev_l else 0.0, xr if ev_r else 0.0, yr if ev_r else 0.0)
        )
        gx.append(0.5 * (xl + xr))
        gy.append(0.5 * (yl + yr))
        w = 1.0
        if lb[i]:
            w *= bw
        if rb[i]:
            w *= bw
        weights.append(w)
    # A row cut by one image border: its midpoint is biased towards the image centre. Rebuild it
    # on the ground from the visible edge and the trail width of the nearest fully visible rows.
    both = [a and b for a, b in zip(lb, rb, strict=True)]
    one_side = [v and (a != b) for v, a, b in zip(valid, lb, rb, strict=True)]
    interior = [i for i in range(n) if valid[i] and not (lb[i] or rb[i]) and consistent[i]]
    # Trail width perpendicular to the trail: an image row cuts a trail that runs at an angle
    # to the body's x axis obliquely, over width / cos(angle).
    perp_width: list[float] = []
    if len(interior) >= 2:
        slope = _edge_slope([gx[i] for i in interior], [gy[i] for i in interior])
        perp_width = [
            (gl[i][1] - gr[i][1]) / math.sqrt(1.0 + sl * sl)
            for i, sl in zip(interior, slope, strict=True)
        ]
    unbounded: set[int] = set()  # rows cut by one border whose centre is only bounded
    if cfg.reconstructed_weight > 0 and any(one_side):
        half = 0.0
        rebuilt_weight = cfg.reconstructed_weight
        if perp_width:
            widths = sorted(perp_width[:5])
            m = len(widths)
            half = 0.25 * (widths[(m - 1) // 2] + widths[m // 2])  # half the median width
        elif prior_width_m is not None and prior_width_m > 0:
            half = 0.5 * prior_width_m
        elif cfg.fallback_width_m > 0:
            half = 0.5 * cfg.fallback_width_m  # no row shows both edges: assume a width
            rebuilt_weight = min(rebuilt_weight, cfg.border_weight)
        if half > 0:
            # The centre lies half a width from the visible edge, perpendicular to that edge
            # (not along the body's y axis: a trail curving across the view would be off by
            # half * (1 / cos(angle) - 1), decimetres at 40 degrees). Left edge unknown: the
            # centre is left of the right edge.
            for cut, edge, side in ((lb, gr, 1.0), (rb, gl, -1.0)):
                sel = [i for i in range(n) if one_side[i] and cut[i]]
                if sel:
                    bx, by = _beside_edge(
                        [edge[i][0] for i in sel], [edge[i][1] for i in sel], side * half
                    )
                    for i, x, y in zip(sel, bx, by, strict=True):
                        # The trail goes on beyond the border, so its centre lies at least as
                        # far that way as the visible run's midpoint. A width measured too
                        # narrow (far rows, another camera than the configured one) would put
                        # it on the other side: then the row only bounds the centre, and the
                        # fit does without it (below).
                        if side * (y - gy[i]) >= 0.0 or i < foreign_rows:
                            gx[i], gy[i] = x, y
                        else:
                            unbounded.add(i)
            for i in range(n):
                if one_side[i]:
                    weights[i] = rebuilt_weight
    iw = cfg.inconsistent_weight
    for i in range(n):
        if not consistent[i]:
            weights[i] *= iw
        valid[i] = valid[i] and gx[i] <= max_range
    n_valid = sum(valid)
    drop_both = n_valid - sum(v and b for v, b in zip(valid, both, strict=True)) >= 2
    kept = [i for i in range(n) if valid[i] and not both[i] and i not in unbounded]
    drop_unbounded = len(kept) >= 2
    for i in range(n):
        if drop_unbounded and i in unbounded:
            weights[i] = 0.0
        if drop_both and both[i]:
            # Cut by both borders, a row says nothing about where the centre is; drop it
            # unless nothing else was seen (an all-trail view: found, centred, low confidence).
            weights[i] = 0.0
        if not valid[i]:
            gx[i] = gy[i] = weights[i] = 0.0
    width_m = sorted(perp_width)[(len(perp_width) - 1) // 2] if perp_width else 0.0
    return _Rows(
        rows_v=rows_v,
        left=left,
        right=right,
        mid=mid,
        left_at_border=lb,
        right_at_border=rb,
        consistent=consistent,
        gx=gx,
        gy=gy,
        weights=weights,
        valid=valid,
        n_valid=n_valid,
        edges=edges,
        edge_valid=edge_valid,
        width_m=width_m,
        n_width_rows=len(perp_width),
    )
