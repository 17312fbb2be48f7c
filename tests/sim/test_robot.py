import math

import numpy as np
import pytest

from trailnav.errors import ConfigError
from trailnav.sim.robot import Robot, RobotConfig, RobotState


def make(noise: bool = False, seed: int = 0) -> Robot:
    cfg = RobotConfig() if noise else RobotConfig(noise_v_m_s=0.0, noise_yaw_rate_rad_s=0.0)
    return Robot(cfg, RobotState(0.0, 0.0, 0.0), np.random.default_rng(seed))


def test_first_order_lag_reaches_commanded_speed():
    r = make()
    r.step((0.6, 0.0, 0.0), RobotConfig().lag_s)
    assert r.state.vx == pytest.approx(0.6 * (1 - math.exp(-1)), rel=1e-6)
    for _ in range(200):
        r.step((0.6, 0.0, 0.0), 0.02)
    assert r.state.vx == pytest.approx(0.6, abs=1e-6)
    assert r.state.y == pytest.approx(0.0, abs=1e-12)


def test_body_frame_lateral_velocity_moves_left_when_facing_east():
    r = make()
    for _ in range(100):
        r.step((0.0, 0.2, 0.0), 0.02)
    assert r.state.y > 0.2 and abs(r.state.x) < 1e-9  # REP 103: +vy is left


def test_constant_turn_draws_a_circle():
    r = make()
    r.state.vx, r.state.yaw_rate = 0.5, 0.5  # already at speed: radius 1 m
    for _ in range(int(2 * math.pi / 0.5 / 0.01)):
        r.step((0.5, 0.0, 0.5), 0.01)
    assert math.hypot(r.state.x, r.state.y) < 0.02  # back where it started


def test_noise_is_reproducible_and_zero_when_standing():
    a, b = make(noise=True, seed=3), make(noise=True, seed=3)
    for _ in range(50):
        a.step((0.5, 0.0, 0.0), 0.02)
        b.step((0.5, 0.0, 0.0), 0.02)
    assert (a.state.x, a.state.y, a.state.yaw) == (b.state.x, b.state.y, b.state.yaw)
    assert a.state.y != 0.0  # the noise does something
    still = make(noise=True)
    for _ in range(50):
        still.step((0.0, 0.0, 0.0), 0.02)
    assert (still.state.x, still.state.y, still.state.yaw) == (0.0, 0.0, 0.0)


def test_exception_bad_lag():
    with pytest.raises(ConfigError, match="^lag_s: "):
        Robot(RobotConfig(lag_s=0.0), RobotState(0, 0, 0), np.random.default_rng(0))
