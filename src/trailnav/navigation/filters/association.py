"""Data association of the improved filter: which measurement of a frame explains the trail.

A frame's midline is one explanation of where the trail is; grass taken for trail on one side
(a patch against the edge, the verge along it) widens the trail there and leaves the other edge
where it was, so the frame holds others:

- **edge points** (:func:`edge_point_centreline`): every row's left and right edge on the
  ground gated on its own against the predicted edge (the predicted centreline half the
  remembered width to that side); the centreline is rebuilt from the edges inside;
- **edge hypotheses** (:func:`one_edge_measurement`): the centreline rebuilt half the width
  inside one edge alone, for each edge.

:func:`associate` picks the one to fuse: the midline, cleaned by its edge points when both pass
the gate; when the midline fails, the nearest of the cleaned centreline and the edge
hypotheses that pass (none: the frame is rejected). :class:`Rival` keeps the rejected frames
that agree with each other, which take over when they outvote the estimate (the trail really
is elsewhere). The measurements are made as the geometry makes the midline's
(:func:`centreline_measurement`: the fit and its look-ahead chord).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from trailnav.config import GeometryConfig, ImprovedFilterConfig
from trailnav.errors import GeometryError
from trailnav.navigation.filters.arc import arc_from_chord, chord_measurement, predict_path
from trailnav.navigation.filters.kalman import Innovation, innovation
from trailnav.navigation.fits import _beside_edge, chord_span, fit_path, path_at_body
from trailnav.types import TrailObservation

__all__ = [
    "Candidate",
    "Prediction",
    "Rival",
    "associate",
    "centreline_measurement",
    "checked_chord",
    "edge_point_centreline",
    "one_edge_measurement",
]

_F64 = npt.NDArray[np.float64]
Measurement = tuple[tuple[float, float, float], tuple[float, float]]


class Prediction(NamedTuple):
    """What a frame is compared with: the predicted trail.

    Attributes:
        x: (3,) the predicted state ``(d, psi, kappa)``.
        p: (3, 3) its covariance.
        width_m: the remembered trail width (0: none yet).
    """

    x: _F64
    p: _F64
    width_m: float


class Candidate(NamedTuple):
    """One explanation of a frame: a measurement, its noise, its chord and its gate terms.

    Attributes:
        source: ``midline``, ``edges`` (the centreline rebuilt from the edge points inside
            their gates), ``left`` or ``right`` (an edge hypothesis).
        z: (3,) the measured (offset, heading, curvature) of the chord.
        r: (3,) its noise variances.
        chord: the look-ahead chord ``(a, b)`` it measures.
        gate: its innovation against the prediction.
        width_m: the trail width it measured (0: none).
    """

    source: str
    z: _F64
    r: _F64
    chord: tuple[float, float]
    gate: Innovation
    width_m: float


def checked_chord(chord: tuple[float, float], default: tuple[float, float]) -> tuple[float, float]:
    """``chord`` when it is finite and ordered ``0 <= a <= b``, else ``default``.

    >>> checked_chord((1.0, 2.5), (0.0, 1.0)), checked_chord((2.0, 1.0), (0.0, 1.0))
    ((1.0, 2.5), (0.0, 1.0))
    """
    a, b = chord
    if math.isfinite(a) and math.isfinite(b) and b >= a >= 0.0:
        return float(a), float(b)
    return default


def centreline_measurement(
    x: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    w: npt.NDArray[np.float64],
    cfg: GeometryConfig,
) -> Measurement | None:
    """The look-ahead measurement of centreline points ``(x, y)`` on the ground (weights ``w``).

    Fitted and measured as :func:`~trailnav.navigation.observation.observe_trail` does
    (:func:`~trailnav.navigation.fits.fit_path`, :func:`~trailnav.navigation.fits.path_at_body`).

    Returns:
        ``((offset, heading, curvature), chord_m)``, or None when the fit is not finite.
    """
    coef = fit_path(x, y, w, cfg.fit_order)
    x_lo, x_hi = float(x.min()), float(x.max())
    z = path_at_body(coef, cfg.near_m, cfg.far_m, x_lo, x_hi)
    if not all(math.isfinite(v) for v in z):
        return None
    return z, chord_span(cfg.near_m, cfg.far_m, x_lo, x_hi)


def one_edge_measurement(
    obs: TrailObservation, side: str, width_m: float, cfg: GeometryConfig
) -> Measurement | None:
    """The trail measured from one of its edges alone, given its width.

    The centreline is rebuilt half of ``width_m`` inside the ``side`` ("left" or "right") edge,
    perpendicular to it, on every row where that edge is the trail's (``edge_valid``), then
    fitted and measured as the geometry measures the midline. A patch of grass or a verge taken
    for trail widens the trail on one side and leaves the other edge where it was, so when the
    midline disagrees with a tracked estimate, the untouched edge still agrees with it
    (:func:`associate` tries both).

    Returns:
        ``((offset, heading, curvature), chord_m)``, or None when the edge shows on fewer than
        ``cfg.min_rows`` rows or the width is below ``cfg.min_trail_width_m``.

    Raises:
        GeometryError: ``side`` is neither "left" nor "right".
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


def edge_point_centreline(
    obs: TrailObservation,
    pred: Prediction,
    r: _F64,
    cfg: ImprovedFilterConfig,
    geometry: GeometryConfig,
) -> tuple[Measurement, _F64, float] | None:
    """The centreline rebuilt from the edge points of ``obs`` that agree with ``pred``.

    Each row's left and right edge on the ground is compared with the predicted edge (the
    predicted centreline half the remembered width to its side) by a 1-dof gate
    (``cfg.edge_point_gate_chi2``) on its lateral residual, with the prediction's variance at
    that distance plus ``cfg.edge_point_sigma_m`` squared. A row with both edges inside gives
    its midpoint, a row with one the centre half the width inside that edge (weight
    ``1 / edge_sigma_scale^2``). Grass taken for trail moves some rows of one edge: those rows
    keep the other edge, the rest keep both.

    Returns:
        The measurement (as :func:`centreline_measurement`), its noise variances (``r``
        scaled up by the share of one-edge rows) and the median width of the rows with both
        edges inside (0: none); or None without a remembered width of at least the geometry's
        ``min_trail_width_m``, or when fewer than ``min_rows`` rows, or fewer than half the
        rows that show an edge, have one inside.
    """
    c, g = cfg, geometry
    width_m = pred.width_m
    if width_m < g.min_trail_width_m or obs.edge_valid.ndim != 2:
        return None  # no width, or one no trail has: half of it places no centre
    if obs.edge_valid.shape[0] == 0:
        return None
    d, psi, kappa = (float(v) for v in pred.x)
    t = math.tan(psi)
    e, valid = obs.edges_body_m, obs.edge_valid
    s2 = c.edge_point_sigma_m**2
    inside = []
    for k, sign in ((0, 1.0), (1, -1.0)):
        ex, ey = e[:, 2 * k], e[:, 2 * k + 1]
        slope = t + kappa * ex
        edge = d + t * ex + 0.5 * kappa * ex * ex + sign * 0.5 * width_m * np.hypot(1, slope)
        jac = np.stack([np.ones_like(ex), ex * (1.0 + t * t), 0.5 * ex * ex], axis=1)
        var = np.einsum("ni,ij,nj->n", jac, pred.p, jac) + s2
        inside.append(valid[:, k] & ((ey - edge) ** 2 <= c.edge_point_gate_chi2 * var))
    left, right = inside
    both, one = left & right, left ^ right
    rows = int(np.count_nonzero(both | one))
    seen = int(np.count_nonzero(valid[:, 0] | valid[:, 1]))
    if rows < max(g.min_rows, 2, (seen + 1) // 2):
        return None
    half = 0.5 * width_m
    xs, ys, ws = [], [], []
    for i in np.flatnonzero(both | one).tolist():
        xl, yl, xr, yr = e[i].tolist()
        if both[i]:
            xs.append(0.5 * (xl + xr))
            ys.append(0.5 * (yl + yr))
            ws.append(1.0)
            continue
        xe, ye, sign = (xl, yl, -1.0) if left[i] else (xr, yr, 1.0)
        xs.append(xe)
        ys.append(ye + sign * half * math.hypot(1.0, t + kappa * xe))
        ws.append(1.0 / c.edge_sigma_scale**2)
    meas = centreline_measurement(np.array(xs), np.array(ys), np.array(ws), g)
    if meas is None:
        return None
    single = float(np.count_nonzero(one)) / rows
    noise = r * (1.0 + (c.edge_sigma_scale**2 - 1.0) * single)
    width = 0.0
    if np.any(both):
        slope_b = t + kappa * 0.5 * (e[both, 0] + e[both, 2])
        width = float(np.median((e[both, 1] - e[both, 3]) / np.hypot(1.0, slope_b)))
    return meas, noise, width


def _edge_hypothesis(
    obs: TrailObservation,
    pred: Prediction,
    r: _F64,
    cfg: ImprovedFilterConfig,
    geometry: GeometryConfig,
    nominal: tuple[float, float],
) -> Candidate | None:
    """The better of the two one-edge measurements (noise ``r`` x 1.5^2), if it passes the gate."""
    if pred.width_m <= 0.0:
        return None
    r_edge = r * cfg.edge_sigma_scale**2
    best = None
    for side in ("left", "right"):
        meas = one_edge_measurement(obs, side, pred.width_m, geometry)
        if meas is None:
            continue
        z = np.array(meas[0])
        chord = checked_chord(meas[1], nominal)
        gate = innovation(pred.x, pred.p, z, chord, r_edge)
        if gate.m2 <= cfg.gate_chi2 and (best is None or gate.m2 < best.gate.m2):
            best = Candidate(side, z, r_edge, chord, gate, obs.width_m)
    return best


def associate(
    obs: TrailObservation,
    midline: Candidate,
    pred: Prediction,
    cfg: ImprovedFilterConfig,
    geometry: GeometryConfig,
    nominal: tuple[float, float],
) -> Candidate | None:
    """The explanation of frame ``obs`` to fuse into the prediction; None: reject the frame.

    Args:
        obs: the frame.
        midline: the frame's midline measurement, gated.
        pred: the prediction (without a remembered width, no edge points or hypotheses).
        cfg: the gates and the edge noise.
        geometry: how the edge measurements are fitted.
        nominal: the chord a measurement without a usable one of its own is given.

    When the midline passes the gate, the centreline rebuilt from its edge points is fused
    instead if it passes too (``cfg.edge_point_gate_chi2`` > 0); when it fails, the nearest to
    the prediction of that centreline and the two edge hypotheses, among those that pass.
    """
    cleaned = None
    if cfg.edge_point_gate_chi2 > 0:
        points = edge_point_centreline(obs, pred, midline.r, cfg, geometry)
        if points is not None:
            meas, rp, width_p = points
            zp, chord_p = np.array(meas[0]), checked_chord(meas[1], nominal)
            gate = innovation(pred.x, pred.p, zp, chord_p, rp)
            if gate.m2 <= cfg.gate_chi2:
                cleaned = Candidate("edges", zp, rp, chord_p, gate, width_p)
    if midline.gate.m2 <= cfg.gate_chi2:
        return midline if cleaned is None else cleaned
    # The frame as a whole disagrees: the explanation nearest the prediction.
    alt = _edge_hypothesis(obs, pred, midline.r, cfg, geometry, nominal)
    return min((a for a in (cleaned, alt) if a is not None), key=lambda a: a.gate.m2, default=None)


class Rival:
    """The rejected frames that agree with each other: a rival to the estimate.

    Consecutive rejections count only while each agrees (within the gate, with both
    observations' noise) with the previous rejected one moved by the body's motion; the rival
    is kept as an arc (so that it can be moved), the average of its agreeing observations,
    and compared as a measurement.

    Args:
        gate_chi2: the gate of agreement.
        max_rejections: the rival wins with more votes than this.

    Attributes:
        votes: rejected observations that agree with each other, in a row, less one for each
            accepted frame since the rival appeared.
        arc: the rival's arc ``(d, psi, kappa)`` (None: no rival).
    """

    def __init__(self, gate_chi2: float, max_rejections: int) -> None:
        self.gate_chi2 = gate_chi2
        self.max_rejections = max_rejections
        self.reset()

    def reset(self) -> None:
        """No rival."""
        self.votes = 0
        self.arc: _F64 | None = None

    def move(self, dx: float, dy: float, dth: float) -> None:
        """Express the rival in the body frame moved by ``(dx, dy, dth)``."""
        if self.arc is not None:
            a = self.arc
            self.arc = np.array(
                predict_path(float(a[0]), float(a[1]), float(a[2]), dx, dy, dth)[:3]
            )

    def reject(self, z: _F64, r: _F64, chord: tuple[float, float]) -> bool:
        """Count a rejected measurement; True when the rejected ones agree and should win."""
        prev = self.arc
        agree = False
        if prev is not None:
            diff = z - chord_measurement(prev, *chord)[0]
            agree = float(np.sum(diff * diff / (2.0 * r))) <= self.gate_chi2
        self.votes = self.votes + 1 if agree else 1
        arc = arc_from_chord(z, *chord)
        # The rival averages its agreeing observations, as the estimate would.
        self.arc = 0.5 * (prev + arc) if agree and prev is not None else arc
        return self.votes > self.max_rejections

    def outvoted(self) -> None:
        """An accepted frame: one vote for the estimate against the rival."""
        if self.votes > 1:
            self.votes -= 1
        else:
            self.reset()
