from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trailnav.config import ControllerConfig
from trailnav.errors import ConfigError
from trailnav.navigation.control import Controller
from trailnav.types import CommandStatus, PathEstimate

CFG = ControllerConfig()


def est(
    d: float = 0.0, psi: float = 0.0, k: float = 0.0, conf: float = 1.0, valid: bool = True
) -> PathEstimate:
    return PathEstimate(valid, d, psi, k, conf, 0.0)


def run(c: Controller, e: PathEstimate, t0: float, n: int, dt: float = 0.25) -> list:
    return [c.update(e, t0 + dt * i) for i in range(n)]


def test_smoke_straight_reaches_speed_signs() -> None:
    c = Controller(CFG)
    cmds = run(c, est(0.1, 0.05), 0.0, 12)
    last = cmds[-1]
    assert last.status is CommandStatus.TRACKING
    assert last.vx == pytest.approx(CFG.speed_m_s)
    assert last.vy == pytest.approx(CFG.k_lateral_1_s * 0.1)  # trail left -> move left
    expected = CFG.k_heading_1_s * 0.05 + CFG.k_offset_yaw_1_ms * CFG.speed_m_s * 0.1
    assert last.yaw_rate == pytest.approx(expected)


def test_on_the_centreline_of_a_bend_steers_by_the_arc_at_the_body() -> None:
    # On the centreline, aligned with it, in a 0.2 1/m left bend. The chord 1.0-2.5 m ahead
    # lies left and points left; steering by it alone would turn into the bend early (cut the
    # corner). With the path known at the body the command is the bend's own yaw rate plus the
    # look-ahead's share, and no lateral step.
    kappa, (a, b) = 0.2, (1.0, 2.5)
    chord = PathEstimate(True, -kappa * a * b / 2, math.atan(kappa * (a + b) / 2), kappa, 1.0, 0.0)
    with_body = replace(chord, at_body=(0.0, 0.0))
    cfg = replace(CFG, speed_m_s=0.3)  # below the curve's speed limit
    body_cmd = run(Controller(cfg), with_body, 0.0, 12)[-1]
    chord_cmd = run(Controller(cfg), chord, 0.0, 12)[-1]
    assert body_cmd.vy == pytest.approx(0.0)
    v = cfg.speed_m_s
    expected = cfg.k_heading_1_s * kappa * cfg.heading_lookahead_m + v * kappa
    assert body_cmd.yaw_rate == pytest.approx(expected)
    assert chord_cmd.vy < -0.1  # the chord's offset pulls the robot to the inside
    assert chord_cmd.yaw_rate > body_cmd.yaw_rate + 0.1


def test_at_body_mirrored_and_non_finite() -> None:
    e = replace(est(0.1, 0.2, 0.15), at_body=(0.05, 0.1))
    m = replace(est(-0.1, -0.2, -0.15), at_body=(-0.05, -0.1))
    a, b = run(Controller(CFG), e, 0.0, 6)[-1], run(Controller(CFG), m, 0.0, 6)[-1]
    assert (b.vy, b.yaw_rate) == pytest.approx((-a.vy, -a.yaw_rate))
    bad = Controller(CFG).update(replace(e, at_body=(math.nan, 0.0)), 0.0)
    assert bad.status is CommandStatus.FAULT and "at the body" in bad.reason
    assert (bad.vx, bad.vy, bad.yaw_rate) == (0.0, 0.0, 0.0)


def test_limits_and_rate_limits_hold() -> None:
    c = Controller(CFG)
    seq = [est(3.0, 1.2), est(-3.0, -1.2), est(0.0, 0.0), est(2.0, -1.0)] * 4
    prev = None
    t = 0.0
    for e in seq:
        t += 0.1
        cmd = c.update(e, t)
        assert 0 <= cmd.vx <= CFG.speed_m_s
        assert abs(cmd.vy) <= CFG.max_lateral_m_s + 1e-12
        assert abs(cmd.yaw_rate) <= CFG.max_yaw_rate_rad_s + 1e-12
        if prev is not None:
            assert abs(cmd.vx - prev.vx) <= CFG.max_forward_accel_m_s2 * 0.1 + 1e-12
            assert abs(cmd.vy - prev.vy) <= CFG.max_lateral_accel_cmd_m_s2 * 0.1 + 1e-12
            assert abs(cmd.yaw_rate - prev.yaw_rate) <= CFG.max_yaw_accel_rad_s2 * 0.1 + 1e-12
        prev = cmd
    # The first command is rate-limited from standstill over the nominal period.
    first = Controller(CFG).update(est(), 0.0)
    assert first.vx == pytest.approx(CFG.max_forward_accel_m_s2 * CFG.nominal_period_s)


def test_sharp_curve_and_low_confidence_slow_down() -> None:
    c = Controller(CFG)
    k = 4.0
    v = run(c, est(k=k), 0.0, 20)[-1].vx
    assert v == pytest.approx(
        max(math.sqrt(CFG.max_lateral_accel_m_s2 / k), CFG.min_speed_fraction * CFG.speed_m_s)
    )
    assert v < CFG.speed_m_s
    c = Controller(CFG)
    low = run(c, est(conf=0.1), 0.0, 20)[-1]
    assert low.status is CommandStatus.DEGRADED and low.reason
    assert low.vx < CFG.speed_m_s


def test_trail_lost_searching_then_stopped_then_resume() -> None:
    c = Controller(replace(CFG, lost_stop_after_s=1.0))
    run(c, est(0.0, 0.3), 0.0, 8)  # tracking, turning left
    yaw0 = c.update(est(0.0, 0.3), 2.0).yaw_rate
    s1 = c.update(est(valid=False), 2.25)
    s2 = c.update(est(valid=False), 2.5)
    assert s1.status is CommandStatus.SEARCHING and s2.status is CommandStatus.SEARCHING
    assert 0 < s2.yaw_rate < s1.yaw_rate <= yaw0  # decaying
    s_late = run(c, est(valid=False), 2.75, 2)[-1]
    assert s_late.vx == pytest.approx(CFG.lost_slow_fraction * CFG.speed_m_s)
    assert abs(s_late.vy) < 1e-12
    stopped = c.update(est(valid=False), 3.3)
    assert stopped.status is CommandStatus.STOPPED
    assert (stopped.vx, stopped.vy, stopped.yaw_rate) == (0.0, 0.0, 0.0)
    resumed = c.update(est(0.0, 0.0), 3.55)
    assert resumed.status is CommandStatus.TRACKING and resumed.vx > 0


def test_exception_nan_gives_fault() -> None:
    c = Controller(CFG)
    run(c, est(0.1), 0.0, 4)
    for e in (est(math.nan), est(0.0, math.inf), est(k=math.nan), est(conf=math.nan)):
        cmd = c.update(e, 2.0)
        assert cmd.status is CommandStatus.FAULT and cmd.reason
        assert (cmd.vx, cmd.vy, cmd.yaw_rate) == (0.0, 0.0, 0.0)
    cmd = c.update(est(), math.nan)
    assert cmd.status is CommandStatus.FAULT and math.isfinite(cmd.stamp)
    assert c.update(est(), 2.0).vx == 0.0  # dt = 0 since the last finite stamp
    # After a fault the command ramps up from standstill again.
    assert c.update(est(), 2.25).vx == pytest.approx(CFG.max_forward_accel_m_s2 * 0.25)


def test_exception_bad_config() -> None:
    for speed in (0.0, -0.5, math.nan):
        with pytest.raises(ConfigError, match="speed_m_s"):
            Controller(replace(CFG, speed_m_s=speed))
    with pytest.raises(ConfigError, match="max_yaw_rate_rad_s"):
        Controller(replace(CFG, max_yaw_rate_rad_s=0.0))


finite = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(finite, finite, finite, st.floats(0, 1), st.booleans(), st.floats(0.001, 2.0)),
        min_size=1,
        max_size=8,
    )
)
def test_property_bounded_and_mirrored(
    seq: list[tuple[float, float, float, float, bool, float]],
) -> None:
    a, b = Controller(CFG), Controller(CFG)
    t = 0.0
    for d, psi, k, conf, valid, dt in seq:
        t += dt
        ca = a.update(est(d, psi, k, conf, valid), t)
        cb = b.update(est(-d, -psi, -k, conf, valid), t)
        for v in (ca.vx, ca.vy, ca.yaw_rate):
            assert math.isfinite(v)
        assert 0 <= ca.vx <= CFG.speed_m_s
        assert abs(ca.vy) <= CFG.max_lateral_m_s and abs(ca.yaw_rate) <= CFG.max_yaw_rate_rad_s
        assert cb.vx == ca.vx and cb.vy == -ca.vy and cb.yaw_rate == -ca.yaw_rate


def test_lateral_velocity_stays_below_half_the_forward_speed_at_low_speed() -> None:
    """At 0.2 m/s a 0.4 m offset asks 0.32 m/s sideways: capped at 0.1 m/s (0.5 x speed)."""
    est = PathEstimate(True, 0.4, 0.0, 0.0, 1.0, 0.0)
    slow = Controller(ControllerConfig(speed_m_s=0.2))
    cmds = [slow.update(replace(est, stamp_s=0.25 * i), 0.25 * i) for i in range(8)]
    assert cmds[-1].vy == pytest.approx(0.1)
    off = Controller(ControllerConfig(speed_m_s=0.2, max_lateral_per_forward=0.0))
    cmds = [off.update(replace(est, stamp_s=0.25 * i), 0.25 * i) for i in range(8)]
    assert cmds[-1].vy == pytest.approx(0.32)
    fast = Controller(ControllerConfig(speed_m_s=1.0))  # binds only below 0.7 m/s
    cmds = [fast.update(replace(est, stamp_s=0.25 * i), 0.25 * i) for i in range(8)]
    assert cmds[-1].vy == pytest.approx(0.32)
    with pytest.raises(ConfigError, match="max_lateral_per_forward"):
        Controller(ControllerConfig(max_lateral_per_forward=-1.0))


def test_the_lateral_cap_follows_the_speed_walked_at_not_the_ramp_from_standstill() -> None:
    """From a start or a reset vx ramps up under its rate limit; vy is bounded by half the
    speed the command walks at, so a robot started off the centreline side-steps at once."""
    c = Controller(CFG)
    e = PathEstimate(True, -0.4, 0.0, 0.0, 1.0, 0.0)
    for restart in (False, True):
        if restart:
            c.fault(10.0, "a bad frame")
        t0 = 10.0 if restart else 0.0
        cmds = [c.update(e, t0 + 0.25 * (i + 1)) for i in range(8)]
        for cmd in cmds:
            assert cmd.status is CommandStatus.TRACKING
            assert abs(cmd.vy) <= CFG.max_lateral_per_forward * CFG.speed_m_s + 1e-12, cmd
        assert cmds[0].vx == pytest.approx(0.25) and cmds[0].vy == pytest.approx(-0.3)
        assert cmds[-1].vx == pytest.approx(0.6) and cmds[-1].vy == pytest.approx(-0.3)


def test_implausible_or_barely_seen_estimates_turn_gently() -> None:
    """The yaw rate is bounded by plausibility and by very low confidence; 0.3 only slows.

    What does not look like a trail (plausibility below one half) walks at most half the speed,
    even when the filter is confident."""
    cfg = CFG
    # (plausibility, confidence) -> the bound's fraction of max_yaw_rate_rad_s
    cases = {(0.0, 0.0): 0.3, (0.5, 0.45): 0.5, (0.9, 0.81): 0.9, (1.0, 0.06): 0.4}
    cases |= {(0.45, 0.45): 0.45}
    cases |= {(1.0, 0.1): 0.1 / 0.15, (1.0, 0.15): 1.0, (1.0, 0.9): 1.0}
    for (plaus, conf), cap in cases.items():
        ctl = Controller(cfg)
        e = replace(est(0.5, 1.0, 0.5, conf), plausibility=plaus)
        for k in range(8):  # past the rate limits
            cmd = ctl.update(e, 0.25 * k)
        assert cmd.yaw_rate == pytest.approx(cap * cfg.max_yaw_rate_rad_s), (plaus, conf)
        implausible = plaus < cfg.implausible_plausibility
        doubtful = conf < cfg.min_confidence or implausible
        assert cmd.status is (CommandStatus.DEGRADED if doubtful else CommandStatus.TRACKING)
        slow = min(1.0, max(cfg.min_speed_fraction, conf / cfg.min_confidence))
        if implausible:  # not like a trail: at most a careful walk
            slow = min(slow, cfg.implausible_speed_fraction)
        assert cmd.vx == pytest.approx(cfg.speed_m_s * slow)


def test_exception_bad_yaw_bound_settings() -> None:
    with pytest.raises(ConfigError, match="yaw_floor_fraction"):
        Controller(ControllerConfig(yaw_floor_fraction=1.5))
    with pytest.raises(ConfigError, match="full_yaw_confidence"):
        Controller(ControllerConfig(full_yaw_confidence=-1.0))
    cmd = Controller(CFG).update(replace(est(0.1), plausibility=math.nan), 0.0)
    assert cmd.status is CommandStatus.FAULT and cmd.vx == cmd.yaw_rate == 0.0


def test_governor_speed_limit_slows_to_it_but_not_below_the_floor() -> None:
    fast = ControllerConfig(speed_m_s=1.0)
    free = run(Controller(fast), est(), 0.0, 20)[-1]
    assert free.status is CommandStatus.TRACKING and free.vx == pytest.approx(1.0)
    capped = run(Controller(fast), replace(est(), max_speed_m_s=0.55), 0.0, 20)[-1]
    assert capped.status is CommandStatus.DEGRADED and "rarely" in capped.reason
    assert capped.vx == pytest.approx(0.55)
    floor = run(Controller(fast), replace(est(), max_speed_m_s=0.01), 0.0, 20)[-1]
    assert floor.vx == pytest.approx(fast.min_speed_fraction * 1.0)
    # A cap is a cap: low confidence slows below it as before, not twice.
    low = run(Controller(fast), replace(est(conf=0.15), max_speed_m_s=0.55), 0.0, 20)[-1]
    assert low.vx == pytest.approx(0.5)


def test_an_implausible_trail_is_never_tracking_even_when_already_slow() -> None:
    """A tight bend already slows the command below the implausible cap: still DEGRADED."""
    e = replace(est(0.0, 0.0, 8.0, 0.9), plausibility=0.3)  # sqrt(0.6 / 8) = 0.27 m/s
    cmd = run(Controller(CFG), e, 0.0, 12)[-1]
    assert cmd.vx <= CFG.implausible_speed_fraction * CFG.speed_m_s + 1e-12
    assert cmd.status is CommandStatus.DEGRADED and "plausibility" in cmd.reason
