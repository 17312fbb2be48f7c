"""Observation: measuring the trail in one class map, and its plausibility.

:func:`observe_trail` runs the trail geometry's pipeline on one class map: it checks the map
(:func:`validate_class_map`), finds and tracks the trail's runs
(:mod:`~trailnav.navigation.runs`), measures the tracked rows (:mod:`~trailnav.navigation.rows`),
fits them (:mod:`~trailnav.navigation.fits`) and returns the
:class:`~trailnav.types.TrailObservation`, with :func:`trail_plausibility` judging how far the
tracked region looks like a walkable trail. :func:`one_edge_measurement` measures the trail
from one of its edges alone, given its width; :func:`empty_observation` is the NaN-free
"nothing found" observation.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import GeometryConfig
from trailnav.errors import GeometryError
from trailnav.navigation.fits import _beside_edge, chord_span, fit_path, paper_yaw, path_at_body
from trailnav.navigation.rows import _measure_rows, _size_tables, _SizeTables
from trailnav.navigation.runs import _sample_columns, _trail_runs, track_trail
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE, TrailObservation

__all__ = [
    "centreline_measurement",
    "empty_observation",
    "observe_trail",
    "one_edge_measurement",
    "trail_plausibility",
    "validate_class_map",
]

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

    Returns:
        The observation; ``found`` is False (with zeros, never NaN) when there is no trail.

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
    n = len(tr.row_index)
    if n == 0:
        return empty_observation(w, h, stamp_s)

    rows = _measure_rows(tr, tab, cfg, prior_width_m)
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
        fill = 0.0
        rs, st, en = runs.row_start, runs.start, runs.end
        for k, a in tab.ground_area:
            fill += a * sum(en[j] - st[j] for j in range(rs[k], rs[k + 1]))
        fill_fraction = fill / tab.cols.size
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


def trail_plausibility(
    cfg: GeometryConfig,
    *,
    width_m: float,
    width_rows_fraction: float,
    prior_width_m: float | None,
    fill_fraction: float,
    seen_length_m: float,
    pixel_confidence: float | None,
    start_row: int,
    start_rows: int,
    curvature_1_m: float,
) -> tuple[float, str]:
    """How far a tracked trail looks like a walkable trail: ``(plausibility, reasons)``.

    The product of the terms of :class:`~trailnav.config.GeometryConfig` (each in [0, 1],
    falling linearly from its threshold) and the terms that fell, as text.

    Args:
        cfg: the thresholds.
        width_m: median ground width of the rows showing both edges (0: none; not judged).
        width_rows_fraction: the fraction of the tracked rows that ``width_m`` comes from; below
            ``cfg.min_width_rows_fraction`` the width is judged only for being too wide.
        prior_width_m: the width remembered from earlier frames (None: none yet).
        fill_fraction: the traversable fraction of the ground in view, area-weighted.
        seen_length_m: how far the trail's midpoints on the ground reach, nearest to farthest.
        pixel_confidence: the segmenter's mean confidence inside the trail (None: no map).
        start_row: the sampled row (0 the bottom one) the trail starts in.
        start_rows: how many sampled rows the start is looked for in.
        curvature_1_m: the curvature of the frame's fitted path (left turn +).

    >>> from trailnav.config import GeometryConfig
    >>> p, why = trail_plausibility(GeometryConfig(), width_m=4.2, width_rows_fraction=0.5,
    ...     prior_width_m=None,
    ...     fill_fraction=0.5, seen_length_m=3.0, pixel_confidence=0.9, start_row=0,
    ...     start_rows=16, curvature_1_m=0.1)
    >>> round(p, 2), why
    (0.2, 'trail 4.20 m wide')
    """
    terms: list[tuple[float, str]] = []
    if width_m > 0:
        lo, hi = cfg.min_trail_width_m, cfg.max_trail_width_m
        measured = width_rows_fraction >= cfg.min_width_rows_fraction
        if width_m > hi:
            terms.append((1.0 - (width_m - hi) / (0.5 * hi), f"trail {width_m:.2f} m wide"))
        elif width_m < lo and measured:
            terms.append((2.0 * width_m / lo - 1.0, f"trail {width_m:.2f} m wide"))
        if measured and prior_width_m is not None and prior_width_m > 0:
            ratio = max(width_m / prior_width_m, prior_width_m / width_m)
            r = cfg.max_width_change_ratio
            if ratio > r:
                terms.append(
                    (2.0 - ratio / r, f"width {width_m:.2f} m against {prior_width_m:.2f} m")
                )
    k_max, k_abs = cfg.max_trail_curvature_1_m, abs(curvature_1_m)
    if k_max > 0 and k_abs > k_max:
        terms.append((2.0 - k_abs / k_max, f"bends at {1.0 / k_abs:.2f} m radius"))
    if seen_length_m < cfg.min_seen_length_m:
        terms.append(
            (seen_length_m / cfg.min_seen_length_m, f"seen {seen_length_m:.2f} m ahead only")
        )
    f, f0 = cfg.max_ground_fill_fraction, cfg.zero_ground_fill_fraction
    if fill_fraction > f:
        terms.append(
            (
                (f0 - fill_fraction) / (f0 - f),
                f"traversable {100 * fill_fraction:.0f} % of the ground",
            )
        )
    if pixel_confidence is not None and pixel_confidence < cfg.full_pixel_confidence:
        lo = cfg.min_pixel_confidence
        terms.append(
            (
                (pixel_confidence - lo) / (cfg.full_pixel_confidence - lo),
                f"pixel confidence {pixel_confidence:.2f}",
            )
        )
    if start_row > 0 and cfg.start_rows_weight > 0:
        terms.append(
            (
                1.0 - cfg.start_rows_weight * start_row / max(1, start_rows),
                f"starts {start_row} rows above the bottom",
            )
        )
    p = 1.0
    for t, _ in terms:
        p *= min(1.0, max(0.0, t))
    return p, "; ".join(why for _, why in terms)


def one_edge_measurement(
    obs: TrailObservation, side: str, width_m: float, cfg: GeometryConfig
) -> tuple[tuple[float, float, float], tuple[float, float]] | None:
    """The trail measured from one of its edges alone, given its width.

    The centreline is rebuilt half of ``width_m`` inside the ``side`` ("left" or "right") edge,
    perpendicular to it, on every row where that edge is the trail's (``edge_valid``), then
    fitted and measured as :func:`observe_trail` does. A patch of grass or a verge taken for
    trail widens the trail on one side and leaves the other edge where it was, so when the
    midline disagrees with a tracked estimate, the untouched edge still agrees with it
    (:class:`~trailnav.navigation.filter.MotionKalmanFilter` tries both).

    Returns:
        ``((offset, heading, curvature), chord_m)``, or None when the edge shows on fewer than
        ``cfg.min_rows`` rows or the width is below ``cfg.min_trail_width_m``.
    """
    if side not in ("left", "right"):
        raise GeometryError(f"one_edge_measurement.side: expected 'left' or 'right', got {side!r}")
    if not (obs.found and math.isfinite(width_m) and width_m >= cfg.min_trail_width_m):
        return None  # no width, or one no trail has (``min_trail_width_m``)
    if obs.edge_valid.size == 0:
        return None
    k = 0 if side == "left" else 1
    sel = obs.edge_valid[:, k]
    if int(np.count_nonzero(sel)) < max(cfg.min_rows, 2):
        return None
    # The centre lies right of the left edge (y smaller) and left of the right one.
    inward = -0.5 * width_m if side == "left" else 0.5 * width_m
    bx, by = _beside_edge(
        obs.edges_body_m[sel, 2 * k].tolist(), obs.edges_body_m[sel, 2 * k + 1].tolist(), inward
    )
    cx = np.array(bx)
    return centreline_measurement(cx, np.array(by), np.ones(cx.size), cfg)


def centreline_measurement(
    x: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    w: npt.NDArray[np.float64],
    cfg: GeometryConfig,
) -> tuple[tuple[float, float, float], tuple[float, float]] | None:
    """The look-ahead measurement of centreline points ``(x, y)`` on the ground (weights ``w``).

    Fitted and measured as :func:`observe_trail` does (:func:`fit_path`, :func:`path_at_body`).

    Returns:
        ``((offset, heading, curvature), chord_m)``, or None when the fit is not finite.
    """
    coef = fit_path(x, y, w, cfg.fit_order)
    x_lo, x_hi = float(x.min()), float(x.max())
    z = path_at_body(coef, cfg.near_m, cfg.far_m, x_lo, x_hi)
    if not all(math.isfinite(v) for v in z):
        return None
    return z, chord_span(cfg.near_m, cfg.far_m, x_lo, x_hi)
