"""A planar robot body: commanded (vx, vy, yaw rate) tracked through a first-order lag with noise.

This stands in for the paper's MPC + whole-body controller at 500 Hz: at the 4 Hz of the
perception loop, the trotting body follows a velocity command with a lag of about a gait period,
plus velocity noise (foot slip, gait asymmetry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trailnav.config import check_fields, check_nonnegative, check_positive
from trailnav.types import BodyMotion

__all__ = ["Robot", "RobotConfig", "RobotState"]


@dataclass(frozen=True)
class RobotConfig:
    """Body dynamics of the simulated robot.

    Attributes:
        lag_s: time constant of the first-order lag from command to body velocity.
        noise_v_m_s: standard deviation of the (low-passed) velocity noise, per axis.
        noise_yaw_rate_rad_s: standard deviation of the (low-passed) yaw-rate noise.
        noise_corr_s: correlation time of the noise (slip lasts a few steps, not one sample).
        length_m, width_m: footprint (Pegasus-Mini: 0.40 x 0.25 m).
    """

    lag_s: float = 0.15
    noise_v_m_s: float = 0.02
    noise_yaw_rate_rad_s: float = 0.04
    noise_corr_s: float = 0.25
    length_m: float = 0.40
    width_m: float = 0.25

    def __post_init__(self) -> None:
        check_fields(self, check_positive, "lag_s", "noise_corr_s", "length_m", "width_m")
        check_fields(self, check_nonnegative, "noise_v_m_s", "noise_yaw_rate_rad_s")


@dataclass
class RobotState:
    """Pose in the world (x east, y north, yaw CCW) and velocity in the body frame."""

    x: float
    y: float
    yaw: float
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0


class Robot:
    """Planar body integrating velocity commands; reproducible from its generator."""

    def __init__(self, cfg: RobotConfig, start: RobotState, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.state = start
        self._rng = rng
        self._noise = [0.0, 0.0, 0.0]
        self._std = (cfg.noise_v_m_s, cfg.noise_v_m_s, cfg.noise_yaw_rate_rad_s)
        self._normals: list[list[float]] = []
        self._dt = math.nan
        self._a = self._b = self._c = 0.0

    def _normal3(self) -> list[float]:
        if not self._normals:  # draw in blocks: one generator call per 256 steps
            self._normals = self._rng.standard_normal((256, 3)).tolist()
        return self._normals.pop()

    def step(self, command: tuple[float, float, float], dt: float) -> RobotState:
        """Advance by ``dt`` seconds under the held command (vx, vy, yaw_rate)."""
        c = self.cfg
        s = self.state
        if dt != self._dt:
            self._dt = dt
            self._a = 1.0 - math.exp(-dt / c.lag_s)
            # Ornstein-Uhlenbeck noise: stationary std as configured, correlation noise_corr_s.
            self._b = math.exp(-dt / c.noise_corr_s)
            self._c = math.sqrt(1.0 - self._b * self._b)
        a, b, k = self._a, self._b, self._c
        z = self._normal3()
        nz = self._noise
        for i in range(3):
            nz[i] = b * nz[i] + k * self._std[i] * z[i]
        s.vx += a * (command[0] - s.vx)
        s.vy += a * (command[1] - s.vy)
        s.yaw_rate += a * (command[2] - s.yaw_rate)
        moving = abs(s.vx) + abs(s.vy) + abs(s.yaw_rate) > 1e-3  # a standing robot does not slip
        n = nz if moving else (0.0, 0.0, 0.0)
        vx, vy, wz = s.vx + n[0], s.vy + n[1], s.yaw_rate + n[2]
        # Integrate at the mid-point heading (exact enough at dt = 20 ms).
        yaw_mid = s.yaw + 0.5 * wz * dt
        cy, sy = math.cos(yaw_mid), math.sin(yaw_mid)
        s.x += (cy * vx - sy * vy) * dt
        s.y += (sy * vx + cy * vy) * dt
        s.yaw = math.atan2(math.sin(s.yaw + wz * dt), math.cos(s.yaw + wz * dt))
        return s

    def odometry(self) -> BodyMotion:
        """The body velocity a state estimator would report (true velocity, no noise)."""
        s = self.state
        return BodyMotion(s.vx, s.vy, s.yaw_rate)
