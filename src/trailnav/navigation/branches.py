"""Forks in the class map: where the tracked trail splits into branches.

:func:`~trailnav.navigation.runs.track_trail` follows one run upwards and, where a row holds
several runs that continue the one below, keeps the one that overlaps it most (or stops at an
exact mirror-symmetric tie). :func:`find_fork` looks at those rows: each continuing run is
followed upwards on its own (:func:`~trailnav.navigation.runs.continue_run`), and the split is
a fork when at least two of them go on for ``min_branch_rows`` sampled rows without joining
again (a grass tuft or a puddle in the trail joins again) and the ground between them is, where
they are farthest apart in view, at least ``min_gap_m`` wide (ruts are not branches). The first
such split from the bottom is the fork; each branch is the trunk below it plus the branch's own
rows, ordered left to right in the image, ready to be measured like a trail.

Where there is no fork, nothing here changes what the geometry measures.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from trailnav.navigation.runs import Runs, TrackedTrail, continue_run

__all__ = ["Split", "find_fork"]

# [row][sample]: (x, y, ok) of an edge on the ground, body frame (rows._SizeTables).
_Ground = list[list[tuple[float, float, bool]]]


@dataclass(frozen=True)
class Split:
    """A fork in the tracked trail.

    Attributes:
        trunk_rows: how many of the tracked rows lie below the split (the trunk).
        branches: one tracked trail per branch, left to right: the trunk's rows and then the
            branch's own, from the split row up.
    """

    trunk_rows: int
    branches: tuple[TrackedTrail, ...]


def _candidates(runs: Runs, k: int, ps: int, pe: int, join_tolerance: int) -> list[int]:
    """The runs of row ``k`` that continue the run ``[ps, pe)`` of the row below."""
    rs, st, en = runs.row_start, runs.start, runs.end
    lo_w, hi_w = ps - join_tolerance, pe + join_tolerance
    return [j for j in range(rs[k], rs[k + 1]) if min(en[j], hi_w) - max(st[j], lo_w) > 0]


def _gap_m(a: TrackedTrail, b: TrackedTrail, ground_left: _Ground, ground_right: _Ground) -> float:
    """The widest ground between branch ``a`` (left) and ``b`` (right) in rows both hold, m."""
    rows_b = {k: s for k, s in zip(b.row_index, b.start, strict=True)}
    widest = 0.0
    for k, e in zip(a.row_index, a.end, strict=True):
        s = rows_b.get(k)
        if s is None:
            continue
        _, ya, ok_a = ground_right[k][e]
        _, yb, ok_b = ground_left[k][s]
        if ok_a and ok_b:
            widest = max(widest, ya - yb)  # y is left +: the left branch's edge is further left
    return widest


def find_fork(
    runs: Runs,
    trunk: TrackedTrail,
    left_px: list[float],
    right_px: list[float],
    ground_left: _Ground,
    ground_right: _Ground,
    join_tolerance: int,
    min_branch_rows: int,
    min_gap_m: float,
) -> Split | None:
    """The first fork of the tracked trail ``trunk`` from the bottom, or None.

    Args:
        runs: the runs :func:`~trailnav.navigation.runs.track_trail` tracked ``trunk`` in.
        trunk: the tracked trail.
        left_px, right_px, join_tolerance: as for ``track_trail``.
        ground_left, ground_right: ``[row][sample]`` ground point of a run's left edge (by its
            start) and right edge (by its end), body frame, with whether it is on the ground.
        min_branch_rows, min_gap_m: see the module.
    """
    n = len(trunk.row_index)
    if n == 0:
        return None
    n_rows = len(runs.row_start) - 1
    rs, st, en = runs.row_start, runs.start, runs.end
    # The rows above each trunk row, and the row above the last (where a tie stopped it).
    for i in range(1, n + 1):
        k = trunk.row_index[i - 1] + 1
        if k >= n_rows or rs[k + 1] - rs[k] < 2:
            continue
        cands = _candidates(runs, k, trunk.start[i - 1], trunk.end[i - 1], join_tolerance)
        if len(cands) < 2:
            continue
        traces: list[TrackedTrail] = []
        for j in cands:
            ks, ss, es = [k], [st[j]], [en[j]]
            continue_run(runs, ks, ss, es, left_px, right_px, join_tolerance)
            if len(ks) < min_branch_rows:
                continue
            seen = set(zip(ks, ss, strict=True))
            if any(seen & set(zip(t.row_index, t.start, strict=True)) for t in traces):
                continue  # joins a branch already kept: an island in one branch
            traces.append(TrackedTrail(ks, ss, es))
        if len(traces) < 2:
            continue
        apart = all(
            _gap_m(a, b, ground_left, ground_right) >= min_gap_m
            for a, b in itertools.pairwise(traces)
        )
        if not apart:
            continue
        below = (trunk.row_index[:i], trunk.start[:i], trunk.end[:i])  # rows up to k - 1
        branches = tuple(
            TrackedTrail(below[0] + t.row_index, below[1] + t.start, below[2] + t.end)
            for t in traces
        )
        return Split(i, branches)
    return None
