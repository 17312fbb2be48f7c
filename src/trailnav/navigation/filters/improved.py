"""trailnav's path filter: motion prediction, innovation gate, confidence, latency, coasting.

State ``x = (d, psi, kappa)``: the trail centreline relative to the body, as a constant-curvature
arc that crosses the body's y axis at ``y = d`` (left +) with direction ``psi`` (left +) and
curvature ``kappa`` (left turn +). Near the body it is ``y(x) ~ d + tan(psi) x + kappa x^2 / 2``.

Measurement (:func:`~trailnav.navigation.filters.arc.chord_measurement`): the geometry does not
report the arc at the body (the camera sees the ground from about a metre ahead) but its
look-ahead line, the chord of the path between ``a`` and ``b`` ahead (``TrailObservation.chord_m``)
carried back to the body, computed for the arc as a circle in closed form (for a parabola it
would be ``z = (d - kappa a b / 2, atan(tan(psi) + kappa (a + b) / 2), kappa)``). The update uses
this measurement function and its Jacobian (an extended Kalman filter); the output to the
controller is the same look-ahead line at the geometry's nominal chord (``near_m``, ``far_m``),
as every filter hands it, plus the arc at the body (``PathEstimate.at_body``), by which the
controller then steers. Treating the chord as the arc at the body would predict the trail off
to the outside of a bend by ``kappa (a + b) / 2`` times the distance travelled, every frame.

Prediction (:func:`~trailnav.navigation.filters.arc.predict_path`): the body moves with the
constant planar velocity ``motion`` held over the interval, integrated exactly
(:func:`~trailnav.navigation.filters.arc.body_displacement`); the arc is expressed in the new
body frame, again by its crossing of the new y axis (solved with Newton's method; exact for a
constant-curvature trail). The covariance grows with distance travelled and with time
(:mod:`~trailnav.navigation.filters.kalman`).

Update: measurement noise ``R = diag(sigma^2) / c^2`` (``c`` the observation's confidence, floored
at 0.05, when ``use_confidence``). Besides the frame's midline, the filter measures the centreline
rebuilt from the edge points that pass their own gate against the predicted edges, and from each
edge alone (:mod:`~trailnav.navigation.filters.association` says which is fused). An observation
whose innovation has a squared Mahalanobis distance above ``gate_chi2`` is rejected (e.g. a frame
where grass is taken for trail); more than ``max_rejections`` rejected frames in a row that agree
with each other re-initialise the filter from the latest (the trail really changed). The estimate
coasts on its prediction while no observation is accepted, within the limits of
:class:`~trailnav.navigation.filters.governor.Coasting`; its confidence falls linearly towards
them, beyond them the estimate is invalid and the next observation re-initialises it. The
returned estimate is predicted forward by ``latency_s`` with the current motion (the command
acts that much after the image was taken); the internal state is not. It also carries the
observation-rate governor's speed limit (``PathEstimate.max_speed_m_s``,
:class:`~trailnav.navigation.filters.governor.SpeedGovernor`).

:class:`MotionKalmanFilter` composes these parts; it is registered as ``filter.kind: improved``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from trailnav.config import FilterConfig, GeometryConfig
from trailnav.navigation.filters.arc import _chord_terms, body_displacement, predict_path
from trailnav.navigation.filters.association import (
    Candidate,
    Prediction,
    Rival,
    associate,
    checked_chord,
)
from trailnav.navigation.filters.governor import Coasting, SpeedGovernor
from trailnav.navigation.filters.kalman import ArcKalman
from trailnav.navigation.filters.registry import register_filter
from trailnav.types import BodyMotion, PathEstimate, TrailObservation

__all__ = ["MotionKalmanFilter"]

_MIN_CONFIDENCE = 0.05
_F64 = npt.NDArray[np.float64]


@register_filter("improved")
class MotionKalmanFilter:
    """Motion-predicted, gated Kalman filter of (offset, heading, curvature).

    Args:
        cfg: filter settings; ``cfg.improved`` holds this filter's. It always works on the
            ground plane (the pixel space of the paper experiment is for the paper's filters).
        geometry: the geometry settings; their ``near_m, far_m`` chord is the look-ahead line
            the output reports (default: :class:`~trailnav.config.GeometryConfig`'s).

    Attributes:
        last_mahalanobis2: squared Mahalanobis distance of the latest midline innovation (NaN:
            none).
        width_m: the trail width remembered from accepted frames (0: none yet): a midline
            frame's median width, or an edge-point frame's median over the rows whose two
            edges are inside their gates; one-edge frames leave it as it is.
        last_source: what the latest frame's fused measurement was: ``midline``, ``edges``
            (the centreline rebuilt from the edge points inside their gate), ``left`` or
            ``right`` (an edge hypothesis), or ``""`` when nothing was fused.
    """

    def __init__(self, cfg: FilterConfig, geometry: GeometryConfig | None = None) -> None:
        c = cfg.improved
        g = geometry or GeometryConfig()
        self._chord = (float(g.near_m), float(g.far_m))
        self.cfg = c
        self._geometry = g
        self._r0 = np.array([c.sigma_offset_m, c.sigma_heading_rad, c.sigma_curvature_1_m]) ** 2
        self._kf = ArcKalman(c, self._chord)
        self._rival = Rival(c.gate_chi2, c.max_rejections)
        self._coast = Coasting(c)
        self._governor = SpeedGovernor(c)
        self.reset()

    @property
    def rejections(self) -> int:
        """The rival's votes (:class:`~trailnav.navigation.filters.association.Rival`).

        Rejected observations that agree with each other, in a row, less one for each
        accepted frame since the rival appeared.
        """
        return self._rival.votes

    @property
    def observation_interval_s(self) -> float:
        """The mean interval between accepted observations (0: none yet)."""
        return self._governor.interval_s

    def reset(self) -> None:
        """Forget the estimate (the next observation initialises it)."""
        self._kf.reset()
        self._rival.reset()
        self._coast.restart()
        self._governor.reset()
        self._t: float | None = None
        self._last_accept_s: float | None = None
        self._conf = 0.0
        self.last_mahalanobis2 = math.nan
        self.width_m = 0.0  # remembered trail width (0: none yet)
        self.last_source = ""  # the latest fused measurement: midline, edges, left or right

    def _predict(self, motion: BodyMotion, dt: float) -> None:
        dx, dy, dth = body_displacement(motion, dt)
        self._kf.predict(dx, dy, dth, dt)
        self._coast.move(math.hypot(dx, dy), dth)
        self._rival.move(dx, dy, dth)

    def _start(
        self, z: _F64, r: _F64, chord: tuple[float, float], stamp_s: float, conf: float
    ) -> None:
        self._kf.start(z, r, chord)
        self._last_accept_s = stamp_s
        self._coast.restart()
        self._conf = conf
        self._rival.reset()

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
        if self._kf.x is not None and self._t is not None and stamp_s > self._t:
            self._predict(motion, stamp_s - self._t)
        self._t = stamp_s

        lost = (
            self._kf.x is None
            or self._last_accept_s is None
            or self._coast.fraction(stamp_s - self._last_accept_s) > 1.0
        )
        accepted = False
        prev_accept_s = self._last_accept_s
        self.last_mahalanobis2 = math.nan
        self.last_source = ""
        z = self._measurement(obs)
        if z is not None:
            assert obs is not None
            chord = checked_chord(obs.chord_m, self._chord)
            conf = min(1.0, max(0.0, obs.confidence))
            scale = max(conf, _MIN_CONFIDENCE) ** 2 if c.use_confidence else 1.0
            r = self._r0 / scale
            if lost:
                self._start(z, r, chord, stamp_s, conf)
                self.last_source = "midline"
                self._remember_width(obs.width_m)
                accepted = True
            else:
                kf = self._kf
                assert kf.x is not None and kf.p is not None
                gate = kf.innovation(z, chord, r)
                self.last_mahalanobis2 = gate.m2
                midline = Candidate("midline", z, r, chord, gate, obs.width_m)
                pred = Prediction(kf.x, kf.p, self.width_m)
                chosen = associate(obs, midline, pred, c, self._geometry, self._chord)
                if chosen is not None:
                    kf.update(chosen.gate, chosen.r)
                    self._last_accept_s = stamp_s
                    self._coast.restart()
                    self._conf = conf
                    self._rival.outvoted()
                    accepted = True
                    self.last_source = chosen.source
                    if chosen.source in ("midline", "edges"):
                        self._remember_width(chosen.width_m)
                elif self._rival.reject(z, r, chord):
                    self._start(z, r, chord, stamp_s, conf)
                    self._remember_width(obs.width_m)
                    self.last_source = "midline"
                    accepted = True
        if accepted:
            self._governor.accepted(prev_accept_s, stamp_s)
        x = self._kf.x
        if x is not None and not (
            all(math.isfinite(v) for v in x.tolist()) and abs(float(x[1])) < 0.5 * math.pi
        ):
            self.reset()
            self._t = stamp_s
        return self._output(stamp_s, motion, accepted)

    def _remember_width(self, width_m: float) -> None:
        # Kept across re-initialisations (the trail's width does not change because the
        # estimate was lost); forgotten only by reset().
        if math.isfinite(width_m) and width_m > 0.0:
            a = 1.0 if self.width_m <= 0.0 else self.cfg.width_memory
            self.width_m += a * (width_m - self.width_m)

    def _output(self, stamp_s: float, motion: BodyMotion, accepted: bool) -> PathEstimate:
        c = self.cfg
        x = self._kf.x
        if x is None or self._last_accept_s is None:
            return PathEstimate(False, 0.0, 0.0, 0.0, 0.0, stamp_s, accepted=False)
        age = stamp_s - self._last_accept_s
        coast = self._coast.fraction(age)
        valid = coast <= 1.0
        d, psi, kappa = float(x[0]), float(x[1]), float(x[2])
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
            max_speed_m_s=self._governor.max_speed(age),
        )
