"""The physical range of every setting that bounds the robot's motion or timing, in one table.

:data:`LIMITS` maps ``section.field`` (the dotted path of a YAML file, ``controller.speed_m_s``)
to its :class:`Limit`. Each config dataclass checks its own fields against the table at load
(:func:`check_limits` in ``__post_init__``), so the YAML files, the CLI flags (which build the
same dataclasses), the ROS 1 parameters and the ROS 2 parameters (whose descriptors publish
these ranges, :func:`limit_for`) refuse the same values with the same message::

    controller.speed_m_s: expected a finite number in (0, 2] m/s, got 50.0 (the forward speed
    asked for; small legged robots trot at 0.2-1.5 m/s)

The ranges are what a small legged robot can physically do, not tuning advice: a value outside
them is a typo or a unit mistake (km/h for m/s, degrees for radians, ms for s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from trailnav.config.checks import check_number

__all__ = ["LIMITS", "Limit", "check_limits", "limit_for"]


@dataclass(frozen=True)
class Limit:
    """A closed (or left-open) range ``[lo, hi]`` in ``unit``, and what the setting is."""

    lo: float
    hi: float
    unit: str
    what: str
    lo_open: bool = False

    def check(self, name: str, value: object) -> None:
        """Raise :class:`~trailnav.errors.ConfigError` at ``name`` unless ``value`` is in range.

        >>> LIMITS["controller.speed_m_s"].check("speed_m_s", 50.0)
        Traceback (most recent call last):
        ...
        trailnav.errors.ConfigError: speed_m_s: expected a finite number in (0, 2] m/s, ...
        """
        check_number(
            name,
            value,
            self.lo,
            self.hi,
            lo_open=self.lo_open,
            hint=self.what,
            unit=self.unit,
        )

    def describe(self) -> str:
        """The range as text: ``(0, 2] m/s``."""
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}] {self.unit}".rstrip()

    def ros2_range(self) -> tuple[float, float]:
        """The closed range a ROS 2 ``FloatingPointRange`` can publish (an open end nudged in)."""
        lo = math.nextafter(self.lo, math.inf) if self.lo_open else self.lo
        return lo, self.hi


def _s(lo: float, hi: float, what: str, lo_open: bool = False) -> Limit:
    return Limit(lo, hi, "s", what, lo_open)


LIMITS: dict[str, Limit] = {
    # The controller: what the robot is commanded.
    "controller.speed_m_s": Limit(
        0.0,
        2.0,
        "m/s",
        "the forward speed asked for; small legged robots trot at 0.2-1.5 m/s",
        lo_open=True,
    ),
    "controller.max_lateral_m_s": Limit(0.0, 1.0, "m/s", "the lateral velocity limit", True),
    "controller.max_yaw_rate_rad_s": Limit(0.0, 3.0, "rad/s", "the yaw-rate limit", True),
    "controller.max_forward_accel_m_s2": Limit(
        0.0, 5.0, "m/s^2", "the forward acceleration limit", True
    ),
    "controller.max_lateral_accel_cmd_m_s2": Limit(
        0.0, 5.0, "m/s^2", "the rate limit of the lateral command", True
    ),
    "controller.max_yaw_accel_rad_s2": Limit(
        0.0, 20.0, "rad/s^2", "the rate limit of the yaw-rate command", True
    ),
    "controller.max_lateral_accel_m_s2": Limit(
        0.0, 5.0, "m/s^2", "curves are taken at v <= sqrt(a / |curvature|)", True
    ),
    "controller.max_lateral_per_forward": Limit(
        0.0, 2.0, "", "|vy| at most this times vx while tracking (0: off)"
    ),
    "controller.k_lateral_1_s": Limit(0.0, 10.0, "1/s", "lateral velocity per metre of offset"),
    "controller.k_heading_1_s": Limit(0.0, 10.0, "1/s", "yaw rate per radian of heading error"),
    "controller.k_offset_yaw_1_ms": Limit(
        0.0, 10.0, "1/(m s)", "yaw rate per metre of offset per m/s"
    ),
    "controller.curvature_feedforward": Limit(0.0, 2.0, "", "fraction of vx * curvature"),
    "controller.heading_lookahead_m": Limit(0.0, 5.0, "m", "heading taken this far ahead"),
    "controller.lost_stop_after_s": _s(0.0, 10.0, "trail lost this long: stop"),
    "controller.lost_yaw_decay_s": _s(0.0, 10.0, "the lost trail's yaw-rate decay", True),
    "controller.nominal_period_s": _s(0.0, 2.0, "the assumed first frame period", True),
    # The scene check: what is not a trail scene stops the robot.
    "scene.stop_after_s": _s(0.0, 10.0, "a view that is not a trail scene this long: stop"),
    "scene.moving_speed_m_s": Limit(
        0.0, 0.5, "m/s", "the robot walks (for the frozen-camera rule) above this"
    ),
    "scene.frozen_after_s": _s(0.0, 10.0, "a camera image unchanged this long while moving", True),
    # The filters: how long they coast on what they remember.
    "filter.improved.latency_s": _s(0.0, 2.0, "the estimate is predicted this far ahead"),
    "filter.improved.max_coast_s": _s(0.0, 10.0, "the estimate coasts at most this long", True),
    "filter.improved.max_coast_m": Limit(
        0.0, 5.0, "m", "the estimate coasts at most this far", True
    ),
    "filter.improved.max_coast_heading_rad": Limit(
        0.0, math.pi, "rad", "the estimate coasts through at most this much turn", True
    ),
    "filter.improved.observation_interval_tc_s": _s(
        0.0, 30.0, "time constant of the observation interval", True
    ),
    "filter.improved.walk_per_observation_m": Limit(
        0.0, 5.0, "m", "the speed governor: this far per accepted frame (0: off)"
    ),
    "filter.paper.max_hold_s": _s(0.0, 10.0, "the paper's filter holds its estimate this long"),
    # The ROS nodes: how soon a missing camera stops the robot.
    "node.no_frame_timeout_s": _s(0.05, 5.0, "no frame for this long: zero command"),
    "node.segment_time_limit_s": _s(
        0.0, 5.0, "a segmentation that takes longer: zero command", lo_open=True
    ),
    "node.max_frame_age_s": _s(0.0, 5.0, "frames older than this are dropped", True),
    "node.max_clock_skew_s": _s(
        0.0, 5.0, "frames stamped further ahead of the node's clock are refused", True
    ),
    "node.watchdog_rate_hz": Limit(1.0, 100.0, "Hz", "how often the watchdog looks"),
    "node.odom_timeout_s": _s(0.0, 5.0, "odometry older than this is not used", True),
}


def limit_for(section: str, name: str) -> Limit | None:
    """The limit of ``section.name`` (None: not a setting that bounds motion or timing)."""
    return LIMITS.get(f"{section}.{name}")


def check_limits(cfg: object, section: str) -> None:
    """Check every field of the dataclass ``cfg`` that :data:`LIMITS` names under ``section``."""
    for f in fields(cfg):  # type: ignore[arg-type]
        limit = LIMITS.get(f"{section}.{f.name}")
        if limit is not None:
            limit.check(f.name, getattr(cfg, f.name))
