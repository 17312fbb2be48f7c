from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers.benchrows import check_planner_rows
from trailnav.bench.planner import bench_planner
from trailnav.camera import Camera
from trailnav.config import ControllerConfig, FilterConfig, NavigationConfig
from trailnav.errors import GeometryError
from trailnav.navigation.planner import Planner
from trailnav.types import BodyMotion, CommandStatus

from .conftest import draw_ground_trail

KINDS = ["none", "paper", "improved"]
CTRL = ControllerConfig()


def nav(kind: str) -> NavigationConfig:
    return NavigationConfig(filter=FilterConfig(kind=kind))  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", KINDS)
def test_smoke_trail_left_steers_left(camera: Camera, kind: str) -> None:
    p = Planner(nav(kind), camera=camera)
    m = draw_ground_trail(camera, 320, 240, 0.25, math.radians(5), trail_width_m=0.8)
    for i in range(6):
        out = p.step(m, 0.25 * i, motion=BodyMotion())
    assert out.command.status is CommandStatus.TRACKING
    assert out.command.vy > 0 and out.command.yaw_rate > 0 and out.command.vx > 0
    assert out.observation is not None and out.observation.found
    assert out.estimate.valid


def test_bad_class_map_fails_safe(camera: Camera) -> None:
    p = Planner(nav("improved"), camera=camera)
    good = draw_ground_trail(camera, 320, 240, 0.0, 0.0)
    assert p.step(good, 0.0).command.vx > 0
    for i, bad in enumerate((good.astype(np.float32), good[..., None], good + 3)):
        out = p.step(bad, 0.25 * (i + 1))
        assert out.command.status is CommandStatus.FAULT and "class map" in out.command.reason
        assert (out.command.vx, out.command.vy, out.command.yaw_rate) == (0.0, 0.0, 0.0)
        assert out.observation is None and not out.estimate.valid
    # After a second without an observation the robot walks on slowly (the improved filter's
    # observation-rate governor), and at full speed again once frames come at 4 Hz.
    back = p.step(good, 1.0).command
    assert back.status is CommandStatus.DEGRADED and "rarely" in back.reason and back.vx > 0
    later = [p.step(good, 1.0 + 0.25 * i).command for i in range(1, 9)]
    assert later[-1].status is CommandStatus.TRACKING
    assert p.step(good, math.nan).command.status is CommandStatus.FAULT
    with pytest.raises(GeometryError):
        p.observe_strict(good.astype(np.float32))


def test_motion_defaults_to_last_command(camera: Camera) -> None:
    m = draw_ground_trail(camera, 320, 240, 0.2, 0.0, trail_width_m=0.8)
    grass = np.ones_like(m)
    a, ref, still = (Planner(nav("improved"), camera=camera) for _ in range(3))
    cmd = a.step(m, 0.0).command
    ref.step(m, 0.0)
    still.step(m, 0.0)
    assert cmd.vy > 0
    # No trail in the next frame: the estimate is the prediction by the held command.
    out = a.step(grass, 0.25)
    held = ref.step(grass, 0.25, motion=BodyMotion(cmd.vx, cmd.vy, cmd.yaw_rate))
    zero = still.step(grass, 0.25, motion=BodyMotion())
    assert out.estimate.lateral_offset_m == held.estimate.lateral_offset_m
    assert out.estimate.lateral_offset_m < zero.estimate.lateral_offset_m


def test_lost_trail_slows_then_stops(camera: Camera) -> None:
    cfg = replace(nav("improved"), controller=replace(CTRL, lost_stop_after_s=1.0))
    p = Planner(cfg, camera=camera)
    m = draw_ground_trail(camera, 320, 240, 0.0, 0.0)
    for i in range(4):
        p.step(m, 0.25 * i)
    grass = np.ones_like(m)
    statuses = [p.step(grass, 1.0 + 0.25 * i).command.status for i in range(16)]
    assert CommandStatus.SEARCHING in statuses
    assert statuses[-1] is CommandStatus.STOPPED
    assert p.step(m, 5.25).command.status is not CommandStatus.STOPPED


def map_strategy() -> st.SearchStrategy[np.ndarray]:
    """Random class maps: noise, blocks and random trapezoid trails, of random sizes."""

    @st.composite
    def build(draw: st.DrawFn) -> np.ndarray:
        h = draw(st.integers(2, 60))
        w = draw(st.integers(2, 80))
        seed = draw(st.integers(0, 2**31 - 1))
        kind = draw(st.sampled_from(["noise", "trail", "blocks"]))
        rng = np.random.default_rng(seed)
        if kind == "noise":
            return rng.choice(np.array([0, 1, 2, 255], np.uint8), size=(h, w))
        m = np.ones((h, w), np.uint8)
        if kind == "blocks":
            for _ in range(rng.integers(1, 6)):
                y0, x0 = rng.integers(0, h), rng.integers(0, w)
                m[y0 : y0 + rng.integers(1, h + 1), x0 : x0 + rng.integers(1, w + 1)] = rng.choice(
                    [0, 1, 2, 255]
                )
            return m
        m[: rng.integers(0, h // 2 + 1)] = 2
        bl, br = sorted(rng.uniform(-0.5 * w, 1.5 * w, 2))
        top = rng.uniform(0, h)
        tl = rng.uniform(bl, br)
        tr = rng.uniform(tl, br)
        pts = np.array([[bl, h - 1], [br, h - 1], [tr, top], [tl, top]])
        cv2.fillPoly(m, [np.round(pts).astype(np.int32)], 0)
        return m

    return build()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(map_strategy(), min_size=1, max_size=4), st.sampled_from(KINDS))
def test_property_random_maps_bounded_and_mirrored(maps: list[np.ndarray], kind: str) -> None:
    cam = Camera.from_config(NavigationConfig().camera)
    a = Planner(nav(kind), camera=cam)
    b = Planner(nav(kind), camera=cam)
    for i, m in enumerate(maps):
        ca = a.step(m, 0.25 * i).command
        cb = b.step(np.ascontiguousarray(np.fliplr(m)), 0.25 * i).command
        assert ca.status is not CommandStatus.FAULT, ca.reason
        for v in (ca.vx, ca.vy, ca.yaw_rate, cb.vx, cb.vy, cb.yaw_rate):
            assert math.isfinite(v)
        assert 0 <= ca.vx <= CTRL.speed_m_s
        assert abs(ca.vy) <= CTRL.max_lateral_m_s and abs(ca.yaw_rate) <= CTRL.max_yaw_rate_rad_s
        assert cb.status is ca.status
        assert cb.vx == pytest.approx(ca.vx, abs=1e-9)
        assert cb.vy == pytest.approx(-ca.vy, abs=1e-9)
        assert cb.yaw_rate == pytest.approx(-ca.yaw_rate, abs=1e-9)


def test_bench_smoke() -> None:
    check_planner_rows(bench_planner(n=3, seed=0))
