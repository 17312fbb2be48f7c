"""Observation: measuring the trail in one class map.

:func:`observe_trail` runs the trail geometry's pipeline on one class map: it checks the map
(:func:`validate_class_map`), finds and tracks the trail's runs
(:mod:`~trailnav.navigation.runs`), measures the tracked rows (:mod:`~trailnav.navigation.rows`),
fits them (:mod:`~trailnav.navigation.fits`) and returns the
:class:`~trailnav.types.TrailObservation`, with the plausibility rules
(:func:`~trailnav.navigation.plausibility.trail_plausibility`) judging how far the tracked
region looks like a walkable trail. :func:`empty_observation` is the NaN-free "nothing found"
observation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import ForkConfig, GeometryConfig
from trailnav.config.forks import Choice
from trailnav.errors import GeometryError
from trailnav.navigation.branches import find_fork
from trailnav.navigation.fits import chord_span, fit_path, paper_yaw, path_at_body
from trailnav.navigation.plausibility import trail_plausibility
from trailnav.navigation.rows import _measure_rows, _size_tables, _SizeTables
from trailnav.navigation.runs import (
    Runs,
    TrackedTrail,
    _sample_columns,
    _trail_runs,
    track_trail,
)
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE, Branch, TrailObservation

__all__ = ["empty_observation", "observe_trail", "straightest", "validate_class_map"]

_VALID_CLASSES = (TRAVERSABLE, UNTRAVERSABLE, SKY, IGNORE)


def validate_class_map(class_map: object) -> npt.NDArray[np.uint8]:
    """Check a class map at the API boundary and return it as uint8.

    Accepted: a 2-D numpy array (H, W), H and W >= 2, of any integer dtype (uint8 is used as is;
    other integer dtypes, e.g. the int64 of an argmax, are range-checked and converted), with
    values in {0 traversable, 1 untraversable, 2 sky, 255 ignore}. Booleans and floats are
    rejected: a probability map or a mask is not a class map.

    Raises:
        GeometryError: naming what was expected and what was given.
    """
    if not isinstance(class_map, np.ndarray):
        raise GeometryError(
            f"class map: expected a numpy array (H, W) of class ids, got {type(class_map).__name__}"
        )
    if class_map.ndim != 2:
        raise GeometryError(
            f"class map: expected a 2-D (H, W) array of class ids, got shape {class_map.shape}; "
            "pass the per-pixel argmax of the segmenter, not scores or an RGB image"
        )
    if class_map.dtype == np.bool_ or class_map.dtype.kind not in "ui":
        raise GeometryError(
            f"class map: expected an integer dtype (uint8 preferred), got {class_map.dtype}; "
            "convert scores with argmax(axis=-1).astype(np.uint8)"
        )
    h, w = class_map.shape
    if h < 2 or w < 2:
        raise GeometryError(f"class map: expected at least 2x2 pixels, got {w}x{h}")
    cm = class_map
    if cm.dtype != np.uint8:
        lo, hi = int(cm.min()), int(cm.max())
        if lo < 0 or hi > 255:
            bad = lo if lo < 0 else hi
            raise GeometryError(
                f"class map: value {bad} is not a class id; expected values in {_VALID_CLASSES}"
            )
        cm = cm.astype(np.uint8)
    if int(cm.max()) > SKY:
        # uint8 wrap-around: 0, 1, 2 -> 253..255 and 255 -> 252; values 3..254 -> 0..251.
        bad_mask = (cm - np.uint8(3)) < np.uint8(252)
        if bad_mask.any():
            found = np.unique(cm[bad_mask])[:5].tolist()
            raise GeometryError(
                f"class map: values {found} are not class ids; expected values in "
                f"{_VALID_CLASSES} (0 traversable, 1 untraversable, 2 sky, 255 ignore); "
                "is this a colour overlay or a Cityscapes labelIds image?"
            )
    return cm


def empty_observation(width: int, height: int, stamp_s: float = 0.0) -> TrailObservation:
    """A NaN-free "nothing found" observation for a ``width`` x ``height`` map."""
    f = np.zeros(0)
    b = np.zeros(0, dtype=bool)
    return TrailObservation(
        found=False,
        rows_v=f,
        left_u=f,
        right_u=f,
        mid_u=f,
        left_at_border=b,
        right_at_border=b,
        edge_consistent=b,
        start_px=None,
        yaw_pixel_rad=0.0,
        mid_body_m=np.zeros((0, 2)),
        weights=f,
        lateral_offset_m=0.0,
        heading_error_rad=0.0,
        curvature_1_m=0.0,
        yaw_metric_rad=0.0,
        confidence=0.0,
        image_width=width,
        image_height=height,
        stamp_s=stamp_s,
        ground_valid=b,
    )


def observe_trail(
    class_map: npt.NDArray[np.integer],
    cfg: GeometryConfig,
    camera: Camera,
    stamp_s: float = 0.0,
    confidence: npt.NDArray[np.floating] | None = None,
    *,
    prior_width_m: float | None = None,
    fork: ForkConfig | None = None,
    choose: Callable[[tuple[Branch, ...]], int | None] | None = None,
    shares_trunk: bool = False,
    keep_side: Choice | None = None,
    _tables: _SizeTables | None = None,
) -> TrailObservation:
    """Find the trail in a class map of any resolution and measure it.

    Args:
        class_map: (H, W) class ids, see :func:`validate_class_map`.
        cfg: geometry settings.
        camera: the camera that took the image, at any resolution (it is scaled to the map).
        stamp_s: capture time, copied into the observation.
        confidence: optional (H, W) per-pixel confidence in [0, 1] of the segmenter.
        prior_width_m: the trail width remembered from earlier frames; used instead of
            ``cfg.fallback_width_m`` to rebuild rows cut by one border when this frame shows
            no row with both edges (a wide trail, or one curving out of view).
        fork: how a fork is seen (:mod:`~trailnav.navigation.branches`); None: forks are not
            looked for (the run overlapping the trail most is followed).
        choose: at a fork, the index of the branch to take among the measured branches
            (left to right), or None to take none yet (the observation is then the trail's as
            without a fork, with the branches in ``branches``); None: :func:`straightest`.
        shares_trunk: a fork is near, met on a trail: the fill of the ground counts the
            tracked runs only (a branch beside is a trail too) and, at the fork, each branch's
            own runs and a share of the trunk's (the trunk widens into the branches); False:
            every traversable run, as without a fork.
        keep_side: the side the intent asks for at the next junction, met on a trail (None:
            none). Where no row splits but the tracked run widens to ``fork.widening_factor``
            times the remembered width, as where a T-junction's or a crossing's arms leave
            sideways, those rows are measured as the trail's width from the edge on that side
            (within ``cfg.max_range_m``, where that edge goes on from the trunk's; see
            :func:`_keep_side`): the opening on the other side neither pulls the midline nor
            fills the ground, and the asked arm is followed as a bend.

    Returns:
        The observation; ``found`` is False (with zeros, never NaN) when there is no trail. At
        a fork it is the taken branch's, with every branch in ``branches``.

    Raises:
        GeometryError: bad class map or confidence map.
    """
    cm = validate_class_map(class_map)
    h, w = cm.shape
    if confidence is not None:
        if not isinstance(confidence, np.ndarray) or confidence.shape != cm.shape:
            shape = getattr(confidence, "shape", None)
            raise GeometryError(
                f"confidence map: expected shape {cm.shape} like the class map, got {shape}"
            )
        if confidence.dtype.kind not in "fui" or confidence.dtype == np.bool_:
            raise GeometryError(
                f"confidence map: expected a float array in [0, 1], got {confidence.dtype}"
            )
    tab = _tables if _tables is not None else _size_tables(cfg, camera, w, h)
    row_step = tab.stride * cfg.row_step_px
    runs = _trail_runs(cm, tab.cols, tab.col_slices, row_step, cfg.min_run_width_px, tab.row_range)
    centre = (w - 1) / 2.0
    tr = track_trail(
        runs, tab.left_px, tab.right_px, centre, cfg.join_tolerance_px, tab.max_start_row
    )

    if not tr.row_index:
        return empty_observation(w, h, stamp_s)
    split = None
    if fork is not None:
        split = find_fork(
            runs,
            tr,
            tab.left_px,
            tab.right_px,
            tab.ground_left,
            tab.ground_right,
            cfg.join_tolerance_px,
            fork.min_branch_rows,
            fork.min_gap_m,
        )
    # near a fork met on a trail, the other branch beside this one is not in its fill
    own = 1 if shares_trunk else 0
    if split is None:
        if fork is not None and keep_side is not None and prior_width_m:
            kept = _keep_side(
                tr,
                tab,
                prior_width_m,
                fork.widening_factor,
                keep_side,
                fork.min_branch_rows,
                cfg.max_range_m,
            )
            if kept is not None:
                obs = _measure(cm, kept, runs, tab, cfg, stamp_s, confidence, prior_width_m, 1)
                open_ground = _ground_fill(runs, tab) > cfg.max_ground_fill_fraction
                return replace(obs, kept_side=keep_side, kept_open=open_ground)
        return _measure(cm, tr, runs, tab, cfg, stamp_s, confidence, prior_width_m, own)
    if prior_width_m is None:
        # No width remembered yet: the trail's, as this frame shows it before the fork.
        plain = _measure(cm, tr, runs, tab, cfg, stamp_s, confidence, None)
        prior_width_m = plain.width_m or None
    n = len(split.branches)
    seen = [
        _measure(
            cm,
            _own_edges(b, split.trunk_rows, i, n, tab.cols.size),
            runs,
            tab,
            cfg,
            stamp_s,
            confidence,
            prior_width_m,
            n if shares_trunk else 0,
            split.trunk_rows,
            b,
        )
        for i, b in enumerate(split.branches)
    ]
    branches = tuple(
        _branch(o, b, split.trunk_rows, tab) for o, b in zip(seen, split.branches, strict=True)
    )
    taken = (choose or straightest)(branches)
    if taken is None:
        # The fork is not taken yet: the trail as without one, the branches beside it.
        obs = _measure(cm, tr, runs, tab, cfg, stamp_s, confidence, prior_width_m, own)
        return replace(obs, branches=branches)
    if not 0 <= taken < len(branches):
        raise GeometryError(f"fork: branch {taken} chosen of {len(branches)}")
    return replace(seen[taken], branches=branches, branch_index=taken)


def _own_edges(tr: TrackedTrail, trunk_rows: int, i: int, n: int, n_cols: int) -> TrackedTrail:
    """Branch ``i`` of ``n`` with the trunk's edges on the other branches' sides unknown.

    Below the fork the trunk widens into every branch: its left edge is the leftmost
    branch's, its right edge the rightmost's. For the leftmost branch the trunk's right edge
    is taken as unknown (as if at the image border), so its midpoints are rebuilt from the
    left edge and the trail's width (not bounded by the run's midpoint, as a run cut by the
    border is), and likewise for the others; the fork's branches do not pull the chosen one's
    midline to their side.
    """
    starts, ends = list(tr.start), list(tr.end)
    for j in range(trunk_rows):
        if i > 0:
            starts[j] = 0
        if i < n - 1:
            ends[j] = n_cols
    return TrackedTrail(tr.row_index, starts, ends)


def _ground_fill(runs: Runs, tab: _SizeTables) -> float:
    """The traversable fraction of the ground in view: every run, weighed by its area."""
    rs, st, en = runs.row_start, runs.start, runs.end
    fill = 0.0
    for k, a in tab.ground_area:
        fill += a * sum(en[j] - st[j] for j in range(rs[k], rs[k + 1]))
    return fill / tab.cols.size


def _keep_side(
    tr: TrackedTrail,
    tab: _SizeTables,
    width_m: float,
    factor: float,
    side: Choice,
    trunk_rows: int,
    max_range_m: float,
) -> TrackedTrail | None:
    """The tracked rows with those much wider than the trail cut to its width on ``side``.

    A row above the first ``trunk_rows`` and within ``max_range_m`` (farther, a column of the
    image spans too much ground to tell) whose run on the ground is at least ``factor`` times
    ``width_m`` and 0.5 m wider keeps ``width_m`` of it: from its left edge (``left``), from
    its right edge (``right``), or about the trunk's line (``straight``), where that edge goes
    on from the trunk's: within half the trail's width and 0.2 m of the line through the
    trunk's own edges on that side below the first such row (not the image border;
    ``straight``: through its midpoints, crossing the run). An edge that leaves that line is an
    opening on the side asked for, measured as it is (it leads that way); beside a trunk of
    fewer than two such rows nothing is kept. On a flat ground a row's ground position is
    linear in its column. None: no row is kept.
    """
    wide_m = max(factor * width_m, width_m + 0.5)
    n_cols = tab.cols.size
    rows = []
    for k, st, en in zip(tr.row_index, tr.start, tr.end, strict=True):
        xl, yl, ok_l = tab.ground_left[k][st]
        xr, yr, ok_r = tab.ground_right[k][en]
        ok = ok_l and ok_r
        x = 0.5 * (xl + xr)
        rows.append((x, yl, yr, ok and x <= max_range_m and yl - yr >= wide_m, ok))
    wide = [i for i in range(trunk_rows, len(rows)) if rows[i][3]]
    if not wide:
        return None
    # The trunk's line on the side kept to, y = a + b x, through its first and last rows
    # below the first wide one that show it.
    below = [
        (x, yl if side == "left" else yr if side == "right" else 0.5 * (yl + yr))
        for (x, yl, yr, _, ok), st, en in zip(
            rows[: wide[0]], tr.start[: wide[0]], tr.end[: wide[0]], strict=True
        )
        if ok and (side != "left" or st > 0) and (side != "right" or en < n_cols)
    ]
    if len(below) < 2 or below[-1][0] <= below[0][0]:
        return None
    (x0, y0), (x1, y1) = below[0], below[-1]
    b = (y1 - y0) / (x1 - x0)
    a = y0 - b * x0
    tolerance = 0.5 * width_m + 0.2
    starts, ends = list(tr.start), list(tr.end)
    kept = False
    for i in wide:
        x, yl, yr, _, _ = rows[i]
        st, en = tr.start[i], tr.end[i]
        per_m = (en - st) / (yl - yr)  # columns per metre across the row
        cols = max(1, round(width_m * per_m))
        y = a + b * x
        if side == "left" and abs(yl - y) <= tolerance:
            ends[i] = min(en, st + cols)
        elif side == "right" and abs(yr - y) <= tolerance:
            starts[i] = max(st, en - cols)
        elif side == "straight":
            lo = st + round((yl - (y + 0.5 * width_m)) * per_m)
            hi = st + round((yl - (y - 0.5 * width_m)) * per_m)
            if not max(lo, st) < min(hi, en):
                continue
            starts[i], ends[i] = max(lo, st), min(hi, en)
        else:
            continue
        kept = True
    return TrackedTrail(tr.row_index, starts, ends) if kept else None


def straightest(branches: Sequence[Branch]) -> int:
    """The branch whose direction is nearest straight ahead (the choice without an intent)."""
    return min(range(len(branches)), key=lambda i: abs(branches[i].direction_rad))


def _ground_mids(tr: TrackedTrail, tab: _SizeTables) -> list[tuple[float, float] | None]:
    """Each tracked row's midpoint on the ground, whatever its range (None: above the horizon)."""
    out: list[tuple[float, float] | None] = []
    for k, st, en in zip(tr.row_index, tr.start, tr.end, strict=True):
        xl, yl, okl = tab.ground_left[k][st]
        xr, yr, okr = tab.ground_right[k][en]
        out.append((0.5 * (xl + xr), 0.5 * (yl + yr)) if okl and okr else None)
    return out


def _branch(obs: TrailObservation, tr: TrackedTrail, first: int, tab: _SizeTables) -> Branch:
    """A fork's branch from its measured trail, whose own rows start at index ``first``.

    Its direction is from the trunk's last midpoint to the branch's farthest one on the
    ground, beyond the fits' range too: a fork is often seen before its branches are in it.
    """
    mids = _ground_mids(tr, tab)
    own = [m for m in mids[first:] if m is not None]
    trunk = [m for m in mids[:first] if m is not None]
    origin = trunk[-1] if trunk else (own[0] if own else (0.0, 0.0))
    far = own[-1] if own else origin
    if far == origin:
        direction = obs.heading_error_rad
    else:
        direction = math.atan2(far[1] - origin[1], far[0] - origin[0])
    return Branch(
        lateral_offset_m=obs.lateral_offset_m,
        heading_error_rad=obs.heading_error_rad,
        curvature_1_m=obs.curvature_1_m,
        width_m=obs.width_m,
        confidence=obs.confidence,
        direction_rad=direction,
        fork_m=own[0][0] if own else origin[0],
    )


def _measure(
    cm: npt.NDArray[np.uint8],
    tr: TrackedTrail,
    runs: Runs,
    tab: _SizeTables,
    cfg: GeometryConfig,
    stamp_s: float,
    confidence: npt.NDArray[np.floating] | None,
    prior_width_m: float | None,
    branches: int = 0,
    first_own: int = 0,
    spans: TrackedTrail | None = None,
) -> TrailObservation:
    """The observation of the tracked rows ``tr`` (at least one).

    At a fork of ``branches`` branches, ``tr`` is one of them (with the trunk's edges on the
    others' sides unknown) and its own rows start at index ``first_own`` (the trunk's are
    before); ``spans`` is the branch as tracked, whose runs judge the fill of the ground.
    """
    h, w = cm.shape
    n = len(tr.row_index)
    rows = _measure_rows(tr, tab, cfg, prior_width_m, first_own)
    valid = rows.valid
    n_valid = rows.n_valid
    found = n >= cfg.min_rows and n_valid >= 2
    offset = heading = curvature = yaw_m = conf = 0.0
    plaus, implausible = 1.0, ""
    chord = (cfg.near_m, cfg.far_m)
    # Few numpy calls from here on: each costs microseconds, more right after an inference.
    if found:
        gxl = [x for x, v in zip(rows.gx, valid, strict=True) if v]
        gyl = [y for y, v in zip(rows.gy, valid, strict=True) if v]
        wl = [x for x, v in zip(rows.weights, valid, strict=True) if v]
        gxv, gyv = np.array(gxl), np.array(gyl)
        coef = fit_path(gxv, gyv, np.array(wl), cfg.fit_order)
        used = [x > 0 for x in wl]
        n_used = sum(used)
        xs = [x for x, u in zip(gxl, used, strict=True) if u] if n_used else gxl
        x_lo, x_hi = min(xs), max(xs)
        offset, heading, curvature = path_at_body(coef, cfg.near_m, cfg.far_m, x_lo, x_hi)
        chord = chord_span(cfg.near_m, cfg.far_m, x_lo, x_hi)
        if 2 <= n_used < len(wl):
            gxv = np.array(xs)
            gyv = np.array([y for y, u in zip(gyl, used, strict=True) if u])
        yaw_m = paper_yaw(gyv, gxv)
        expected = max(float(cfg.min_rows), cfg.expected_rows_fraction * tab.n_expected)
        row_term = min(1.0, n_valid / expected)
        consistency_term = sum(rows.consistent) / n
        pix_term = 1.0
        if confidence is not None:
            # (N, n): the tracked rows only; NaN counts as 0 (fmax), then clipped into [0, 1].
            picked = confidence[[tab.rows_int[k] for k in tr.row_index]]
            cg = _sample_columns(picked, tab.cols, tab.col_slices, np.float64)
            np.minimum(np.fmax(cg, 0.0, out=cg), 1.0, out=cg)
            inside = tab.from_sample[tr.start]  # the samples of each tracked run
            inside &= tab.before_sample[tr.end]
            np.multiply(cg, inside, out=cg)
            n_inside = sum(tr.end) - sum(tr.start)
            pix_term = float(np.sum(cg) / max(1, n_inside))
        if branches:
            # The other branches are trails too: the fill of this branch's own runs, and of
            # the trunk's (below the fork, shared by the branches) a share each.
            fill = 0.0
            sp = spans or tr
            own = {
                k: (e - s) / (1 if i >= first_own else branches)
                for i, (k, s, e) in enumerate(zip(sp.row_index, sp.start, sp.end, strict=True))
            }
            for k, a in tab.ground_area:
                fill += a * own.get(k, 0)
            fill_fraction = fill / tab.cols.size
        else:
            fill_fraction = _ground_fill(runs, tab)
        # Edges at the image border count against the confidence, except, where the ground
        # is not mostly traversable, in rows where the trail (as wide as this frame measures
        # it, or as remembered) is wider than the view: a wide trail runs off both borders
        # there as it should, while a field called traversable runs off them everywhere.
        trail_w = rows.width_m if rows.n_width_rows else (prior_width_m or 0.0)
        trail_w *= fill_fraction <= cfg.max_ground_fill_fraction
        view_w = tab.view_width_m
        at_border = 0
        for k, lb_k, rb_k in zip(
            tr.row_index, rows.left_at_border, rows.right_at_border, strict=True
        ):
            if not (lb_k and rb_k and view_w[k] < trail_w):
                at_border += lb_k + rb_k
        border_term = 1.0 - 0.5 * at_border / n
        plaus, implausible = trail_plausibility(
            cfg,
            width_m=rows.width_m,
            width_rows_fraction=rows.n_width_rows / n,
            prior_width_m=prior_width_m,
            fill_fraction=fill_fraction,
            seen_length_m=max(gxl) - min(gxl),
            pixel_confidence=pix_term if confidence is not None else None,
            start_row=tr.row_index[0],
            start_rows=tab.max_start_row + 1,
            curvature_1_m=curvature,
        )
        conf = min(1.0, max(0.0, row_term * consistency_term * border_term * pix_term))
    # Per-row fields in two arrays (their rows are the fields): two conversions instead of nine.
    rows_v, left, right, mid, weights = np.array(
        [rows.rows_v, rows.left, rows.right, rows.mid, rows.weights]
    )
    lb, rb, consistent, ground_valid = np.array(
        [rows.left_at_border, rows.right_at_border, rows.consistent, valid]
    )
    # The paper's yaw in the image: x right, y counted upwards from the start point.
    yaw_px = 0.0
    if n > 1:
        num = float(mid.sum()) - n * rows.mid[0]
        den = n * rows.rows_v[0] - float(rows_v.sum())
        yaw_px = math.atan2(num, den)
    return TrailObservation(
        found=found,
        rows_v=rows_v,
        left_u=left,
        right_u=right,
        mid_u=mid,
        left_at_border=lb,
        right_at_border=rb,
        edge_consistent=consistent,
        start_px=(rows.mid[0], rows.rows_v[0]),
        yaw_pixel_rad=yaw_px,
        mid_body_m=np.array(list(zip(rows.gx, rows.gy, strict=True))),
        weights=weights,
        lateral_offset_m=offset,
        heading_error_rad=heading,
        curvature_1_m=curvature,
        yaw_metric_rad=yaw_m,
        confidence=conf,
        image_width=w,
        image_height=h,
        stamp_s=stamp_s,
        ground_valid=ground_valid,
        chord_m=chord,
        width_m=rows.width_m,
        edges_body_m=np.array(rows.edges),
        edge_valid=np.array(rows.edge_valid),
        plausibility=plaus,
        implausible=implausible,
    )
