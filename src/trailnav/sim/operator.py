"""A person driving the robot along the trail for a recording (``trailnav sim --record``).

``trailnav adapt`` learns a site from one walk that a user drives with a joystick (or leads at
low speed), weaving gently from one side of the trail to the other (README, "From one walk"):
the footprint then reaches across the trail, and the frames show it from off its middle, as
the robot sees it whenever it drifts. A walk held on the centreline teaches the model the
trail from its middle only.

The simulated operator knows where the trail is. It walks at the commanded speed and steers
by pure pursuit towards the point ``lookahead_m`` ahead on a line that swings ``amplitude``
of the trail's half width either side of the centreline, one swing each ``wavelength_m``:

    target(s)  = centreline(s + L) + amplitude * half_width(s + L) * sin(2 pi (s + L) / wavelength)
    yaw_rate   = 2 v sin(alpha) / d       (alpha, d: the target's bearing and distance in the body)

clipped to ``max_yaw_rate_rad_s``; no side-step, as a person drives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trailnav.config.checks import check_number
from trailnav.sim.robot import RobotState
from trailnav.sim.trail import Trail, TrailTracker

__all__ = ["Operator", "WeaveConfig"]


@dataclass(frozen=True)
class WeaveConfig:
    """How the operator weaves across the trail.

    Attributes:
        amplitude: the swing either side of the centreline, a fraction of the half width
            (0: on the centreline; at most 0.9, so that the body stays on the trail).
        wavelength_m: trail length of one swing left and right (2-50 m).
        lookahead_m: distance to the pursued point (0.3-5 m).
        max_yaw_rate_rad_s: the operator's yaw-rate limit (0.1-3 rad/s).
    """

    amplitude: float = 0.5
    wavelength_m: float = 6.0
    lookahead_m: float = 1.0
    max_yaw_rate_rad_s: float = 1.0

    def __post_init__(self) -> None:
        check_number("amplitude", self.amplitude, 0.0, 0.9, hint="of the trail's half width")
        check_number("wavelength_m", self.wavelength_m, 2.0, 50.0, unit="m")
        check_number("lookahead_m", self.lookahead_m, 0.3, 5.0, unit="m")
        check_number("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 0.1, 3.0, unit="rad/s")


class Operator:
    """Drives the body along ``trail`` at ``speed_m_s``, weaving as ``cfg`` says."""

    def __init__(self, trail: Trail, cfg: WeaveConfig, speed_m_s: float) -> None:
        self.trail = trail
        self.cfg = cfg
        self.speed_m_s = speed_m_s
        self._tracker = TrailTracker(trail)

    def command(self, state: RobotState) -> tuple[float, float, float]:
        """(vx, vy, yaw rate) for the body in ``state``."""
        tr, cfg = self.trail, self.cfg
        s_body, *_ = self._tracker.query(state.x, state.y)
        s = min(s_body + cfg.lookahead_m, float(tr.s_m[-1]))
        half = 0.5 * float(np.interp(s, tr.s_m, tr.width_m))
        lateral = cfg.amplitude * half * math.sin(2.0 * math.pi * s / cfg.wavelength_m)
        tx, ty, _ = tr.pose_at(s, lateral)
        dx, dy = tx - state.x, ty - state.y
        c, sn = math.cos(state.yaw), math.sin(state.yaw)
        bx, by = c * dx + sn * dy, -sn * dx + c * dy
        dist = max(math.hypot(bx, by), 1e-6)
        v = self.speed_m_s
        yaw_rate = 2.0 * v * (by / dist) / dist
        limit = cfg.max_yaw_rate_rad_s
        return v, 0.0, min(max(yaw_rate, -limit), limit)
