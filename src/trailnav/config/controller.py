"""The velocity controller's configuration: gains, limits and the trail-lost behaviour."""

from __future__ import annotations

from dataclasses import dataclass

from trailnav.config.params import check_params, param

__all__ = ["ControllerConfig"]

_F = (0.0, 1.0)  # a fraction
_GAIN = (0.0, 10.0)


@dataclass(frozen=True)
class ControllerConfig:
    """Velocity controller and trail-lost behaviour.

    Attributes:
        speed_m_s: forward speed asked by the user (0.2-1.0 m/s for the paper's robot).
        k_lateral_1_s: lateral velocity per metre of offset.
        k_heading_1_s: yaw rate per radian of heading error.
        k_offset_yaw_1_ms: yaw rate per metre of offset per m/s of speed (steers back gently).
        curvature_feedforward: fraction of vx * curvature added to the yaw rate.
        heading_lookahead_m: where an estimate gives the path at the body (the improved
            filter), the heading is taken this far along the arc (0: the tangent at the body).
            0.8 m and 0.4 m give the same mean lateral error, 0.8 m the smaller largest
            errors, both less than the tangent (perfect perception; docs/navigation.md).
        max_lateral_accel_m_s2: curves are taken at v <= sqrt(a / |curvature|).
        min_confidence: below this the command is marked degraded and slowed.
        implausible_speed_fraction, implausible_plausibility: an estimate whose plausibility
            is below ``implausible_plausibility`` (the frame does not look like a trail) walks
            at most ``implausible_speed_fraction`` of ``speed_m_s``, DEGRADED. Milder doubt
            slows through the confidence, which the plausibility multiplies.
        yaw_floor_fraction, full_yaw_confidence: the yaw rate is at most
            ``max_yaw_rate_rad_s * max(yaw_floor_fraction, min(p, c / full_yaw_confidence))``
            with ``p`` the estimate's plausibility (the geometry's: how far the frame looks
            like a trail) and ``c`` its confidence (which ``p`` multiplies): what does not look
            like a trail, or is barely seen, is never steered hard (0.36 rad/s at 0). A
            plausible trail at ``c >= full_yaw_confidence`` is steered as hard as it needs:
            the bundled model is unsure of real trails too (confidence 0.1-0.3 on hard ones),
            and a bound that falls with ``c`` up to ``min_confidence`` (0.3) holds the robot to
            0.56 rad/s in a bend that needs 1.0 (docs/navigation.md).
        lost_slow_fraction: speed fraction while searching for a lost trail.
        lost_stop_after_s: trail lost longer than this: stop (zero velocity).
        lost_yaw_decay_s: while searching, the last yaw rate decays with this time constant.
        nominal_period_s: time step assumed for the rate limits of the first command (and after
            the clock goes backwards); 0.25 s is the paper's 4 Hz perception.
        max_lateral_m_s, max_yaw_rate_rad_s: command limits.
        max_lateral_per_forward: while tracking, |vy| is also at most this times the forward
            speed the command walks at, after slowing for curves and low confidence (0: no such
            limit), so the body side-steps at most this far per metre walked, at any speed.
            At 0.2 m/s the lateral term (up to 0.35 m/s) would outrun the walk and, fed a
            look-ahead offset (learning only, the paper's filter: the chord's offset, 0.3-0.4 m
            outwards in a 0.3 1/m bend), step the body off the outside of S-bends
            (docs/navigation.md). The speed is taken before the rate limit, not the forward
            speed still ramping up from standstill (a start, a reset): a robot started off the
            centreline needs to side-step faster than that.
        max_forward_accel_m_s2, max_lateral_accel_cmd_m_s2, max_yaw_accel_rad_s2: rate limits
            of the vx, vy and yaw-rate commands (per second of frame time).
    """

    speed_m_s: float = param(
        0.6,
        "m/s",
        (0.0, 2.0),
        lo_open=True,
        help="the forward speed asked for; small legged robots trot at 0.2-1.5 m/s",
    )
    k_lateral_1_s: float = param(0.8, "1/s", _GAIN, help="lateral velocity per metre of offset")
    k_heading_1_s: float = param(1.8, "1/s", _GAIN, help="yaw rate per radian of heading error")
    k_offset_yaw_1_ms: float = param(
        0.3, "1/(m s)", _GAIN, help="yaw rate per metre of offset per m/s"
    )
    curvature_feedforward: float = param(1.0, "", (0.0, 2.0), help="fraction of vx * curvature")
    heading_lookahead_m: float = param(0.8, "m", (0.0, 5.0), help="heading taken this far ahead")
    max_lateral_m_s: float = param(
        0.35, "m/s", (0.0, 1.0), lo_open=True, help="the lateral velocity limit"
    )
    max_yaw_rate_rad_s: float = param(
        1.2, "rad/s", (0.0, 3.0), lo_open=True, help="the yaw-rate limit"
    )
    max_forward_accel_m_s2: float = param(
        1.0, "m/s^2", (0.0, 5.0), lo_open=True, help="the forward acceleration limit"
    )
    max_lateral_accel_cmd_m_s2: float = param(
        2.0, "m/s^2", (0.0, 5.0), lo_open=True, help="the rate limit of the lateral command"
    )
    max_yaw_accel_rad_s2: float = param(
        4.0, "rad/s^2", (0.0, 20.0), lo_open=True, help="the rate limit of the yaw-rate command"
    )
    max_lateral_per_forward: float = param(
        0.5, "", (0.0, 2.0), help="|vy| at most this times vx while tracking (0: off)"
    )
    max_lateral_accel_m_s2: float = param(
        0.6,
        "m/s^2",
        (0.0, 5.0),
        lo_open=True,
        help="curves are taken at v <= sqrt(a / |curvature|)",
    )
    min_speed_fraction: float = param(0.3, "", _F, help="the slowest fraction of speed_m_s")
    implausible_speed_fraction: float = param(
        0.5, "", _F, help="at most this fraction of speed_m_s on a frame not like a trail"
    )
    implausible_plausibility: float = param(
        0.5, "", _F, help="below this plausibility a frame does not look like a trail"
    )
    min_confidence: float = param(0.3, "", _F, help="below this the command is degraded and slowed")
    yaw_floor_fraction: float = param(
        0.3, "", _F, help="the yaw-rate bound of a doubted trail, a fraction of the limit"
    )
    full_yaw_confidence: float = param(
        0.15, "", _F, help="a plausible trail this confident is steered as hard as it needs"
    )
    lost_slow_fraction: float = param(
        0.3, "", _F, help="speed fraction while searching for a lost trail"
    )
    lost_stop_after_s: float = param(1.5, "s", (0.0, 10.0), help="trail lost this long: stop")
    lost_yaw_decay_s: float = param(
        0.5, "s", (0.0, 10.0), lo_open=True, help="the lost trail's yaw-rate decay"
    )
    nominal_period_s: float = param(
        0.25, "s", (0.0, 2.0), lo_open=True, help="the assumed first frame period"
    )

    def __post_init__(self) -> None:
        check_params(self)
