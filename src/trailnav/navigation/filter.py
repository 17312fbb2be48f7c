"""trailnav's path filter: motion prediction, innovation gate, confidence, latency, coasting.

State ``x = (d, psi, kappa)``: the trail centreline relative to the body, as a constant-curvature
arc that crosses the body's y axis at ``y = d`` (left +) with direction ``psi`` (left +) and
curvature ``kappa`` (left turn +). Near the body it is ``y(x) ~ d + tan(psi) x + kappa x^2 / 2``,
the quantities :class:`~trailnav.navigation.geometry.TrailGeometry` measures.

Prediction (:func:`predict_path`): the body moves with the constant planar velocity ``motion``
held over the interval, integrated exactly (:func:`body_displacement`); the arc is expressed in
the new body frame, again by its crossing of the new y axis (solved with Newton's method; exact for
a constant-curvature trail). The covariance is propagated with the Jacobian of the linearised
lane-keeping model ``F = [[1, s, s^2/2], [0, 1, s], [0, 0, 1]]`` (``s`` the arc length travelled
along the trail) and grows with distance travelled and with time (``Q``).

Update: a Kalman update with ``H = I`` and measurement noise ``R = diag(sigma^2) / c^2`` (``c`` the
observation's confidence, floored at 0.05, when ``use_confidence``). An observation whose
innovation has a squared Mahalanobis distance above ``gate_chi2`` is rejected (e.g. a frame where
grass is taken for trail); ``max_rejections`` rejected frames in a row are tolerated, the next
rejected one re-initialises the filter from its measurement (the trail really changed). After
``max_coast_s`` without an accepted observation the estimate is invalid and the next observation
re-initialises it. The returned estimate is predicted forward by ``latency_s`` with the current
motion (the command acts that much after the image was taken); the internal state is not.

:func:`make_filter` picks the filter by ``FilterConfig.kind``.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import numpy.typing as npt

from trailnav.config import FilterConfig, GeometryConfig
from trailnav.errors import ConfigError
from trailnav.navigation.compensation import LearningOnly, PaperCompensation
from trailnav.types import BodyMotion, PathEstimate, TrailObservation

__all__ = [
    "ImprovedFilter",
    "PathFilter",
    "body_displacement",
    "make_filter",
    "predict_path",
]

_MIN_CONFIDENCE = 0.05
_F64 = npt.NDArray[np.float64]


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


def _sinc(z: float) -> float:
    return 1.0 - z * z / 6.0 if abs(z) < 1e-4 else math.sin(z) / z


def body_displacement(motion: BodyMotion, dt_s: float) -> tuple[float, float, float]:
    """Exact planar displacement (dx, dy, dtheta), in the old body frame, for constant velocity.

    >>> body_displacement(BodyMotion(1.0, 0.0, 0.0), 2.0)
    (2.0, 0.0, 0.0)
    """
    vx, vy, w = motion.vx_m_s, motion.vy_m_s, motion.yaw_rate_rad_s
    th = w * dt_s
    # Rotate the body-frame velocity by the mean heading over the interval, scaled by sinc.
    k = dt_s * _sinc(0.5 * th)
    c, s = math.cos(0.5 * th), math.sin(0.5 * th)
    return (k * (c * vx - s * vy), k * (s * vx + c * vy), th)


def predict_path(
    d: float, psi: float, kappa: float, dx: float, dy: float, dtheta: float
) -> tuple[float, float, float, float]:
    """The trail arc ``(d, psi, kappa)`` seen from the body moved by ``(dx, dy, dtheta)``.

    Returns:
        ``(d', psi', kappa, sigma)``: the new offset and heading, and the arc length ``sigma``
        from the old crossing point to the new one (positive forwards).

    >>> predict_path(0.5, 0.0, 0.0, 0.0, 0.1, 0.0)[:2]
    (0.4, 0.0)
    """
    c, s = math.cos(dtheta), math.sin(dtheta)

    def point(sig: float) -> tuple[float, float]:
        h = 0.5 * kappa * sig
        k = sig * _sinc(h)
        return k * math.cos(psi + h), d + k * math.sin(psi + h)

    sig = 0.0
    for _ in range(6):
        px, py = point(sig)
        qx = c * (px - dx) + s * (py - dy)
        slope = math.cos(psi + kappa * sig - dtheta)  # d qx / d sigma
        if abs(slope) < 1e-6:
            break
        step = qx / slope
        sig -= step
        if abs(step) < 1e-12:
            break
    px, py = point(sig)
    d_new = -s * (px - dx) + c * (py - dy)
    psi_new = psi + kappa * sig - dtheta
    return d_new, psi_new, kappa, sig


class ImprovedFilter:
    """Motion-predicted, gated Kalman filter of (offset, heading, curvature).

    Args:
        cfg: filter settings; ``cfg.improved`` holds this filter's. It always works in metric
            space (``cfg.geometry_space`` only affects the paper's filter).

    Attributes:
        last_mahalanobis2: squared Mahalanobis distance of the latest innovation (NaN: none).
        rejections: rejected observations in a row that agree with each other.
    """

    def __init__(self, cfg: FilterConfig) -> None:
        c = cfg.improved
        for name in (
            "sigma_offset_m",
            "sigma_heading_rad",
            "sigma_curvature_1_m",
            "gate_chi2",
            "max_coast_s",
        ):
            v = getattr(c, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"filter.improved.{name}: expected a number > 0, got {v!r}")
        for name in (
            "process_offset_m_per_sqrt_m",
            "process_heading_rad_per_sqrt_m",
            "process_curvature_1_m_per_sqrt_m",
            "process_per_sqrt_s",
            "latency_s",
        ):
            v = getattr(c, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"filter.improved.{name}: expected a number >= 0, got {v!r}")
        if not isinstance(c.max_rejections, int) or c.max_rejections < 0:
            raise ConfigError(
                "filter.improved.max_rejections: expected an integer >= 0, "
                f"got {c.max_rejections!r}"
            )
        self.cfg = c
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
        self._conf = 0.0
        self.rejections = 0
        self._rejected: _F64 | None = None  # the last rejected observation, moved with the body
        self.last_mahalanobis2 = math.nan

    # ------------------------------------------------------------------------------ steps
    def _predict(self, motion: BodyMotion, dt: float) -> None:
        assert self._x is not None and self._p is not None
        dx, dy, dth = body_displacement(motion, dt)
        d, psi, kappa, sig = predict_path(
            float(self._x[0]), float(self._x[1]), float(self._x[2]), dx, dy, dth
        )
        f = np.array([[1.0, sig, 0.5 * sig * sig], [0.0, 1.0, sig], [0.0, 0.0, 1.0]])
        dist = math.hypot(dx, dy)
        q = self._q_dist * dist + self.cfg.process_per_sqrt_s**2 * dt
        self._x = np.array([d, psi, kappa])
        self._p = f @ self._p @ f.T + np.diag(q)
        if self._rejected is not None:
            r = self._rejected
            self._rejected = np.array(
                predict_path(float(r[0]), float(r[1]), float(r[2]), dx, dy, dth)[:3]
            )

    def _init(self, z: _F64, r: _F64, stamp_s: float, conf: float) -> None:
        self._x = z.copy()
        self._p = np.diag(r)
        self._last_accept_s = stamp_s
        self._conf = conf
        self.rejections = 0
        self._rejected = None

    def _reject(self, z: _F64, r: _F64) -> bool:
        """Count a rejected observation; True when the rejected ones agree and should win.

        Consecutive rejections count only while each agrees (within the gate, with both
        observations' noise) with the previous rejected one moved by the body's motion.
        """
        prev = self._rejected
        agree = False
        if prev is not None:
            diff = z - prev
            agree = float(np.sum(diff * diff / (2.0 * r))) <= self.cfg.gate_chi2
        self.rejections = self.rejections + 1 if agree else 1
        self._rejected = z.copy()
        return self.rejections > self.cfg.max_rejections

    @staticmethod
    def _measurement(obs: TrailObservation | None) -> _F64 | None:
        if obs is None or not obs.found:
            return None
        z = np.array([obs.lateral_offset_m, obs.heading_error_rad, obs.curvature_1_m])
        if not np.all(np.isfinite(z)) or not math.isfinite(obs.confidence):
            return None
        return z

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
            or stamp_s - self._last_accept_s > c.max_coast_s
        )
        accepted = False
        self.last_mahalanobis2 = math.nan
        z = self._measurement(obs)
        if z is not None:
            assert obs is not None
            conf = min(1.0, max(0.0, obs.confidence))
            scale = max(conf, _MIN_CONFIDENCE) ** 2 if c.use_confidence else 1.0
            r = self._r0 / scale
            if lost:
                self._init(z, r, stamp_s, conf)
                accepted = True
            else:
                assert self._x is not None and self._p is not None
                innov = z - self._x
                s_mat = self._p + np.diag(r)
                s_inv = np.linalg.inv(s_mat)
                m2 = float(innov @ s_inv @ innov)
                self.last_mahalanobis2 = m2
                if m2 <= c.gate_chi2:
                    gain = self._p @ s_inv  # (3, 3)
                    self._x = self._x + gain @ innov
                    i_k = np.eye(3) - gain
                    self._p = i_k @ self._p @ i_k.T + gain @ np.diag(r) @ gain.T  # Joseph form
                    self._last_accept_s = stamp_s
                    self._conf = conf
                    self.rejections = 0
                    self._rejected = None
                    accepted = True
                elif self._reject(z, r):
                    self._init(z, r, stamp_s, conf)
                    accepted = True
        if self._x is not None and not np.all(np.isfinite(self._x)):
            self.reset()
            self._t = stamp_s
        return self._output(stamp_s, motion, accepted)

    def _output(self, stamp_s: float, motion: BodyMotion, accepted: bool) -> PathEstimate:
        c = self.cfg
        if self._x is None or self._last_accept_s is None:
            return PathEstimate(False, 0.0, 0.0, 0.0, 0.0, stamp_s, accepted=False)
        age = stamp_s - self._last_accept_s
        valid = age <= c.max_coast_s
        d, psi, kappa = float(self._x[0]), float(self._x[1]), float(self._x[2])
        if c.latency_s > 0:
            dx, dy, dth = body_displacement(motion, c.latency_s)
            d, psi, kappa, _ = predict_path(d, psi, kappa, dx, dy, dth)
        conf = self._conf * max(0.0, 1.0 - age / c.max_coast_s) if valid else 0.0
        return PathEstimate(
            valid=valid,
            lateral_offset_m=d if valid else 0.0,
            heading_error_rad=psi if valid else 0.0,
            curvature_1_m=kappa if valid else 0.0,
            confidence=conf,
            stamp_s=stamp_s + c.latency_s,
            accepted=accepted,
            coeffs=(d, math.tan(psi), 0.5 * kappa) if valid else (),
        )


def make_filter(cfg: FilterConfig, geometry: GeometryConfig | None = None) -> PathFilter:
    """The path filter named by ``cfg.kind``: "none" (learning only), "paper" or "improved".

    ``geometry`` gives the paper's filters the reference distances of the metric fit.
    """
    if cfg.kind == "none":
        return LearningOnly(cfg, geometry)
    if cfg.kind == "paper":
        return PaperCompensation(cfg, geometry=geometry)
    if cfg.kind == "improved":
        return ImprovedFilter(cfg)
    raise ConfigError(f"filter.kind: {cfg.kind!r} is not one of ['none', 'paper', 'improved']")
