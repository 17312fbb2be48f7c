"""Fits: the trail's polynomial on the ground, the paper's yaw, and the look-ahead line.

The formulas of :func:`~trailnav.navigation.observation.observe_trail`, as pure functions on the
midpoints (or edges) of a trail in the body frame: :func:`paper_yaw` is the paper's eq. (1),
:func:`fit_path` the weighted least-squares polynomial ``y(x)``, :func:`chord_span` and
:func:`path_at_body` turn a fit into the look-ahead line (lateral offset and heading at the
body) and the curvature, and the edge helpers give an edge's slope and the points beside it
(a centreline rebuilt from one edge and half the trail's width).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import numpy.typing as npt

from trailnav.navigation.linalg3 import sym3_adjugate

__all__ = [
    "chord_span",
    "fit_path",
    "paper_yaw",
    "path_at_body",
]

_F64 = npt.NDArray[np.float64]


def paper_yaw(lateral: _F64, forward: _F64) -> float:
    """The paper's yaw, eq. (1): ``arctan(sum(p_ix - p_0x) / sum(p_iy - p_0y))``.

    ``p_0`` is the first point (the start point), the sums run over the others. Evaluated with
    ``atan2`` so that a zero denominator gives +-pi/2 instead of a division error; 0.0 with fewer
    than two points.

    Args:
        lateral: (N,) the x coordinates of the paper (the direction the angle is positive to).
        forward: (N,) the y coordinates of the paper (away from the robot).

    >>> round(paper_yaw(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0])), 4)
    0.7854
    """
    if lateral.size < 2:
        return 0.0
    num = float(np.sum(lateral[1:] - lateral[0]))
    den = float(np.sum(forward[1:] - forward[0]))
    if num == 0.0 and den == 0.0:
        return 0.0
    return math.atan2(num, den)


def fit_path(x: _F64, y: _F64, w: _F64, order: int) -> _F64:
    """Weighted least-squares polynomial ``y(x)``, coefficients lowest order first.

    The order falls back to ``min(order, N // 2)`` with few points (2-3 points: a line, 1: a
    constant); all-zero weights fall back to equal weights. Up to order 2 the normal equations
    are formed in ``x - mean(x)`` and solved in closed form (a frame's fit is on its per-frame
    path, where a general solver's call overhead dominates); higher orders by a general solve;
    singular systems by SVD.
    Returns ``order + 1`` coefficients (zero-padded), or an empty array without points.
    """
    n = x.size
    if n == 0:
        return np.zeros(0)
    used = min(order, n // 2)
    w_sum = float(w.sum())
    ws = w if w_sum > 0 else np.ones_like(w)
    w_sum = w_sum if w_sum > 0 else float(n)
    # Normal equations from the weighted power sums: a handful of numpy calls for the few dozen
    # points of a frame, and the small system solved in closed form where it is 3x3 or less.
    m = used + 1
    out = np.zeros(order + 1)
    if m <= 3:
        # In x - mean(x), so that a short stretch far ahead stays well conditioned.
        mu = float(ws @ x) / w_sum
        d = x - mu
        pw = np.empty((2 * m - 1, n))  # powers 0 .. 2m - 2 of d, by products (no pow calls)
        pw[0] = 1.0
        if m > 1:
            pw[1] = d
            np.multiply(d, d, out=pw[2])
        if m > 2:
            np.multiply(pw[2], d, out=pw[3])
            np.multiply(pw[2], pw[2], out=pw[4])
        sol = _solve_small((pw @ ws).tolist(), (pw[:m] @ (ws * y)).tolist(), m)
        if sol is not None:
            out[:m] = _shift_poly(sol, mu)
            return out
    v = np.vander(x, m, increasing=True)
    vw = v.T * ws
    try:
        out[:m] = np.linalg.solve(vw @ v, vw @ y)
    except np.linalg.LinAlgError:
        sw = np.sqrt(ws)
        out[:m] = np.linalg.lstsq(v * sw[:, None], y * sw, rcond=None)[0]
    return out


def _shift_poly(c: list[float], mu: float) -> list[float]:
    """Coefficients in ``x`` of ``sum c_k (x - mu)^k`` (up to degree 2)."""
    if len(c) == 1:
        return c
    if len(c) == 2:
        return [c[0] - c[1] * mu, c[1]]
    return [c[0] - c[1] * mu + c[2] * mu * mu, c[1] - 2.0 * c[2] * mu, c[2]]


def _solve_small(sums: list[float], rhs: list[float], m: int) -> list[float] | None:
    """Solve ``A c = rhs``, ``A[i][j] = sums[i + j]``, for m <= 3; None if near singular.

    ``sums[0]``, the sum of the weights, is positive (:func:`fit_path` ensures it).
    """
    if m == 1:
        return [rhs[0] / sums[0]]
    if m == 2:
        det = sums[0] * sums[2] - sums[1] * sums[1]
        if abs(det) <= 1e-12 * max(1.0, sums[0] * sums[2]):
            return None
        return [
            (rhs[0] * sums[2] - rhs[1] * sums[1]) / det,
            (sums[0] * rhs[1] - sums[1] * rhs[0]) / det,
        ]
    if m == 3:
        s0, s1, s2, s3, s4 = sums[:5]
        r0, r1, r2 = rhs
        (c00, c01, c02, c11, c12, c22), det = sym3_adjugate(s0, s1, s2, s2, s3, s4)
        if abs(det) <= 1e-12 * max(1.0, abs(s0 * s2 * s4)):
            return None
        return [
            (c00 * r0 + c01 * r1 + c02 * r2) / det,
            (c01 * r0 + c11 * r1 + c12 * r2) / det,
            (c02 * r0 + c12 * r1 + c22 * r2) / det,
        ]
    return None


_MAX_HEADING_RAD = math.radians(70.0)
_MAX_OFFSET_M = 2.0


def _beside_edge(
    xs: list[float], ys: list[float], offset: float
) -> tuple[list[float], list[float]]:
    """Points ``offset`` metres to the left (y +) of an edge through ``(xs, ys)``.

    Measured perpendicular to the edge: a centreline rebuilt from one edge and half the width.
    """
    xo, yo = [], []
    for x, y, slope in zip(xs, ys, _edge_slope(xs, ys), strict=True):
        norm = math.sqrt(1.0 + slope * slope)
        xo.append(x - offset * slope / norm)
        yo.append(y + offset / norm)
    return xo, yo


def _edge_slope(x: list[float], y: list[float]) -> list[float]:
    """dy/dx of an edge polyline (rows ordered by distance), smoothed over a few rows.

    The difference is taken over ``k = min(3, n - 1)`` rows either side (clamped at the ends):
    less sensitive to ragged edges than neighbours. Points are put in order of ``x`` first if
    they are not (a stable sort); the slopes come back in the given order, clipped to +-5.
    Pure Python: a frame has a few dozen rows, fewer than pay for numpy's per-call cost.
    """
    n = len(x)
    if n < 2:
        return [0.0] * n
    k = min(3, n - 1)
    ordered = all(b >= a for a, b in itertools.pairwise(x))  # usual: rows by distance
    order = list(range(n)) if ordered else sorted(range(n), key=x.__getitem__)
    xs = x if ordered else [x[j] for j in order]
    ys = y if ordered else [y[j] for j in order]
    slope = [0.0] * n
    for i in range(n):
        lo, hi = (i - k if i > k else 0), (i + k if i + k < n else n - 1)
        dx = xs[hi] - xs[lo]
        v = (ys[hi] - ys[lo]) / dx if abs(dx) > 1e-6 else 0.0
        slope[order[i]] = -5.0 if v < -5.0 else (5.0 if v > 5.0 else v)
    return slope


def chord_span(x_near: float, x_far: float, x_lo: float, x_hi: float) -> tuple[float, float]:
    """The chord ``(a, b)`` that :func:`path_at_body` uses.

    ``(x_near, x_far)`` clamped into the data ``[x_lo, x_hi]``, or the whole data range when
    less than 0.3 m of it is left.

    >>> chord_span(1.0, 2.5, 1.2, 4.0)
    (1.2, 2.5)
    """
    a = min(max(x_near, x_lo), x_hi)
    b = min(max(x_far, x_lo), x_hi)
    if b - a < 0.3:
        a, b = x_lo, x_hi
    return a, b


def _horner(c: list[float], x: float) -> float:
    v = 0.0
    for ci in reversed(c):
        v = v * x + ci
    return v


def path_at_body(
    coeffs: _F64, x_near: float, x_far: float, x_lo: float, x_hi: float
) -> tuple[float, float, float]:
    """The look-ahead line and the curvature of a fitted path ``y(x)``.

    A polynomial fitted to midpoints between ``x_lo`` and ``x_hi`` (the camera sees the ground
    from about a metre ahead) is well determined inside that range and poorly outside it: its
    own value and slope at ``x = 0`` swing by decimetres and tens of degrees between frames.
    So the heading is the chord of the fit between ``a`` and ``b`` (:func:`chord_span` of
    ``x_near, x_far``), and the offset is the fit at ``a`` carried back to the body along that
    chord. For a path ``y = d + t x + k x^2 / 2`` that is heading ``atan(t + k (a + b) / 2)``
    and offset ``d - k a b / 2``: the trail's direction mid-chord, which the controller steers
    by (look-ahead), not the tangent at the body. The improved filter, whose state is the arc
    at the body, converts (:class:`~trailnav.navigation.filters.improved.MotionKalmanFilter`).

    Returns:
        ``(lateral_offset_m, heading_rad, curvature_1_m)``.
    """
    if coeffs.size == 0:
        return 0.0, 0.0, 0.0
    a, b = chord_span(x_near, x_far, x_lo, x_hi)
    c = coeffs.tolist()
    y_a = _horner(c, a)
    if b - a < 1e-6:
        heading = math.atan(c[1] if len(c) > 1 else 0.0)
    else:
        heading = math.atan2(_horner(c, b) - y_a, b - a)
    # A trail seen running across the view (|heading| near 90 degrees) has no meaningful offset
    # "at the body": bound both so that nothing downstream sees absurd numbers.
    heading = min(max(heading, -_MAX_HEADING_RAD), _MAX_HEADING_RAD)
    offset = min(max(y_a - math.tan(heading) * a, -_MAX_OFFSET_M), _MAX_OFFSET_M)
    curvature = 0.0
    if coeffs.size > 2:
        xm = 0.5 * (a + b)
        d1 = float(coeffs[1]) + 2.0 * float(coeffs[2]) * xm
        curvature = 2.0 * float(coeffs[2]) / (1.0 + d1 * d1) ** 1.5
        curvature = min(max(curvature, -2.0), 2.0)
    return offset, heading, curvature
