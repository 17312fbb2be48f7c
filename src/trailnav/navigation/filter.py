"""trailnav's path filter: motion prediction, innovation gate, confidence, latency, coasting.

State ``x = (d, psi, kappa)``: the trail centreline relative to the body, as a constant-curvature
arc that crosses the body's y axis at ``y = d`` (left +) with direction ``psi`` (left +) and
curvature ``kappa`` (left turn +). Near the body it is ``y(x) ~ d + tan(psi) x + kappa x^2 / 2``.

Measurement (:func:`~trailnav.navigation.arc.chord_measurement`): the geometry does not report
the arc at the body (the camera sees the ground from about a metre ahead) but its look-ahead
line, the chord of the path between ``a`` and ``b`` ahead (``TrailObservation.chord_m``) carried
back to the body, computed for the arc as a circle in closed form (for a parabola it would be
``z = (d - kappa a b / 2, atan(tan(psi) + kappa (a + b) / 2), kappa)``). The update uses this
measurement function and its Jacobian (an extended Kalman filter); the output to the controller
is the same look-ahead line at the geometry's nominal chord (``near_m``, ``far_m``), as every
filter hands it, plus the arc at the body (``PathEstimate.at_body``), by which the controller
then steers. Treating the chord as the arc at the body would predict the trail off to the
outside of a bend by ``kappa (a + b) / 2`` times the distance travelled, every frame.

Prediction (:func:`~trailnav.navigation.arc.predict_path`): the body moves with the constant
planar velocity ``motion`` held over the interval, integrated exactly
(:func:`~trailnav.navigation.arc.body_displacement`); the arc is expressed in the new body frame,
again by its crossing of the new y axis (solved with Newton's method; exact for a
constant-curvature trail). The covariance is propagated with the Jacobian of the linearised
lane-keeping model ``F = [[1, s, s^2/2], [0, 1, s], [0, 0, 1]]`` (``s`` the arc length travelled
along the trail) and grows with distance travelled and with time (``Q``).

Update: measurement noise ``R = diag(sigma^2) / c^2`` (``c`` the observation's confidence, floored
at 0.05, when ``use_confidence``). Besides the frame's midline, the filter measures the centreline
rebuilt from the edge points that pass their own gate against the predicted edges, and from each
edge alone (:class:`~trailnav.config.ImprovedFilterConfig` says which is fused). An observation
whose innovation has a squared Mahalanobis distance above ``gate_chi2`` is rejected (e.g. a frame
where grass is taken for trail); more than ``max_rejections`` rejected frames in a row that agree
with each other re-initialise the filter from the latest (the trail really changed). The estimate
coasts on its prediction while no observation is accepted, for at most ``max_coast_m`` travelled,
``max_coast_heading_rad`` turned or ``max_coast_s`` (a robot that barely moves), whichever comes
first; its confidence falls linearly towards that limit, beyond it the estimate is invalid and the
next observation re-initialises it. The returned estimate is predicted forward by ``latency_s``
with the current motion (the command acts that much after the image was taken); the internal state
is not.

Observation-rate governor: the estimate also carries a speed limit
(``PathEstimate.max_speed_m_s``), ``walk_per_observation_m`` over the mean interval between
accepted observations (time-weighted, time constant ``observation_interval_tc_s``) or over the
time since the last one once that is longer, so that the robot walks about the same distance on
prediction per accepted observation whatever the rate of dropped and rejected frames.

The arc kinematics (prediction, chord measurement and its inverse) are pure functions in
:mod:`trailnav.navigation.arc`; this module holds the filter that uses them.
:func:`make_filter` picks the filter by ``FilterConfig.kind``.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import numpy.typing as npt

from trailnav.config import FILTERS, FilterConfig, GeometryConfig
from trailnav.errors import ConfigError
from trailnav.navigation.arc import (
    _chord_terms,
    arc_from_chord,
    body_displacement,
    chord_measurement,
    predict_path,
)
from trailnav.navigation.compensation import PaperCompensation, PerFramePath
from trailnav.navigation.linalg3 import sym3_adjugate
from trailnav.navigation.observation import centreline_measurement, one_edge_measurement
from trailnav.types import BodyMotion, PathEstimate, TrailObservation

__all__ = [
    "MotionKalmanFilter",
    "PathFilter",
    "arc_from_chord",
    "body_displacement",
    "chord_measurement",
    "make_filter",
    "predict_path",
]

_MIN_CONFIDENCE = 0.05
_F64 = npt.NDArray[np.float64]
_EYE3 = np.eye(3)


class PathFilter(Protocol):
    """What the planner needs from a path filter."""

    def update(
        self, obs: TrailObservation | None, stamp_s: float, motion: BodyMotion | None = None
    ) -> PathEstimate:
        """Fuse one frame's observation (None: none) taken at ``stamp_s``."""
        ...

    def reset(self) -> None:
        """Forget the past."""
        ...


class MotionKalmanFilter:
    """Motion-predicted, gated Kalman filter of (offset, heading, curvature).

    Args:
        cfg: filter settings; ``cfg.improved`` holds this filter's. It always works in metric
            space (``cfg.geometry_space`` only affects the paper's filter).
        geometry: the geometry settings; their ``near_m, far_m`` chord is the look-ahead line
            the output reports (default: :class:`~trailnav.config.GeometryConfig`'s).

    Attributes:
        last_mahalanobis2: squared Mahalanobis distance of the latest midline innovation (NaN:
            none).
        rejections: the rival's votes: rejected observations that agree with each other, in a
            row, or (``rival_votes``) less one for each accepted frame since the rival appeared.
        width_m: the trail width remembered from accepted frames (0: none yet): a midline
            frame's median width, or an edge-point frame's median over the rows whose two
            edges are inside their gates; one-edge frames leave it as it is.
        last_source: what the latest frame's fused measurement was: ``midline``, ``edges``
            (the centreline rebuilt from the edge points inside their gate), ``left`` or
            ``right`` (an edge hypothesis), or ``""`` when nothing was fused.
        observation_interval_s: the mean interval between accepted observations, which the
            observation-rate governor divides ``walk_per_observation_m`` by (0: none yet).
    """

    def __init__(self, cfg: FilterConfig, geometry: GeometryConfig | None = None) -> None:
        c = cfg.improved
        g = geometry or GeometryConfig()
        self._chord = (float(g.near_m), float(g.far_m))
        self.cfg = c
        self._geometry = g
        self._r0 = np.array([c.sigma_offset_m, c.sigma_heading_rad, c.sigma_curvature_1_m]) ** 2
        self._q_dist = (
            np.array(
                [
                    c.process_offset_m_per_sqrt_m,
                    c.process_heading_rad_per_sqrt_m,
                    c.process_curvature_1_m_per_sqrt_m,
                ]
            )
            ** 2
        )
        self.reset()

    def reset(self) -> None:
        """Forget the estimate (the next observation initialises it)."""
        self._x: _F64 | None = None
        self._p: _F64 | None = None
        self._t: float | None = None
        self._last_accept_s: float | None = None
        self._coast_m = 0.0  # distance travelled since the last accepted observation
        self._coast_rad = 0.0  # heading change since then (absolute, summed per step)
        self._conf = 0.0
        self.rejections = 0
        self._rejected: _F64 | None = None  # the last rejected observation, moved with the body
        self.last_mahalanobis2 = math.nan
        self.width_m = 0.0  # remembered trail width (0: none yet)
        self.last_source = ""  # the latest fused measurement: midline, edges, left or right
        self.observation_interval_s = 0.0  # mean interval between accepted frames (0: none yet)

    # ------------------------------------------------------------------------------ steps
    def _predict(self, motion: BodyMotion, dt: float) -> None:
        assert self._x is not None and self._p is not None
        dx, dy, dth = body_displacement(motion, dt)
        d, psi, kappa, sig = predict_path(
            float(self._x[0]), float(self._x[1]), float(self._x[2]), dx, dy, dth
        )
        f = np.array([[1.0, sig, 0.5 * sig * sig], [0.0, 1.0, sig], [0.0, 0.0, 1.0]])
        dist = math.hypot(dx, dy)
        self._coast_m += dist
        self._coast_rad += abs(dth)
        q = self._q_dist * dist + self.cfg.process_per_sqrt_s**2 * dt
        self._x = np.array([d, psi, kappa])
        p = f @ self._p @ f.T
        p.ravel()[::4] += q  # the diagonal (p is a fresh C-ordered array)
        self._p = p
        if self._rejected is not None:
            r = self._rejected
            self._rejected = np.array(
                predict_path(float(r[0]), float(r[1]), float(r[2]), dx, dy, dth)[:3]
            )

    def _init(
        self, z: _F64, r: _F64, chord: tuple[float, float], stamp_s: float, conf: float
    ) -> None:
        sp = self.cfg.curvature_prior_1_m
        if sp > 0:
            # One frame's curvature is the least determined of the three, the more so the
            # shorter the stretch it saw (a bend leaving the view, a chunk misread): its noise
            # grows as (chord / span seen) ** 4, as a fitted second derivative's does. It is
            # combined with the prior N(0, sp^2) of the trail's curvature (a Kalman update of
            # that component), so a first frame cannot start the estimate on a hairpin.
            ref = self._chord[1] - self._chord[0]
            r2 = float(r[2]) * max(1.0, ref / max(chord[1] - chord[0], 1e-3)) ** 4
            k = sp * sp / (sp * sp + r2)
            z = np.array([z[0], z[1], k * z[2]])
            r = np.array([r[0], r[1], k * r2])
        x = arc_from_chord(z, *chord)
        _, h = chord_measurement(x, *chord)
        h_inv = np.linalg.inv(h)
        self._x = x
        self._p = h_inv @ np.diag(r) @ h_inv.T
        self._last_accept_s = stamp_s
        self._coast_m = self._coast_rad = 0.0
        self._conf = conf
        self.rejections = 0
        self._rejected = None

    def _reject(self, z: _F64, r: _F64, chord: tuple[float, float]) -> bool:
        """Count a rejected observation; True when the rejected ones agree and should win.

        Consecutive rejections count only while each agrees (within the gate, with both
        observations' noise) with the previous rejected one moved by the body's motion. The
        rejected one is kept as an arc (so that it can be moved) and compared as a measurement.
        """
        prev = self._rejected
        agree = False
        if prev is not None:
            diff = z - chord_measurement(prev, *chord)[0]
            agree = float(np.sum(diff * diff / (2.0 * r))) <= self.cfg.gate_chi2
        self.rejections = self.rejections + 1 if agree else 1
        arc = arc_from_chord(z, *chord)
        # The rival averages its agreeing observations, as the estimate would.
        self._rejected = 0.5 * (prev + arc) if agree and prev is not None else arc
        return self.rejections > self.cfg.max_rejections

    @staticmethod
    def _measurement(obs: TrailObservation | None) -> _F64 | None:
        if obs is None or not obs.found:
            return None
        v = (obs.lateral_offset_m, obs.heading_error_rad, obs.curvature_1_m, obs.confidence)
        if not all(math.isfinite(x) for x in v):
            return None
        return np.array(v[:3])

    def update(
        self, obs: TrailObservation | None, stamp_s: float, motion: BodyMotion | None = None
    ) -> PathEstimate:
        """Predict to ``stamp_s`` by ``motion`` (held since the last call), then fuse ``obs``.

        Non-finite motion is taken as no motion; a stamp earlier than the last one resets the
        filter (a replayed or restarted clock).
        """
        c = self.cfg
        if motion is None or not all(
            math.isfinite(v) for v in (motion.vx_m_s, motion.vy_m_s, motion.yaw_rate_rad_s)
        ):
            motion = BodyMotion()
        if not math.isfinite(stamp_s):
            return PathEstimate(False, 0.0, 0.0, 0.0, 0.0, 0.0, accepted=False)
        if self._t is not None and stamp_s < self._t:
            self.reset()
        if self._x is not None and self._t is not None and stamp_s > self._t:
            self._predict(motion, stamp_s - self._t)
        self._t = stamp_s

        lost = (
            self._x is None
            or self._last_accept_s is None
            or self._coast_fraction(stamp_s - self._last_accept_s) > 1.0
        )
        accepted = False
        prev_accept_s = self._last_accept_s
        self.last_mahalanobis2 = math.nan
        self.last_source = ""
        z = self._measurement(obs)
        if z is not None:
            assert obs is not None
            chord = _checked_chord(obs.chord_m, self._chord)
            conf = min(1.0, max(0.0, obs.confidence))
            scale = max(conf, _MIN_CONFIDENCE) ** 2 if c.use_confidence else 1.0
            r = self._r0 / scale
            if lost:
                self._init(z, r, chord, stamp_s, conf)
                self.last_source = "midline"
                self._remember_width(obs.width_m)
                accepted = True
            else:
                assert self._x is not None and self._p is not None
                h, innov, hph, s_inv, m2 = self._innovation(z, chord, r)
                self.last_mahalanobis2 = m2
                inside = m2 <= c.gate_chi2
                source = "midline"
                width = obs.width_m
                points = self._edge_points(obs, r) if c.edge_point_gate_chi2 > 0 else None
                cleaned = None
                width_p = 0.0
                if points is not None:
                    zp, rp, chord_p, width_p = points
                    hp, innov_p, _, s_inv_p, m2_p = self._innovation(zp, chord_p, rp)
                    if m2_p <= c.gate_chi2:
                        cleaned = (zp, hp, rp, s_inv_p, innov_p, m2_p, chord_p, "edges")
                if inside and cleaned is not None:  # the frame's midline, cleaned of false edges
                    z, h, r, s_inv, innov, m2, chord, source = cleaned
                    width = width_p
                elif not inside:
                    # The frame as a whole disagrees: the explanation nearest the prediction.
                    alt = self._edge_alternative(obs, r)
                    best = min(
                        (a for a in (cleaned, alt) if a is not None),
                        key=lambda a: a[5],
                        default=None,
                    )
                    if best is not None:
                        z, h, r, s_inv, innov, m2, chord, source = best
                        width = width_p if source == "edges" else obs.width_m
                        inside = True
                if inside:
                    gain = self._p @ h.T @ s_inv  # (3, 3)
                    self._x = self._x + gain @ innov
                    i_k = _EYE3 - gain @ h
                    self._p = i_k @ self._p @ i_k.T + (gain * r) @ gain.T  # Joseph form
                    self._last_accept_s = stamp_s
                    self._coast_m = self._coast_rad = 0.0
                    self._conf = conf
                    if self.rejections > 1:
                        self.rejections -= 1  # one vote for the estimate against the rival
                    else:
                        self.rejections = 0
                        self._rejected = None
                    accepted = True
                    self.last_source = source
                    if source in ("midline", "edges"):
                        self._remember_width(width)
                elif self._reject(z, r, chord):
                    self._init(z, r, chord, stamp_s, conf)
                    self._remember_width(obs.width_m)
                    self.last_source = "midline"
                    accepted = True
        if accepted:
            self._count_interval(prev_accept_s, stamp_s)
        if self._x is not None and not (
            all(math.isfinite(v) for v in self._x.tolist())
            and abs(float(self._x[1])) < 0.5 * math.pi
        ):
            self.reset()
            self._t = stamp_s
        return self._output(stamp_s, motion, accepted)

    def _innovation(
        self, z: _F64, chord: tuple[float, float], r: _F64
    ) -> tuple[_F64, _F64, _F64, _F64, float]:
        """Gate terms of measurement ``z`` (noise variances ``r``) at ``chord``.

        Returns the Jacobian, the innovation, H P H^T, the inverse innovation covariance and
        the squared Mahalanobis distance.
        """
        assert self._x is not None and self._p is not None
        z_pred, h = chord_measurement(self._x, *chord)
        innov = z - z_pred
        hph = h @ self._p @ h.T
        s_mat = hph.copy()
        s_mat.ravel()[::4] += r
        s_inv = _inv_sym3(s_mat)
        return h, innov, hph, s_inv, float(innov @ s_inv @ innov)

    def _remember_width(self, width_m: float) -> None:
        # Kept across re-initialisations (the trail's width does not change because the
        # estimate was lost); forgotten only by reset().
        if math.isfinite(width_m) and width_m > 0.0:
            a = 1.0 if self.width_m <= 0.0 else self.cfg.width_memory
            self.width_m += a * (width_m - self.width_m)

    def _edge_alternative(
        self, obs: TrailObservation, r: _F64
    ) -> tuple[_F64, _F64, _F64, _F64, _F64, float, tuple[float, float], str] | None:
        """The better of the two one-edge measurements, if it passes the gate."""
        if self.width_m <= 0.0:
            return None
        assert self._x is not None and self._p is not None
        r_edge = r * self.cfg.edge_sigma_scale**2
        best = None
        for side in ("left", "right"):
            meas = one_edge_measurement(obs, side, self.width_m, self._geometry)
            if meas is None:
                continue
            z = np.array(meas[0])
            chord = _checked_chord(meas[1], self._chord)
            h, innov, _, s_inv, m2 = self._innovation(z, chord, r_edge)
            if m2 <= self.cfg.gate_chi2 and (best is None or m2 < best[5]):
                best = (z, h, r_edge, s_inv, innov, m2, chord, side)
        return best

    def _edge_points(
        self, obs: TrailObservation, r: _F64
    ) -> tuple[_F64, _F64, tuple[float, float], float] | None:
        """The centreline rebuilt from the edge points that agree with the prediction.

        Each row's left and right edge on the ground is compared with the predicted edge (the
        predicted centreline half the remembered width to its side) by a 1-dof gate on its
        lateral residual, with the prediction's variance at that distance plus
        ``edge_point_sigma_m`` squared. A row with both edges inside gives its midpoint, a
        row with one the centre half the width inside that edge. Grass taken for trail moves
        some rows of one edge: those rows keep the other edge, the rest keep both.

        Returns the measurement, its noise variances, its chord and the width of the rows
        with both edges inside (0: none), or None without a remembered width of at least
        the geometry's ``min_trail_width_m`` or when fewer
        than ``min_rows`` rows, or fewer than half the rows that show an edge, have one inside.
        """
        c, g = self.cfg, self._geometry
        if self.width_m < g.min_trail_width_m or obs.edge_valid.ndim != 2:
            return None  # no width, or one no trail has: half of it places no centre
        if obs.edge_valid.shape[0] == 0:
            return None
        assert self._x is not None and self._p is not None
        d, psi, kappa = (float(v) for v in self._x)
        t = math.tan(psi)
        e, valid = obs.edges_body_m, obs.edge_valid
        s2 = c.edge_point_sigma_m**2
        inside = []
        for k, sign in ((0, 1.0), (1, -1.0)):
            x, y = e[:, 2 * k], e[:, 2 * k + 1]
            slope = t + kappa * x
            pred = d + t * x + 0.5 * kappa * x * x + sign * 0.5 * self.width_m * np.hypot(1, slope)
            jac = np.stack([np.ones_like(x), x * (1.0 + t * t), 0.5 * x * x], axis=1)
            var = np.einsum("ni,ij,nj->n", jac, self._p, jac) + s2
            inside.append(valid[:, k] & ((y - pred) ** 2 <= c.edge_point_gate_chi2 * var))
        left, right = inside
        both, one = left & right, left ^ right
        rows = int(np.count_nonzero(both | one))
        seen = int(np.count_nonzero(valid[:, 0] | valid[:, 1]))
        if rows < max(g.min_rows, 2, (seen + 1) // 2):
            return None
        half = 0.5 * self.width_m
        xs, ys, ws = [], [], []
        for i in np.flatnonzero(both | one).tolist():
            xl, yl, xr, yr = e[i].tolist()
            if both[i]:
                xs.append(0.5 * (xl + xr))
                ys.append(0.5 * (yl + yr))
                ws.append(1.0)
                continue
            x, y, sign = (xl, yl, -1.0) if left[i] else (xr, yr, 1.0)
            xs.append(x)
            ys.append(y + sign * half * math.hypot(1.0, t + kappa * x))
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
        return np.array(meas[0]), noise, _checked_chord(meas[1], self._chord), width

    def _count_interval(self, prev_s: float | None, stamp_s: float) -> None:
        # Time-weighted mean of the intervals between accepted frames: a long interval weighs
        # as much as the short ones it spans would.
        if prev_s is None:
            return
        gap = stamp_s - prev_s
        if self.observation_interval_s <= 0.0:
            self.observation_interval_s = gap
            return
        a = 1.0 - math.exp(-gap / self.cfg.observation_interval_tc_s)
        self.observation_interval_s += a * (gap - self.observation_interval_s)

    def _max_speed(self, age_s: float) -> float:
        """The observation-rate governor's speed limit (inf: none)."""
        interval = max(self.observation_interval_s, age_s)
        if self.cfg.walk_per_observation_m <= 0.0 or interval <= 0.0:
            return math.inf
        return self.cfg.walk_per_observation_m / interval

    def _coast_fraction(self, age_s: float) -> float:
        """How far the estimate has coasted, as a fraction of its nearest limit.

        The limits: distance travelled, heading turned, or (a robot that hardly moves) time.
        """
        c = self.cfg
        return max(
            self._coast_m / c.max_coast_m,
            self._coast_rad / c.max_coast_heading_rad,
            age_s / c.max_coast_s,
        )

    def _output(self, stamp_s: float, motion: BodyMotion, accepted: bool) -> PathEstimate:
        c = self.cfg
        if self._x is None or self._last_accept_s is None:
            return PathEstimate(False, 0.0, 0.0, 0.0, 0.0, stamp_s, accepted=False)
        age = stamp_s - self._last_accept_s
        coast = self._coast_fraction(age)
        valid = coast <= 1.0
        d, psi, kappa = float(self._x[0]), float(self._x[1]), float(self._x[2])
        if c.latency_s > 0:
            dx, dy, dth = body_displacement(motion, c.latency_s)
            d, psi, kappa, _ = predict_path(d, psi, kappa, dx, dy, dth)
        z, _ = _chord_terms(d, psi, kappa, *self._chord)
        conf = self._conf * max(0.0, 1.0 - coast) if valid else 0.0
        return PathEstimate(
            valid=valid,
            lateral_offset_m=z[0] if valid else 0.0,
            heading_error_rad=z[1] if valid else 0.0,
            curvature_1_m=kappa if valid else 0.0,
            confidence=conf,
            stamp_s=stamp_s + c.latency_s,
            accepted=accepted,
            coeffs=(d, math.tan(psi), 0.5 * kappa) if valid else (),
            chord_m=self._chord,
            at_body=(d, psi) if valid else None,
            max_speed_m_s=self._max_speed(age),
        )


def _inv_sym3(m: _F64) -> _F64:
    """Inverse of a symmetric positive definite 3x3 matrix (closed form: no solver call)."""
    (a, b, c), (_, d, e), (_, _, f) = m.tolist()
    (c00, c01, c02, c11, c12, c22), det = sym3_adjugate(a, b, c, d, e, f)
    if not (math.isfinite(det) and det > 0.0):
        return np.asarray(np.linalg.inv(m), dtype=np.float64)
    k = 1.0 / det
    a00, a01, a02, a11, a12, a22 = c00 * k, c01 * k, c02 * k, c11 * k, c12 * k, c22 * k
    return np.array([[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]], dtype=np.float64)


def _checked_chord(chord: tuple[float, float], default: tuple[float, float]) -> tuple[float, float]:
    a, b = chord
    if math.isfinite(a) and math.isfinite(b) and b >= a >= 0.0:
        return float(a), float(b)
    return default


def make_filter(cfg: FilterConfig, geometry: GeometryConfig | None = None) -> PathFilter:
    """The path filter named by ``cfg.kind``: "none" (learning only), "paper" or "improved".

    ``geometry`` gives the paper's filters the reference distances of the metric fit.
    """
    if cfg.kind == "none":
        return PerFramePath(cfg, geometry)
    if cfg.kind == "paper":
        return PaperCompensation(cfg, geometry=geometry)
    if cfg.kind == "improved":
        return MotionKalmanFilter(cfg, geometry)
    raise ConfigError(f"filter.kind: {cfg.kind!r} is not one of {list(FILTERS)}")
