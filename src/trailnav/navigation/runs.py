"""Runs and tracking: the sampled grid of a class map, its traversable runs, the tracked trail.

The first steps of :func:`~trailnav.navigation.observation.observe_trail`, as pure functions:
:func:`sample_grid` picks the sampled columns (mirror-symmetric about the image centre) and rows
(bottom first), :func:`subsample` reads a map at them, :func:`find_runs` finds every
traversable run of every sampled row at once (one difference and one nonzero over the whole
subsampled map), and :func:`track_trail` follows the trail's run from the bottom rows upwards,
keeping in each row the run that continues the previous one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from trailnav.types import TRAVERSABLE

__all__ = [
    "Runs",
    "TrackedTrail",
    "continue_run",
    "find_runs",
    "sample_grid",
    "subsample",
    "track_trail",
]

_I64 = npt.NDArray[np.intp]
_B = npt.NDArray[np.bool_]


def sample_grid(
    width: int, height: int, downsample_width_px: int, row_step_px: int
) -> tuple[_I64, _I64, int]:
    """Sampled columns (left to right) and rows (bottom first) of a ``width`` x ``height`` map.

    The stride is ``round(width / downsample_width_px)`` (at least 1) in both directions; rows
    are taken every ``row_step_px`` strides from the bottom row up. The columns are placed
    symmetrically about ``(width - 1) / 2``: column ``c`` is sampled iff ``width - 1 - c`` is.

    Returns:
        cols: (n,) sampled column indices, increasing.
        rows: (R,) sampled row indices, decreasing (bottom row first).
        stride: the stride in pixels.
    """
    stride = max(1, round(width / max(1, downsample_width_px)))
    n = width // stride
    if (n - width) % 2:
        n -= 1  # same parity as the width, so the sample set can be mirror-symmetric
    if n < 2:
        stride, n = 1, width
    centre = (width - 1) / 2.0
    k = np.arange((n + 1) // 2)
    left = np.floor(centre - ((n - 1) / 2.0 - k) * stride).astype(np.intp)
    cols = np.concatenate([left, (width - 1 - left[: n // 2])[::-1]])
    rows = np.arange(height - 1, -1, -stride * row_step_px, dtype=np.intp)
    return cols, rows, stride


@dataclass(frozen=True)
class Runs:
    """Traversable runs of every sampled row, in sample-index units.

    Attributes:
        row_start: (R + 1,) runs of row ``k`` are ``start[row_start[k]:row_start[k + 1]]``.
        start: first sample index of each run.
        end: one past the last sample index of each run.
    """

    row_start: list[int]
    start: list[int]
    end: list[int]


def find_runs(trav: _B, min_width: int) -> Runs:
    """All runs of True in each row of ``trav`` (R, n), at least ``min_width`` samples wide.

    Vectorised over the whole sampled map: one difference and one nonzero over all rows. Each
    padded row starts and ends with False, so in the flattened differences run starts and run
    ends strictly alternate.
    """
    r, n = trav.shape
    padded = np.zeros((r, n + 2), dtype=np.bool_)
    padded[:, 1:-1] = trav
    return _padded_runs(padded, min_width)


def _padded_runs(padded: _B, min_width: int, row_range: _I64 | None = None) -> Runs:
    """:func:`find_runs` of ``padded[:, 1:-1]``, given with its False first and last columns.

    The differences are taken over the flattened array: the padding makes every row begin and
    end with False, so no transition crosses from one row into the next, and a run's start and
    end are their flat positions modulo the padded width. ``row_range`` is
    ``np.arange(R + 1)`` (passed in by callers that keep it).
    """
    r, n2 = padded.shape
    flat = padded.reshape(-1)
    idx = np.flatnonzero(flat[1:] != flat[:-1])  # (2 * runs,): a run is [start, end) in samples
    starts, ends = idx[0::2], idx[1::2]
    if min_width > 1:
        keep = (ends - starts) >= min_width
        starts, ends = starts[keep], ends[keep]
    rows, first = np.divmod(starts, n2)
    bounds = np.arange(r + 1) if row_range is None else row_range
    row_start = np.searchsorted(rows, bounds)
    return Runs(row_start.tolist(), first.tolist(), (ends % n2).tolist())


def _column_slices(cols: _I64) -> tuple[slice, slice] | None:
    """The sampled columns as two regular slices (left and right half), if they are."""
    n = cols.size
    nl = (n + 1) // 2
    if nl == n or n < 2:
        return None
    step = int(cols[1] - cols[0]) if nl > 1 else 1
    rstep = int(cols[nl + 1] - cols[nl]) if n - nl > 1 else 1
    return (
        slice(int(cols[0]), int(cols[nl - 1]) + 1, step),
        slice(int(cols[nl]), int(cols[-1]) + 1, rstep),
    )


def _sample_columns(
    rows: npt.NDArray[np.generic],
    cols: _I64,
    slices: tuple[slice, slice] | None,
    dtype: npt.DTypeLike | None = None,
) -> npt.NDArray[np.generic]:
    """``rows[:, cols]``, optionally converted to ``dtype``.

    By two strided slices where the columns allow it: several times faster than fancy indexing.
    """
    if slices is None:
        picked = rows[:, cols]
        return picked if dtype is None else picked.astype(dtype)
    return np.concatenate((rows[:, slices[0]], rows[:, slices[1]]), axis=1, dtype=dtype)


def subsample(image: npt.NDArray[np.generic], cols: _I64, row_step: int) -> npt.NDArray[np.generic]:
    """``image`` at the rows ``H-1, H-1-row_step, ...`` and the columns of :func:`sample_grid`.

    Uses two strided slices (the left and right halves of the symmetric column set are each
    regular), which is several times faster than fancy indexing.
    """
    return _sample_columns(image[::-1][::row_step], cols, _column_slices(cols))


def _trail_runs(
    class_map: npt.NDArray[np.uint8],
    cols: _I64,
    slices: tuple[slice, slice],
    row_step: int,
    min_width: int,
    row_range: _I64,
) -> Runs:
    """:func:`find_runs` of ``subsample(class_map, ...) == TRAVERSABLE``.

    The comparison is written straight into the padded buffer: one pass fewer over the grid.
    """
    rows = class_map[::-1][::row_step]
    n = cols.size
    nl = (n + 1) // 2
    padded = np.zeros((rows.shape[0], n + 2), dtype=np.bool_)
    np.equal(rows[:, slices[0]], TRAVERSABLE, out=padded[:, 1 : 1 + nl])
    np.equal(rows[:, slices[1]], TRAVERSABLE, out=padded[:, 1 + nl : -1])
    return _padded_runs(padded, min_width, row_range)


@dataclass(frozen=True)
class TrackedTrail:
    """The runs chosen by :func:`track_trail`, one per tracked row (bottom first).

    Attributes:
        row_index: (N,) index into the sampled rows.
        start, end: (N,) run bounds in sample-index units (end exclusive).
    """

    row_index: list[int]
    start: list[int]
    end: list[int]


def track_trail(
    runs: Runs,
    left_px: list[float],
    right_px: list[float],
    centre_px: float,
    join_tolerance: int,
    max_start_row: int,
) -> TrackedTrail:
    """Follow the trail run from the bottom rows upwards.

    Args:
        runs: output of :func:`find_runs`.
        left_px: ``left_px[s]`` is the left edge (pixels) of a run starting at sample ``s``.
        right_px: ``right_px[e]`` is the right edge (pixels) of a run ending before sample ``e``.
        centre_px: image column straight ahead (``(W - 1) / 2``).
        join_tolerance: a run continues the previous one if it overlaps it widened by this
            many samples on each side.
        max_start_row: the start run is looked for in sampled rows ``0..max_start_row``.

    Returns:
        The chosen run of each row until the trail ends (no continuing run) or is ambiguous.
    """
    rs, st, en = runs.row_start, runs.start, runs.end
    n_rows = len(rs) - 1
    out_k: list[int] = []
    out_s: list[int] = []
    out_e: list[int] = []
    c2 = 2.0 * centre_px
    k = 0
    # Start: the first row (from the bottom) with a run, the run nearest the image centre.
    while k <= max_start_row and k < n_rows:
        best = -1
        best_key: tuple[float, float] = (0.0, 0.0)
        tie = False
        for j in range(rs[k], rs[k + 1]):
            lo, hi = left_px[st[j]], right_px[en[j]]
            gap = lo - centre_px if lo > centre_px else (centre_px - hi if hi < centre_px else 0.0)
            key = (gap, abs(lo + hi - c2))
            if best < 0 or key < best_key:
                best, best_key, tie = j, key, False
            elif key == best_key:
                tie = True
        if best >= 0 and not tie:
            out_k.append(k)
            out_s.append(st[best])
            out_e.append(en[best])
            break
        k += 1
    if not out_k:
        return TrackedTrail([], [], [])
    continue_run(runs, out_k, out_s, out_e, left_px, right_px, join_tolerance)
    return TrackedTrail(out_k, out_s, out_e)


def continue_run(
    runs: Runs,
    out_k: list[int],
    out_s: list[int],
    out_e: list[int],
    left_px: list[float],
    right_px: list[float],
    join_tolerance: int,
) -> None:
    """Extend a tracked run upwards, row by row, appending to ``out_k``, ``out_s``, ``out_e``.

    The lists hold at least the first row. In each next row the run that overlaps the previous
    one (widened by ``join_tolerance`` samples) most is kept, the nearer midpoint breaking a
    tie; the trail ends at a row with no such run or with an exact tie (a mirror-symmetric
    split: no side is picked here; :mod:`~trailnav.navigation.branches` sees the fork).
    """
    rs, st, en = runs.row_start, runs.start, runs.end
    n_rows = len(rs) - 1
    ps, pe = out_s[-1], out_e[-1]
    for k in range(out_k[-1] + 1, n_rows):
        j0, j1 = rs[k], rs[k + 1]
        lo_w, hi_w = ps - join_tolerance, pe + join_tolerance
        if j1 == j0 + 1:  # the common case: one run in the row
            s, e = st[j0], en[j0]
            if (e if e < hi_w else hi_w) - (s if s > lo_w else lo_w) <= 0:
                break
            ps, pe = s, e
        else:
            pmid2 = left_px[ps] + right_px[pe]
            best = -1
            best_ov = 0
            best_dist = 0.0
            tie = False
            for j in range(j0, j1):
                s, e = st[j], en[j]
                ov = (e if e < hi_w else hi_w) - (s if s > lo_w else lo_w)
                if ov <= 0:
                    continue
                dist = abs(left_px[s] + right_px[e] - pmid2)
                if best < 0 or ov > best_ov or (ov == best_ov and dist < best_dist):
                    best, best_ov, best_dist, tie = j, ov, dist, False
                elif ov == best_ov and dist == best_dist:
                    tie = True  # mirror-symmetric fork: do not pick a side
            if best < 0 or tie:
                break
            ps, pe = st[best], en[best]
        out_k.append(k)
        out_s.append(ps)
        out_e.append(pe)
