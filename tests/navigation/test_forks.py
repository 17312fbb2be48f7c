"""Forks: the geometry sees the branches of a Y-fork drawn on the ground, the intent picks one,
the planner's command says so, and a route advances fork by fork."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import partial

import cv2
import numpy as np
import pytest
from tests.helpers.forks import fork_map as _fork_map

from trailnav.camera import Camera
from trailnav.config import ForkConfig, GeometryConfig, NavigationConfig
from trailnav.errors import ConfigError
from trailnav.navigation.geometry import TrailGeometry
from trailnav.navigation.planner import Planner
from trailnav.types import (
    TRAVERSABLE,
    UNTRAVERSABLE,
    BodyMotion,
    Branch,
    CommandStatus,
    TrailObservation,
)

from .conftest import draw_ground_trail

W, H = 640, 480
fork_map = partial(_fork_map, width=W, height=H)


def geometry(camera: Camera, fork: ForkConfig | None = None) -> TrailGeometry:
    return TrailGeometry(GeometryConfig(), camera, fork or ForkConfig())


def test_a_y_fork_is_seen_as_two_branches_leading_left_and_right(camera: Camera) -> None:
    obs = geometry(camera).observe(fork_map(camera))
    assert len(obs.branches) == 2
    left, right = obs.branches
    # each branch leads where it was drawn (25 deg left, 20 deg right), within 6 deg
    assert left.direction_rad == pytest.approx(math.radians(25.0), abs=math.radians(6.0))
    assert right.direction_rad == pytest.approx(math.radians(-20.0), abs=math.radians(6.0))
    assert 1.5 < left.fork_m < 4.0 and left.fork_m == right.fork_m
    assert 0.7 < left.width_m < 1.3 and 0.7 < right.width_m < 1.3
    # no intent: the straightest branch is reported as the trail
    assert obs.branch_index == 1
    assert obs.heading_error_rad == right.heading_error_rad


def test_the_chosen_branch_is_the_trail_the_observation_measures(camera: Camera) -> None:
    g = geometry(camera)
    m = fork_map(camera)
    to_left = g.observe(m, choose=lambda b: 0)
    to_right = g.observe(m, choose=lambda b: len(b) - 1)
    assert (to_left.branch_index, to_right.branch_index) == (0, 1)
    assert to_left.heading_error_rad > 0.05 > -0.02 > to_right.heading_error_rad
    assert to_left.lateral_offset_m < to_right.lateral_offset_m  # the chord leans left: y < 0
    assert to_left.mid_u[-1] < W / 2 < to_right.mid_u[-1]  # the far midpoints part ways


def test_a_trail_without_a_fork_is_measured_as_without_the_fork_stage(camera: Camera) -> None:
    m = draw_ground_trail(camera, W, H, 0.2, 0.1, curvature_1_m=0.1)
    with_forks = geometry(camera).observe(m)
    without = TrailGeometry(GeometryConfig(), camera).observe(m)
    assert with_forks.branches == () and with_forks.branch_index == -1
    for name, value in vars(without).items():  # every field equal
        np.testing.assert_array_equal(getattr(with_forks, name), value, err_msg=name)


def test_an_island_in_the_trail_is_not_a_fork_nor_are_branches_too_close(camera: Camera) -> None:
    cam = camera.scaled_to(W, H)
    island = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=1.2)
    # a grass tuft 0.3 m wide, 1 m long, 2 m ahead in the middle of the trail: it joins again
    uv, ok = cam.ground_to_pixel(np.array([2.0, 3.0]), np.array([0.15, -0.15]))
    assert ok.all()
    (u0, v0), (u1, v1) = uv.astype(int)
    island[v1:v0, u0:u1] = UNTRAVERSABLE
    obs = geometry(camera).observe(island)
    assert obs.branches == () and obs.found
    # branches ending 5 m ahead are at most 1.9 m apart on the ground there
    short = fork_map(camera, end_m=5.0)
    assert len(geometry(camera, ForkConfig(min_gap_m=1.5)).observe(short).branches) == 2
    assert geometry(camera, ForkConfig(min_gap_m=2.5)).observe(short).branches == ()
    assert geometry(camera, ForkConfig(min_branch_rows=50)).observe(fork_map(camera)).branches == ()


def planner(camera: Camera, branch: str = "") -> Planner:
    return Planner(replace(NavigationConfig(), fork=ForkConfig(branch=branch)), camera)


def walk(p: Planner, maps: list[np.ndarray], t0: float = 0.0, speed: float = 0.5):  # type: ignore[no-untyped-def]
    out = None
    for i, m in enumerate(maps):
        out = p.step(m, t0 + 0.1 * i, BodyMotion(speed, 0.0, 0.0))
    return out


def test_the_command_says_which_branch_was_taken_and_why(camera: Camera) -> None:
    fork = fork_map(camera)
    out = walk(planner(camera, "left"), [fork] * 10)
    assert out.fork.branches == 2 and out.fork.taken == "left" and out.fork.choice == "left"
    assert out.observation.branch_index == 0
    assert "fork: 2 branches, took left (asked left)" in out.command.reason
    right = walk(planner(camera, "right"), [fork] * 10)
    assert right.fork.taken == "right"
    # the path followed leans into the branch taken, and the robot turns into it
    assert out.estimate.heading_error_rad > 0.05 > -0.02 > right.estimate.heading_error_rad
    assert out.command.yaw_rate > 0.1 and right.command.yaw_rate < -0.1


def test_without_an_intent_the_straightest_branch_slowly_and_degraded(camera: Camera) -> None:
    p = planner(camera)
    speed = p.cfg.controller.speed_m_s
    outs = [p.step(fork_map(camera), 0.1 * i, BodyMotion(0.3, 0.0, 0.0)) for i in range(60)]
    last = outs[-1]
    assert last.fork.taken == "right" and last.fork.choice == ""
    assert last.command.status is CommandStatus.DEGRADED
    assert "fork" in last.command.reason and "no intent" in last.command.reason
    assert max(o.command.vx for o in outs) <= 0.5 * speed + 1e-9
    plain = walk(planner(camera), [draw_ground_trail(camera, W, H, 0.0, 0.0)] * 60)
    assert plain.command.status is CommandStatus.TRACKING and plain.command.vx > 0.5 * speed


def test_a_route_takes_its_choices_fork_by_fork(camera: Camera) -> None:
    p = planner(camera, "route:left,right")
    fork, plain = fork_map(camera), draw_ground_trail(camera, W, H, 0.0, 0.0)
    first = walk(p, [fork] * 5)
    assert first.fork.taken == "left" and p.forks.fork_index == 0
    # 2 s at 0.5 m/s without the fork in view: 1 m walked, not yet passed (1.5 m)
    walk(p, [plain] * 20, t0=0.5)
    assert p.forks.fork_index == 0
    walk(p, [plain] * 20, t0=2.5)
    assert p.forks.fork_index == 1
    second = walk(p, [fork] * 5, t0=4.5)
    assert second.fork.taken == "right" and second.fork.choice == "right"
    walk(p, [plain] * 40, t0=5.0)
    beyond = walk(p, [fork] * 5, t0=9.0)  # after the route's last choice: no intent
    assert beyond.fork.choice == "" and beyond.command.status is CommandStatus.DEGRADED


def test_a_goal_heading_picks_the_branch_leading_nearest_it(camera: Camera) -> None:
    fork = fork_map(camera)
    assert walk(planner(camera, "heading:30"), [fork] * 3).fork.taken == "left"
    assert walk(planner(camera, "heading:-40"), [fork] * 3).fork.taken == "right"
    # the robot turned 90 deg left since the start: heading 90 is now straight ahead, and
    # heading 0 is to its right
    p = planner(camera, "heading:0")
    p.step(draw_ground_trail(camera, W, H, 0.0, 0.0), 0.0, BodyMotion(0.0, 0.0, 0.0))
    p.step(draw_ground_trail(camera, W, H, 0.0, 0.0), 1.0, BodyMotion(0.0, 0.0, math.pi / 2))
    assert walk(p, [fork] * 3, t0=1.1).fork.taken == "right"


def test_a_bad_intent_is_refused_naming_where_and_the_old_one_kept(camera: Camera) -> None:
    p = planner(camera, "left")
    with pytest.raises(ConfigError, match=r"/trailnav/branch: 'lft' .* is not a branch"):
        p.set_branch("lft", "/trailnav/branch")
    assert p.forks.intent.text == "left"
    with pytest.raises(ConfigError, match="heading:DEG"):
        ForkConfig(branch="heading:north")
    with pytest.raises(ConfigError, match="route:"):
        NavigationConfig(fork=ForkConfig(branch="route:"))


def test_a_wide_junction_met_on_a_trail_is_a_fork_not_a_field(camera: Camera) -> None:
    """Two 1.6 m wide branches leaving 0.8 m ahead fill 78 % of the ground: met on the
    trail, the fill counts the branch taken and its share of the trunk; seen cold (no trail
    before it, as a meadow called traversable and split by a bush) it is doubted as before."""
    junction = partial(fork_map, camera, left_deg=30.0, right_deg=30.0, trail_width_m=1.6)
    near = junction(fork_m=0.8)
    approach = [junction(fork_m=f) for f in (2.0, 1.6, 1.2)]
    trail = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=1.6)
    cold = walk(planner(camera, "left"), [*approach, near])
    assert len(cold.observation.branches) == 2
    assert cold.observation.plausibility < 0.6
    assert "traversable 78 % of the ground" in cold.observation.implausible
    p = planner(camera, "left")
    walk(p, [trail] * 5)
    warm = walk(p, [*approach, near], t0=0.5)
    assert warm.observation.branch_index == 0 and warm.observation.plausibility == 1.0
    # the trail seen last 3.5 m walked ago (trail_memory_m: 3 m): doubted again
    p = planner(camera, "left")
    walk(p, [trail] * 5)
    walk(p, [np.full((H, W), UNTRAVERSABLE, np.uint8)] * 70, t0=0.5)  # 7 s at 0.5 m/s
    late = walk(p, [*approach, near], t0=7.5)
    assert late.observation.plausibility < 0.6


def test_a_fork_in_a_single_frame_neither_slows_the_robot_nor_uses_a_choice(
    camera: Camera,
) -> None:
    p = planner(camera, "route:left,right")
    fork, plain = fork_map(camera), draw_ground_trail(camera, W, H, 0.0, 0.0)
    walk(p, [plain] * 5)
    one = p.step(fork, 0.5, BodyMotion(0.5, 0.0, 0.0))
    # the branches are seen, but the trail is followed as without a fork: no branch taken
    assert len(one.observation.branches) == 2 and one.observation.branch_index == -1
    without = TrailGeometry(GeometryConfig(), camera).observe(fork)
    assert one.observation.heading_error_rad == pytest.approx(without.heading_error_rad, abs=0.02)
    assert one.fork.branches == 0 and "fork" not in one.command.reason
    walk(p, [plain] * 40, t0=0.6)  # 2 m on
    assert p.forks.fork_index == 0  # the route's first choice is still to come
    two = walk(p, [fork] * 2, t0=4.6)
    assert two.fork.branches == 2 and two.fork.taken == "left"
    assert two.observation.branch_index == 0  # the second frame in a row takes it


def side_split(camera: Camera) -> np.ndarray:
    """A trail whose ground beside it, on the right, splits off and runs out of the view."""
    m = draw_ground_trail(camera, W, H, 0.0, 0.0)
    rows = [v for v in range(H) if (m[v] == TRAVERSABLE).sum() > 0 and m[v, -200] != TRAVERSABLE]
    v0, v1 = rows[-1], rows[-1] - 60
    for v in range(v1, v0 + 1):
        right = int(np.flatnonzero(m[v] == TRAVERSABLE)[-1])
        gap = 80 * (v0 - v) // (v0 - v1)  # widening from the trail's edge up to 80 px
        m[v, right + 1 + gap :] = TRAVERSABLE
    return m


def test_ground_splitting_off_out_of_view_is_never_the_straightest_branch(
    camera: Camera,
) -> None:
    """A segmentation that splits the grass beside the trail off as traversable, running off
    the side of the view, shows a second "branch" with no width seen and a guessed midline:
    ``straight`` and no intent take the trail, however straight the guess; the robot walks on
    along the trail."""
    m = side_split(camera)
    obs = geometry(camera).observe(m)
    assert len(obs.branches) == 2 and obs.branches[1].width_m == 0.0
    p = planner(camera)
    outs = [p.step(m, 0.1 * i, BodyMotion(0.5, 0.0, 0.0)) for i in range(20)]
    assert outs[0].observation.branch_index == -1  # one frame: no branch taken yet
    assert all(o.observation.branch_index == 0 for o in outs[1:])
    assert abs(outs[-1].estimate.lateral_offset_m) < 0.05
    trail = Branch(0.0, 0.6, 0.0, 0.5, 0.8, direction_rad=0.6, fork_m=2.0)
    guess = replace(trail, width_m=0.0, direction_rad=-0.1)
    for intent in ("", "straight"):
        stage = planner(camera, intent).forks
        stage.choose((trail, guess))  # the first frame of the fork: none taken
        stage.update(replace(obs, branches=(trail, guess)), 0.0, BodyMotion())
        assert stage.choose((trail, guess)) == 0
        assert stage.choose((trail, replace(guess, width_m=0.4))) == 1  # a branch: straighter


def _side_opening(camera: Camera) -> np.ndarray:
    """A straight trail 0.8 m wide and, 2.0-2.8 m ahead, an arm leaving it to the right."""
    cam = camera.scaled_to(W, H)
    m = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8)
    xs, ys = np.array([2.0, 2.0, 2.8, 2.8]), np.array([0.4, -4.0, -4.0, 0.4])
    uv, ok = cam.ground_to_pixel(xs, ys)
    assert ok.all()
    cv2.fillPoly(m, [np.round(uv).astype(np.int32)], TRAVERSABLE)
    return m


def test_keeping_to_the_asked_side_where_an_arm_leaves_sideways(camera: Camera) -> None:
    g = geometry(camera)
    g.observe(draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8))  # remembers 0.8 m
    m = _side_opening(camera)
    plain = g.observe(m)
    kept = g.observe(m, keep_side="left")
    assert plain.branches == () and kept.branches == ()  # no row splits: not a fork

    def opening(obs: TrailObservation) -> np.ndarray:
        x, y = obs.mid_body_m[:, 0], obs.mid_body_m[:, 1]
        return y[obs.ground_valid & (x > 2.1) & (x < 2.7)]

    # measured plainly, the arm's opening pulls the midpoints there to the right
    assert opening(plain).size and opening(plain).min() < -0.5
    # kept to the left edge, they stay on the trail's centreline, half its width from it
    assert opening(kept).size and np.abs(opening(kept)).max() < 0.1
    assert kept.heading_error_rad == pytest.approx(0.0, abs=math.radians(3.0))
    assert g.observe(m, keep_side="right").mid_body_m[:, 1].min() < -0.5


def test_the_stage_keeps_to_the_asked_side_only_after_a_trail(camera: Camera) -> None:
    for branch, side in (
        ("left", "left"),
        ("right", "right"),
        ("straight", "straight"),
        ("heading:10", None),
        ("route:left,right", None),  # a route's choices are taken where its forks are seen
        ("", None),
    ):
        p = Planner(replace(NavigationConfig(), fork=ForkConfig(branch=branch)), camera)
        assert p.forks.keep_side is None  # nothing seen yet: no trail to keep to
        p.step(draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8), 0.0)
        assert p.forks.keep_side == side, branch


def test_open_ground_is_not_walked_on_kept_to_the_asked_side(camera: Camera) -> None:
    """A field called traversable shows no trunk edge to keep to: asked left or right it is
    measured as it is, doubted, and the robot stops. Asked straight it is kept about the
    trunk's line, but a frame that looks like a trail only so (the ground measured plainly
    mostly traversable) is no trail seen: past ``trail_memory_m`` (3 m) it is measured as it
    is, and the robot stops too."""
    field = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8)
    field[field == UNTRAVERSABLE] = TRAVERSABLE  # every bit of the ground
    for branch in ("left", "right", "straight"):
        p = planner(camera, branch)
        walk(p, [draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8)] * 5)
        outs = [p.step(field, 0.5 + 0.1 * i, BodyMotion(0.5, 0.0, 0.0)) for i in range(120)]
        kept = [o.observation.kept_side for o in outs]
        assert set(kept) == ({"straight", ""} if branch == "straight" else {""}), branch
        assert all(o.observation.kept_open for o in outs if o.observation.kept_side)
        assert kept[-1] == "" and outs[-1].command.status is CommandStatus.STOPPED, branch


def test_an_opening_on_the_asked_side_is_measured_as_it_is(camera: Camera) -> None:
    """Asked right where the arm leaves to the right, the right edge leaves the trunk's: the
    rows are not cut (the opening leads the way asked), and the path leans right."""
    g = geometry(camera)
    g.observe(draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8))
    m = _side_opening(camera)
    right = g.observe(m, keep_side="right")
    plain = g.observe(m)
    assert right.kept_side == "" and right.heading_error_rad == plain.heading_error_rad


def _turning(p: Planner, maps: list[np.ndarray], t0: float) -> list:  # type: ignore[type-arg]
    """Step ``p`` through ``maps`` 0.1 s apart, the body turning as it was last told to."""
    outs, yaw = [], 0.0
    for i, m in enumerate(maps):
        out = p.step(m, t0 + 0.1 * i, BodyMotion(0.0, 0.0, yaw))
        yaw = out.command.yaw_rate
        outs.append(out)
    return outs


def test_at_a_junction_kept_to_a_side_the_robot_turns_in_place_towards_it(
    camera: Camera,
) -> None:
    """Kept to the asked side where an arm leaves sideways, then the junction's open ground
    fills the view: the robot turns in place towards that side until a trail is in view
    again, and follows it; a route or no intent never turns so."""
    trail = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8)
    field = trail.copy()
    field[field == UNTRAVERSABLE] = TRAVERSABLE
    for branch, toward in (("left", 1.0), ("right", -1.0)):
        p = planner(camera, branch)
        walk(p, [trail] * 5)
        arm = _side_opening(camera)  # the arm leaves to the right: kept to the left edge
        kept = walk(p, [arm if branch == "left" else np.fliplr(arm)] * 3, t0=0.5)
        assert kept.observation.kept_side == branch
        # lost for junction_lost_s (0.45 s) before it is the junction: the sixth frame, 0.1 s
        # apart, is the first to turn
        outs = _turning(p, [field] * 11, t0=0.8)
        assert all(abs(o.command.yaw_rate) < 0.05 for o in outs[:5]), branch
        turn = outs[5:]
        assert all(o.command.vx == 0.0 and o.command.vy == 0.0 for o in turn), branch
        assert all(toward * o.command.yaw_rate >= p.cfg.fork.junction_turn_rate for o in turn)
        assert turn[-1].command.status is CommandStatus.DEGRADED
        assert f"junction: turning {branch} in place" in turn[-1].command.reason
        # a trail in view again (the arm, now ahead): followed forward, the turn over
        after = _turning(p, [trail] * 10, t0=2.0)[-1]
        assert after.command.vx > 0.0 and "junction" not in after.command.reason, branch
    for branch in ("", "route:left,right"):
        p = planner(camera, branch)
        walk(p, [trail] * 5)
        walk(p, [_side_opening(camera)] * 3, t0=0.5)
        assert all(abs(o.command.yaw_rate) < 0.05 for o in _turning(p, [field] * 11, 0.8))


def test_after_the_turn_at_a_junction_the_command_ramps_from_the_turn(camera: Camera) -> None:
    """The trail followed again after the turn in place starts from the turn's yaw rate, within
    the controller's yaw acceleration limit, not from the command the turn replaced."""
    trail = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8)
    field = trail.copy()
    field[field == UNTRAVERSABLE] = TRAVERSABLE
    p = planner(camera, "left")
    walk(p, [trail] * 5)
    walk(p, [_side_opening(camera)] * 3, t0=0.5)
    last_turn = _turning(p, [field] * 11, t0=0.8)[-1].command
    assert "junction: turning left" in last_turn.reason
    follow = _turning(p, [trail] * 5, t0=last_turn.stamp + 0.1)
    first = next(o.command for o in follow if "junction" not in o.command.reason)
    step = p.cfg.controller.max_yaw_accel_rad_s2 * (first.stamp - last_turn.stamp)
    assert abs(first.yaw_rate - last_turn.yaw_rate) <= step + 1e-9
    assert first.yaw_rate > 0.0  # still turning left, slowing


def test_the_arm_found_after_the_turn_at_a_junction_is_followed_afresh(camera: Camera) -> None:
    """The frame that ends the turn shows the arm ahead: the estimate is that arm, not the
    trail the robot came along carried through the turn by the odometry (leading back)."""
    trail = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8)
    field = trail.copy()
    field[field == UNTRAVERSABLE] = TRAVERSABLE
    for branch in ("left", "right"):
        p = planner(camera, branch)
        walk(p, [trail] * 5)
        arm = _side_opening(camera)
        walk(p, [arm if branch == "left" else np.fliplr(arm)] * 3, t0=0.5)
        turns = _turning(p, [field] * 11, t0=0.8)
        turned = sum(0.1 * o.command.yaw_rate for o in turns if "junction" in o.command.reason)
        assert abs(turned) >= p.cfg.fork.junction_min_turn_rad, branch
        ahead = _turning(p, [trail], t0=2.0)[0]
        assert "junction" not in ahead.command.reason, branch  # the turn is over
        assert ahead.estimate.valid and ahead.estimate.accepted, branch
        # the trail at the body, by which the controller steers: the arm straight ahead (the
        # trail come along, carried through the turn, would lead 0.15 rad back)
        assert ahead.observation.heading_error_rad == pytest.approx(0.0, abs=math.radians(1.0))
        assert ahead.estimate.at_body[1] == pytest.approx(0.0, abs=math.radians(1.0)), branch


def test_the_turn_at_a_junction_is_bounded_and_then_the_robot_stops(camera: Camera) -> None:
    p = planner(camera, "left")
    trail = draw_ground_trail(camera, W, H, 0.0, 0.0, trail_width_m=0.8)
    field = trail.copy()
    field[field == UNTRAVERSABLE] = TRAVERSABLE
    walk(p, [trail] * 5)
    walk(p, [_side_opening(camera)] * 3, t0=0.5)
    outs = _turning(p, [field] * 80, t0=0.8)
    turned = sum(0.1 * o.command.yaw_rate for o in outs[:-1])  # each held for 0.1 s
    limit = p.cfg.fork.junction_turn_max_rad
    assert limit - 0.1 <= turned <= limit + p.cfg.fork.junction_turn_rate * 0.1 + 1e-9
    assert outs[-1].command.status is CommandStatus.STOPPED
    assert outs[-1].command.vx == 0.0 and outs[-1].command.yaw_rate == 0.0


def test_a_least_turn_above_the_most_is_refused_naming_both() -> None:
    with pytest.raises(ConfigError, match="junction_min_turn_rad.*junction_turn_max_rad"):
        ForkConfig(junction_min_turn_rad=1.0, junction_turn_max_rad=0.5)
