"""Velocity controller: path estimate -> (vx, vy, yaw rate), with limits and trail-lost behaviour.

Tracking (valid estimate with offset ``d``, heading ``psi`` and curvature ``kappa``, all REP 103).
``d`` and ``psi`` are the estimate's look-ahead chord (the paper steers by its yaw to the
midpoints ahead) unless the estimate also gives the path at the body (``at_body``, the improved
filter): then ``d`` is the offset at the body and ``psi`` the heading ``heading_lookahead_m``
along the arc. Steering by a chord 1.75 m ahead turns the robot into a bend before it reaches
it and cuts the corner by about ``kappa L^2 / 2`` (half a metre at 0.35 1/m), which at low speed
takes the robot off narrow trails in tight bends; a filter that carries the arc to the body
can steer without that.

    vx       = speed, reduced to sqrt(max_lateral_accel / |kappa|) in curves (floored at
               min_speed_fraction * speed) and, below min_confidence, by confidence / min_confidence
               (same floor; status DEGRADED), then at most the estimate's ``max_speed_m_s`` (the
               improved filter's observation-rate governor; same floor; status DEGRADED), and
               at most implausible_speed_fraction * speed when the estimate's plausibility is
               below implausible_plausibility (what is seen does not look like a trail;
               status DEGRADED)
    vy       = k_lateral * d, at most max_lateral_per_forward * v, where v is the forward speed
               the command walks at (after slowing for curves and confidence, before the rate
               limit): while vx ramps up from standstill the body may side-step faster than
               that fraction of the ramping vx, which a robot started off the centreline needs
    yaw_rate = k_heading * psi + k_offset_yaw * vx * d + curvature_feedforward * vx * kappa,
               at most max_yaw_rate * max(yaw_floor_fraction, min(plausibility, confidence /
               full_yaw_confidence)): what does not look like a trail (the geometry's
               plausibility, which also multiplies the confidence) or is barely seen is never
               steered hard, while a plausible trail seen with modest confidence still is

then clipped to the limits and rate-limited per axis with the time between stamps (frame time,
not wall time). Trail lost (invalid estimate): SEARCHING for ``lost_stop_after_s`` (slow to
``lost_slow_fraction * speed``, no lateral velocity, the last yaw rate decaying with time constant
``lost_yaw_decay_s``), then STOPPED (zero velocity) until a valid estimate returns (TRACKING).
Non-finite input gives a zero FAULT command with the reason; the rate limiter then restarts from
zero (the locomotion controller is told to stand still). Every command is finite and within the
limits. The command is mirror-symmetric: negating d, psi and kappa (and ``at_body``) negates vy
and yaw rate.
"""

from __future__ import annotations

import math

from trailnav.config import ControllerConfig
from trailnav.types import CommandStatus, PathEstimate, VelocityCommand

__all__ = ["Controller", "rate_limit"]


def rate_limit(target: float, previous: float, max_rate: float, dt_s: float) -> float:
    """``target`` moved towards from ``previous`` by at most ``max_rate * dt_s``.

    >>> rate_limit(1.0, 0.0, 2.0, 0.25)
    0.5
    """
    step = max_rate * dt_s
    return previous + min(step, max(-step, target - previous))


def _clip(v: float, limit: float) -> float:
    return min(limit, max(-limit, v))


class Controller:
    """Path-following velocity controller with a trail-lost behaviour.

    Args:
        cfg: gains, limits and the user's forward speed (checked by :class:`ControllerConfig`).
    """

    def __init__(self, cfg: ControllerConfig) -> None:
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        """Start again from standstill."""
        self._vx = self._vy = self._wz = 0.0
        self._stamp: float | None = None
        self._lost_since: float | None = None

    def fault(self, stamp_s: float, reason: str) -> VelocityCommand:
        """A zero FAULT command; the next command ramps up from standstill."""
        return self._zero(stamp_s, CommandStatus.FAULT, reason)

    def stop(self, stamp_s: float, reason: str) -> VelocityCommand:
        """A zero STOPPED command decided outside the controller (no trail scene for long)."""
        return self._zero(stamp_s, CommandStatus.STOPPED, reason)

    def hold(self, cmd: VelocityCommand) -> None:
        """Take ``cmd`` as the command last sent, in place of this controller's own.

        A turn in place decided outside it: the next command's rate limits start from it, not
        from the command it replaced.
        """
        self._vx, self._vy, self._wz = cmd.vx, cmd.vy, cmd.yaw_rate
        if math.isfinite(cmd.stamp):
            self._stamp = cmd.stamp

    def _zero(self, stamp_s: float, status: CommandStatus, reason: str) -> VelocityCommand:
        """A zero command; the next one ramps up from standstill."""
        self._vx = self._vy = self._wz = 0.0
        if math.isfinite(stamp_s):
            self._stamp = stamp_s
        return VelocityCommand.zero(stamp_s if math.isfinite(stamp_s) else 0.0, status, reason)

    def update(self, estimate: PathEstimate, stamp_s: float) -> VelocityCommand:
        """The command for ``estimate`` at time ``stamp_s`` (frame clock, seconds)."""
        cfg = self.cfg
        if not math.isfinite(stamp_s):
            return self.fault(math.nan, f"non-finite stamp {stamp_s!r}")
        values = (estimate.lateral_offset_m, estimate.heading_error_rad, estimate.curvature_1_m)
        at_body = estimate.at_body or ()
        if estimate.valid and not all(
            math.isfinite(v)
            for v in (*values, estimate.confidence, estimate.plausibility, *at_body)
        ):
            return self.fault(
                stamp_s,
                "non-finite path estimate (offset, heading, curvature, confidence) = "
                f"({values[0]!r}, {values[1]!r}, {values[2]!r}, {estimate.confidence!r}), "
                f"at the body (offset, heading) = {estimate.at_body!r}",
            )
        if self._stamp is None or stamp_s < self._stamp:
            dt = cfg.nominal_period_s  # first command, or the clock was restarted
            if self._stamp is not None:
                self.reset()
        else:
            dt = stamp_s - self._stamp
        self._stamp = stamp_s

        speed = cfg.speed_m_s
        reason = ""
        if estimate.valid:
            self._lost_since = None
            status = CommandStatus.TRACKING
            d, psi, kappa = values
            v = speed
            kabs = abs(kappa)
            if kabs > 1e-9:
                v = min(
                    v,
                    max(
                        math.sqrt(cfg.max_lateral_accel_m_s2 / kabs), cfg.min_speed_fraction * speed
                    ),
                )
            conf = min(1.0, max(0.0, estimate.confidence))
            if conf < cfg.min_confidence:
                status = CommandStatus.DEGRADED
                reason = f"low confidence {conf:.2f}"
                v *= max(cfg.min_speed_fraction, conf / cfg.min_confidence)
            cap = max(estimate.max_speed_m_s, cfg.min_speed_fraction * speed)
            if cap < v:
                # The path is not observed often enough for this speed (the improved filter's
                # observation-rate governor): walk no further per observation than it allows.
                v = cap
                status = CommandStatus.DEGRADED
                reason = f"path observed too rarely for more than {cap:.2f} m/s"
            plaus = min(1.0, max(0.0, estimate.plausibility))
            if plaus < cfg.implausible_plausibility:
                # What is seen does not look like a trail: never more than a careful walk, and
                # never TRACKING, however slow the command already is.
                v = min(v, cfg.implausible_speed_fraction * speed)
                status = CommandStatus.DEGRADED
                reason = reason or f"plausibility {plaus:.2f}"
            seen = conf / cfg.full_yaw_confidence if cfg.full_yaw_confidence > 0 else 1.0
            wz_limit = cfg.max_yaw_rate_rad_s * max(cfg.yaw_floor_fraction, min(plaus, seen))
            if estimate.at_body is not None:
                # The estimate knows the path at the body: steer by the offset there and the
                # heading a short look-ahead on along the arc.
                d = estimate.at_body[0]
                psi = estimate.at_body[1] + kappa * cfg.heading_lookahead_m
            vy_t = cfg.k_lateral_1_s * d
            if cfg.max_lateral_per_forward > 0:
                # the speed this command walks at (slowed in curves and at low confidence):
                # the body never slides sideways faster than it walks forwards allows
                vy_t = _clip(vy_t, cfg.max_lateral_per_forward * v)
            wz_t = cfg.k_heading_1_s * psi + cfg.k_offset_yaw_1_ms * v * d
            wz_t += cfg.curvature_feedforward * v * kappa
            wz_t = _clip(wz_t, wz_limit)
            vx_t = v
        else:
            if self._lost_since is None:
                self._lost_since = stamp_s
            lost_for = stamp_s - self._lost_since
            if lost_for >= cfg.lost_stop_after_s:
                self._vx = self._vy = self._wz = 0.0
                return VelocityCommand.zero(
                    stamp_s, CommandStatus.STOPPED, f"trail lost for {lost_for:.2f} s"
                )
            status = CommandStatus.SEARCHING
            reason = f"trail lost for {lost_for:.2f} s"
            vx_t = cfg.lost_slow_fraction * speed
            vy_t = 0.0
            wz_t = self._wz * math.exp(-dt / cfg.lost_yaw_decay_s)

        vx_t = min(speed, max(0.0, vx_t))
        vy_t = _clip(vy_t, cfg.max_lateral_m_s)
        wz_t = _clip(wz_t, cfg.max_yaw_rate_rad_s)
        # Rate limits, then the limits again (rounding must not step over them).
        vx = rate_limit(vx_t, self._vx, cfg.max_forward_accel_m_s2, dt)
        self._vx = min(speed, max(0.0, vx))
        self._vy = _clip(
            rate_limit(vy_t, self._vy, cfg.max_lateral_accel_cmd_m_s2, dt), cfg.max_lateral_m_s
        )
        self._wz = _clip(
            rate_limit(wz_t, self._wz, cfg.max_yaw_accel_rad_s2, dt), cfg.max_yaw_rate_rad_s
        )
        return VelocityCommand(self._vx, self._vy, self._wz, stamp_s, status, reason)
