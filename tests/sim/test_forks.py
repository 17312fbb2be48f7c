"""Trail networks: Y-forks on the route, the asked branch as the route, decoys, wrong_branch."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

import trailnav.sim.world as world
from trailnav.config import NavigationConfig
from trailnav.config.forks import ForkConfig, parse_intent
from trailnav.errors import ConfigError, SimError
from trailnav.sim.config import SceneConfig, TrailConfig
from trailnav.sim.forks import (
    FORK_MARGIN_M,
    FORK_SPACING_M,
    Fork,
    TrailNetwork,
    fork_places,
    route_network,
)
from trailnav.sim.preview import FORK_CASES, render_meadow_preview
from trailnav.sim.scene import build_scene
from trailnav.sim.trail import Trail, kink_length_m
from trailnav.sim.world import ClosedLoopConfig, run_closed_loop, run_network
from trailnav.types import TRAVERSABLE

TRAIL = TrailConfig(length_m=60.0)
SEEDS = range(8)


def _network(seed: int, branch: str, forks: int = 3, trail: TrailConfig = TRAIL) -> TrailNetwork:
    return route_network(seed, trail, SceneConfig(forks=forks), parse_intent(branch), 48.0)


def _route_heading_after(net: TrailNetwork, f: Fork) -> float:
    """The route's heading once its turn at fork ``f`` is done, from its centreline."""
    r = net.route
    return float(np.interp(f.s_m + kink_length_m(f.route_turn_rad), r.s_m, r.heading_rad))


def _decoy_heading_after(f: Fork) -> float:
    """The decoy's heading once its turn is done, from its world centreline."""
    xy = f.decoys[0].xy
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    k = int(np.searchsorted(arc, kink_length_m(f.decoy_turns_rad[0])))
    d = xy[k + 1] - xy[k - 1]
    return math.atan2(d[1], d[0])


def _relative_deg(a: float, b: float) -> float:
    """Angle a - b in degrees, wrapped to (-180, 180]."""
    return math.degrees(math.remainder(a - b, 2 * math.pi))


def test_forks_are_placed_where_and_how_many_asked():
    for n in range(1, 5):
        for seed in SEEDS:
            net = _network(seed, "left", n)
            s = [f.s_m for f in net.forks]
            assert len(s) == n
            assert s[0] >= FORK_MARGIN_M and s[-1] <= 48.0 - FORK_MARGIN_M
            assert np.all(np.diff(s) >= FORK_SPACING_M - 1e-9)
            for f in net.forks:  # the fork is on the route's centreline
                assert net.route.pose_at(f.s_m)[:2] == pytest.approx((f.x_m, f.y_m))
                assert np.allclose(f.decoys[0].xy[0], (f.x_m, f.y_m))
    # a short route takes fewer (never more), none under 16 m
    rng = np.random.default_rng(1)
    assert len(fork_places(4, 30.0, rng)) == 2
    assert fork_places(4, 15.9, rng) == []
    assert fork_places(0, 60.0, rng) == []
    short = ClosedLoopConfig(run_length_m=20.0)
    assert len(run_network(0, short, NavigationConfig(), None, SceneConfig(forks=3)).forks) == 1


@pytest.mark.parametrize("branch, sign", [("left", 1.0), ("right", -1.0)])
def test_the_route_takes_the_asked_side_and_the_decoy_the_other(branch, sign):
    for seed in SEEDS:
        net = _network(seed, branch)
        for f in net.forks:
            route = _route_heading_after(net, f)
            turn = _relative_deg(route, f.heading_rad)  # the route's turn, from its centreline
            decoy = _relative_deg(_decoy_heading_after(f), route)  # the decoy seen from it
            assert sign * turn > 0 and -sign * decoy > 0  # on the asked side of each other
            assert 20.0 - 0.5 <= abs(decoy) <= 70.0 + 0.5
            assert 0.3 * abs(decoy) - 0.5 <= abs(turn) <= 0.7 * abs(decoy) + 0.5
            assert f.choice == branch and f.route_side == branch


def test_straight_turns_at_most_5_deg_and_the_decoy_goes_either_way():
    sides = set()
    for seed in SEEDS:
        net = _network(seed, "straight")
        for f in net.forks:
            route = _route_heading_after(net, f)
            assert abs(_relative_deg(route, f.heading_rad)) <= 5.0 + 0.1
            decoy = _relative_deg(_decoy_heading_after(f), route)
            assert 20.0 - 0.5 <= abs(decoy) <= 70.0 + 0.5
            sides.add(decoy > 0)
    assert sides == {True, False}


def test_a_route_intent_chooses_fork_by_fork_and_then_the_straighter_branch():
    for seed in SEEDS:
        net = _network(seed, "route:left,right")
        a, b, c = net.forks
        assert (a.choice, a.route_side) == ("left", "left")
        assert (b.choice, b.route_side) == ("right", "right")
        assert c.choice is None
        turn = abs(_relative_deg(_route_heading_after(net, c), c.heading_rad))
        decoy = abs(_relative_deg(_decoy_heading_after(c), c.heading_rad))
        assert turn < decoy  # the straighter branch


def test_the_intent_changes_only_which_branch_is_the_route():
    for seed in SEEDS:
        left, right, none = (_network(seed, b) for b in ("left", "right", ""))
        for fl, fr, fn in zip(left.forks, right.forks, none.forks, strict=True):
            assert fl.s_m == fr.s_m == fn.s_m
            assert fl.angle_rad == pytest.approx(fr.angle_rad)
            assert fl.angle_rad == pytest.approx(fn.angle_rad)


def test_forks_change_the_trail_only_from_the_first_fork_on():
    for seed in SEEDS:
        plain = Trail(TRAIL, seed)
        net = _network(seed, "left")
        assert net.route.cfg.kinks and net.route.cfg.branches
        before = plain.s_m < net.forks[0].s_m - 1.0  # the random curvature fades 1 m before
        np.testing.assert_array_equal(net.route.xy[before], plain.xy[before])
        np.testing.assert_array_equal(net.route.width_m, plain.width_m)
    # no forks: the plain trail, its scene unchanged
    none = route_network(3, TRAIL, SceneConfig(), parse_intent("left"))
    assert none.forks == () and none.route.cfg == TRAIL
    np.testing.assert_array_equal(none.route.xy, Trail(TRAIL, 3).xy)


def test_the_route_stays_followable_and_decoys_keep_clear_of_it():
    for seed in SEEDS:
        net = _network(seed, "", 4)
        assert len(net.forks) == 4
        assert np.abs(net.route.curvature_1_m).max() <= TRAIL.max_curvature_1_m
        outline = cKDTree(net.route.polygon())
        for f in net.forks:
            xy, n = f.decoys[0].xy, len(f.decoys[0].xy)
            left, right = f.decoys[0].polygon[:n], f.decoys[0].polygon[n:][::-1]
            off = np.ones(n, bool)  # the decoy's whole cross-section is off the route
            gap = np.full(n, np.inf)  # and this far from the route's outline
            for pts in (xy, left, right):
                off &= ~net.route.contains(pts[:, 0], pts[:, 1])
                gap = np.minimum(gap, outline.query(pts)[0])
            apart = off & (gap >= 0.25)
            parted = int(np.argmax(apart))
            assert not off[0] and apart.any() and off[parted:].all()  # parts, never comes back
            arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
            assert arc[parted] <= arc[-1] - 4.0  # a branch, not a bulge of the route


@pytest.mark.parametrize("look", ["procedural", "photo"])
def test_decoys_are_labelled_traversable_in_both_looks(look):
    trail = TrailConfig(length_m=30.0, max_width_m=1.2)
    net = _network(4, "left", 2, trail)
    cfg = SceneConfig(look=look, margin_m=6.0, trail_coloured_grass=False, forks=2)
    scene = build_scene(net.route, cfg, seed=4, rgb=True)
    labels = build_scene(net.route, cfg, seed=4, rgb=False)
    np.testing.assert_array_equal(scene.ground_trav, labels.ground_trav)
    assert scene.ground_rgb is not None
    np.testing.assert_array_equal(scene.ground_rgb[..., 3], labels.ground_trav)
    for f in net.forks:
        xy = f.decoys[0].xy
        assert np.all(labels.ground_class(xy[:, 0], xy[:, 1]) == TRAVERSABLE)
        for o in scene.occluders:
            d = np.hypot(xy[:, 0] - o.x_m, xy[:, 1] - o.y_m).min()
            assert d >= f.decoys[0].max_half_width_m + 0.5 * o.width_m
    plain = build_scene(Trail(trail, 4), replace(cfg, forks=0), seed=4, rgb=False)
    assert (labels.ground_trav >= 128).sum() > (plain.ground_trav >= 128).sum()


def test_on_a_decoy_is_wrong_branch_and_off_into_the_grass_is_left_trail():
    net = _network(2, "left", 2)
    for f in net.forks:
        xy = f.decoys[0].xy
        tip = xy[-len(xy) // 3 :]  # its last third: well away from the route
        for x, y in tip[::10]:
            assert net.on_decoy(x, y) == f.index
            assert net.off_route_outcome(x, y) == "wrong_branch"
        # just beyond the decoy's edge: on it within the tolerance, else not
        k = 3 * len(f.decoys[0].xy) // 4
        edge = f.decoys[0].polygon[k]  # its left edge at sample k
        out = (edge - f.decoys[0].xy[k]) / np.hypot(*(edge - f.decoys[0].xy[k]))
        x, y = edge + 0.03 * out
        assert net.on_decoy(x, y, tolerance_m=0.05) == f.index
        assert net.on_decoy(x, y) is None and net.off_route_outcome(x, y) == "left_trail"
    r = net.route
    for s in (3.0, 25.0, 45.0):  # the grass beside the route, away from any fork's decoy
        for side in (1.0, -1.0):
            x, y, _ = r.pose_at(s, side * (r.half_width_at(s, side) + 0.5))
            assert net.off_route_outcome(x, y, 0.05) == "left_trail"


def _scripted_run(monkeypatch, seed: int, seen_turn) -> tuple[str, Fork]:
    """A closed loop whose perception sees the stem go on with turn ``seen_turn(fork)``.

    The run is scored against the route of ``--branch left``; its oracle perception sees a
    world where the trail turns at the fork as ``seen_turn`` says, so the robot follows that.
    """
    loop = ClosedLoopConfig(run_length_m=20.0)
    nav = replace(NavigationConfig(), fork=ForkConfig(branch="left"))
    narrow = TrailConfig(max_width_m=0.8)
    scene = SceneConfig(forks=1, occluders=False)
    (fork,) = run_network(seed, loop, nav, narrow, scene).forks

    def seen(trail, cfg, seed, rgb=True):
        cfg_seen = replace(trail.cfg, kinks=((fork.s_m, seen_turn(fork)),), branches=())
        return build_scene(Trail(cfg_seen, trail.seed), replace(cfg, forks=0), seed, rgb)

    monkeypatch.setattr(world, "build_scene", seen)
    res = run_closed_loop(seed, loop, nav, trail_cfg=narrow, scene_cfg=scene)
    return res.outcome, fork


@pytest.mark.parametrize("seed", [1, 2])
def test_a_robot_that_follows_the_decoy_ends_wrong_branch(monkeypatch, seed):
    outcome, fork = _scripted_run(monkeypatch, seed, lambda f: f.decoy_turns_rad[0])
    assert outcome == "wrong_branch"

    # the same robot turning the other way, away from both branches, leaves into the grass
    def away(f: Fork) -> float:
        turn = f.route_turn_rad + 0.5 * (f.route_turn_rad - f.decoy_turns_rad[0])
        return float(np.clip(turn, -1.4, 1.4))

    outcome, _ = _scripted_run(monkeypatch, seed, away)
    assert outcome == "left_trail"


def test_heading_intents_and_bad_fork_settings_are_refused():
    with pytest.raises(SimError, match=r"--branch.*left, right, straight or route"):
        _network(0, "heading:30")
    with pytest.raises(ConfigError, match="forks"):
        SceneConfig(forks=5)
    with pytest.raises(ConfigError, match="forks"):
        SceneConfig(forks=1, no_trail=True)
    with pytest.raises(ConfigError, match=r"kinks\[0\]\[1\]"):
        TrailConfig(kinks=((3.0, 2.2),))  # a turn beyond 120 deg
    with pytest.raises(ConfigError, match=r"branches\[0\]\[0\]"):
        TrailConfig(length_m=10.0, branches=((12.0, 0.5),))
    with pytest.raises(SimError, match="TrailConfig.kinks"):
        _network(0, "left", 1, replace(TRAIL, kinks=((5.0, 0.2),)))
    assert _network(0, "heading:30", 0).forks == ()  # no forks: nothing to place


def test_smoke_fork_preview(tmp_path):
    out = tmp_path / "forks.png"
    sheet = render_meadow_preview(str(out), FORK_CASES, width_px=64, height_px=48)
    assert sheet.shape == (48, 256, 3) and out.is_file()
    for case in FORK_CASES:  # the camera stands before the fork, the route the case's branch
        (fork,) = route_network(case.seed, case.trail, case.scene, parse_intent(case.branch)).forks
        assert fork.route_side == case.branch and fork.s_m + case.s_m > 0
