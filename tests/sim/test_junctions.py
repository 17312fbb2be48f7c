"""Junctions of trail networks: T-junctions, crossings and dead-end spurs beside Y-forks."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from trailnav.camera import Camera
from trailnav.config import CameraConfig, NavigationConfig
from trailnav.config.forks import ForkConfig, parse_intent
from trailnav.errors import ConfigError
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig
from trailnav.sim.forks import Fork, TrailNetwork, fork_places, route_network
from trailnav.sim.junctions import sharp_radius_m
from trailnav.sim.renderer import Renderer
from trailnav.sim.scene import build_scene
from trailnav.sim.trail import KINK_CURVATURE_1_M, kink_length_m
from trailnav.sim.world import ClosedLoopConfig, run_closed_loop, run_network
from trailnav.types import TRAVERSABLE, UNTRAVERSABLE

TRAIL = TrailConfig(length_m=60.0)
SEEDS = range(8)
ALL = ("y", "t", "cross", "spur")


def _network(seed: int, branch: str, kinds: tuple, forks: int = 3, trail=TRAIL) -> TrailNetwork:
    scene = SceneConfig(forks=forks, fork_kinds=kinds)
    return route_network(seed, trail, scene, parse_intent(branch), 48.0)


def _arc(xy: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def _deg(a: float, b: float = 0.0) -> float:
    """Angle a - b in degrees, wrapped to (-180, 180]."""
    return math.degrees(math.remainder(a - b, 2 * math.pi))


def _bump_m(entry: tuple) -> float:
    """The length of the turn of a kink or branch entry (its radius where it gives one)."""
    peak = 1.0 / entry[2] if len(entry) > 2 else KINK_CURVATURE_1_M
    return kink_length_m(entry[1], peak)


def _route_turn_deg(net: TrailNetwork, f: Fork) -> float:
    """The route's turn at ``f``, from its centreline once the kink is done."""
    r = net.route
    s = f.s_m + _bump_m(r.cfg.kinks[f.index])
    return _deg(float(np.interp(s, r.s_m, r.heading_rad)), f.heading_rad)


def _decoy_turns_deg(net: TrailNetwork, f: Fork) -> list[float]:
    """Each decoy's turn at ``f``, from its world centreline once its own turn is done."""
    entries = [b for b in net.route.cfg.branches if b[0] == f.s_m]
    out = []
    for decoy, entry in zip(f.decoys, entries, strict=True):
        xy = decoy.xy
        if len(entry) > 2 and entry[2] == 0.0:  # a spur: it leaves already turned
            d = xy[1] - xy[0]
        else:
            k = int(np.searchsorted(_arc(xy), _bump_m(entry)))
            d = xy[k + 1] - xy[k - 1]
        out.append(_deg(math.atan2(d[1], d[0]), f.heading_rad))
    return out


def _in(value: float, lo: float, hi: float, tol: float = 0.5) -> bool:
    return lo - tol <= value <= hi + tol


@pytest.mark.parametrize("branch, sign", [("left", 1.0), ("right", -1.0)])
def test_a_t_junction_turns_the_route_to_the_asked_side_and_its_other_arm_is_the_decoy(
    branch, sign
):
    for seed in SEEDS:
        net = _network(seed, branch, ("t",))
        for f in net.forks:
            assert f.kind == "t" and f.route_side == branch and len(f.decoys) == 1
            turn, (decoy,) = _route_turn_deg(net, f), _decoy_turns_deg(net, f)
            assert _in(sign * turn, 75.0, 105.0) and _in(-sign * decoy, 75.0, 105.0)
        # a sharp turn, whose inner edge keeps 0.5 m of radius
        tightest = 1.0 / np.abs(net.route.curvature_1_m).max()
        assert tightest >= sharp_radius_m(TRAIL) - 1e-9
        assert tightest - TRAIL.max_width_m / 2 - TRAIL.raggedness_m >= 0.5 - 1e-9


@pytest.mark.parametrize("branch", ["straight", ""])
def test_a_t_junction_that_cannot_honour_the_intent_is_the_y_fork_of_its_place(branch):
    for seed in SEEDS:
        t, y = _network(seed, branch, ("t",)), _network(seed, branch, ("y",))
        np.testing.assert_array_equal(t.route.xy, y.route.xy)
        assert t.route.cfg == y.route.cfg
        assert [f.kind for f in t.forks] == ["y"] * 3
        for ft, fy in zip(t.forks, y.forks, strict=True):
            np.testing.assert_array_equal(ft.decoys[0].polygon, fy.decoys[0].polygon)


ARMS = {"left": (60.0, 120.0), "straight": (-10.0, 10.0), "right": (-120.0, -60.0)}


@pytest.mark.parametrize("branch", ["left", "right", "straight", ""])
def test_a_crossing_takes_the_asked_arm_and_the_other_two_are_decoys(branch):
    taken = branch or "straight"
    for seed in SEEDS:
        net = _network(seed, branch, ("cross",))
        for f in net.forks:
            assert f.kind == "cross" and len(f.decoys) == 2
            assert f.route_side == {"straight": "middle"}.get(taken, taken)
            others = [a for a in ARMS if a != taken]  # the decoys, left to right
            turns = dict(zip(others, _decoy_turns_deg(net, f), strict=True))
            turns[taken] = _route_turn_deg(net, f)
            for arm, (lo, hi) in ARMS.items():
                assert _in(turns[arm], lo, hi), (seed, arm, turns)


@pytest.mark.parametrize("branch, spur_side", [("left", -1.0), ("right", 1.0), ("straight", 0)])
def test_a_spur_lies_away_from_the_asked_side_and_the_route_goes_on(branch, spur_side):
    sides = set()
    for seed in SEEDS:
        net = _network(seed, branch, ("spur",))
        for f in net.forks:
            (spur,), (turn,) = f.decoys, _decoy_turns_deg(net, f)
            assert f.kind == "spur" and abs(_route_turn_deg(net, f)) <= 10.0 + 0.5
            assert _in(abs(turn), 30.0, 80.0)
            sides.add(math.copysign(1.0, turn))
            if spur_side:  # the asked side's outermost branch is the route
                assert math.copysign(1.0, turn) == spur_side and f.route_side == branch
            outside = ~net.route.contains(spur.xy[:, 0], spur.xy[:, 1])
            k = int(np.argmax(outside))
            assert outside[k:].all()  # it leaves the route and stays off it
            assert 2.0 - 0.15 <= _arc(spur.xy[k:])[-1] <= 4.0 + 0.15  # 2-4 m beyond the edge
            assert spur.max_half_width_m <= TRAIL.max_width_m / 2 + TRAIL.raggedness_m
    assert sides == ({spur_side} if spur_side else {1.0, -1.0})


@pytest.mark.parametrize("kind", ["t", "cross", "spur"])
def test_decoys_leave_from_the_route_and_end_well_clear_of_it(kind):
    for seed in SEEDS:
        for branch in ("left", "straight"):
            net = _network(seed, branch, (kind,), 4)
            outline = cKDTree(net.route.polygon())
            for f in net.forks:
                for d in f.decoys:
                    xy, n = d.xy, len(d.xy)
                    # a spur's centreline, any other decoy's whole cross-section
                    rows = (xy,) if f.kind == "spur" else (xy, d.polygon[:n], d.polygon[n:][::-1])
                    off, gap = np.ones(n, bool), np.full(n, np.inf)
                    for pts in rows:
                        off &= ~net.route.contains(pts[:, 0], pts[:, 1])
                        gap = np.minimum(gap, outline.query(pts)[0])
                    apart = off & (gap >= 0.25)
                    parted = n - int(np.argmin(apart[::-1]))  # apart from here to its end
                    assert not off[0] and parted < n, (seed, kind)
                    before_end = 1.0 if f.kind == "spur" else 4.0
                    assert _arc(xy)[parted] <= _arc(xy)[-1] - before_end
                for a, b in zip(f.decoys, f.decoys[1:], strict=False):  # a crossing's two part
                    far = np.hypot(*(b.xy[-1] - a.xy[-1])) - a.max_half_width_m
                    assert far > b.max_half_width_m


def test_two_intents_on_one_seed_see_the_same_junctions():
    compared, kinds = 0, set()
    for seed in SEEDS:
        nets = {b: _network(seed, b, ALL) for b in ("left", "right", "straight")}
        # where no intent's decoys had to be redrawn: the first places of the seed
        first = fork_places(3, 48.0, np.random.default_rng([seed, 99, 0, 0]))
        if any([f.s_m for f in n.forks] != first for n in nets.values()):
            continue
        compared += 1
        left = nets["left"]
        for other in (nets["right"], nets["straight"]):
            for fa, fb in zip(left.forks, other.forks, strict=True):
                if "t" in (fa.kind, fb.kind) and "straight" in (fa.choice, fb.choice):
                    continue  # a T asked straight is a Y
                assert fa.kind == fb.kind
                if fa.kind == "cross":  # the same three arms, another one the route
                    a = sorted((fa.route_turn_rad, *fa.decoy_turns_rad))
                    b = sorted((fb.route_turn_rad, *fb.decoy_turns_rad))
                    assert a == pytest.approx(b)
        kinds |= {f.kind for f in left.forks}
    assert compared >= 6 and kinds == set(ALL)


def test_the_default_kinds_are_the_pinned_y_forks_and_other_kinds_leave_them_be():
    # pinned: the Y-fork network of seed 0 (every grid with Y-forks runs on such networks)
    net = _network(0, "left", ("y",), 1)
    (f,) = net.forks
    assert (f.kind, f.s_m) == ("y", pytest.approx(16.285050638168883, rel=1e-12))
    assert f.route_turn_rad == pytest.approx(0.2872608270972769, rel=1e-12)
    assert f.decoy_turns_rad[0] == pytest.approx(-0.12371203870139297, rel=1e-12)
    (decoy,) = f.decoys
    assert len(decoy.xy) == 213 and decoy.polygon.sum() == pytest.approx(10.7299474561, 1e-8)
    assert SceneConfig().fork_kinds == ("y",)
    for seed in SEEDS:  # other kinds leave the places, and the Y-forks' angles, as they were
        y, mixed = _network(seed, "right", ("y",)), _network(seed, "right", ALL)
        assert [f.s_m for f in mixed.forks] == [f.s_m for f in y.forks]
        for fy, fm in zip(y.forks, mixed.forks, strict=True):
            if fm.kind == "y":
                assert (fm.route_turn_rad, fm.decoy_turns_rad[0]) == (
                    fy.route_turn_rad,
                    fy.decoy_turns_rad[0],
                )


def _on_arm(decoy, a_m: float, b_m: float) -> np.ndarray:
    arc = _arc(decoy.xy)
    return decoy.xy[(arc >= a_m) & (arc <= b_m)]


def test_every_decoy_arm_of_a_crossing_is_a_wrong_branch():
    net = _network(3, "straight", ("cross",), 2)
    for f in net.forks:
        assert len(f.decoys) == 2
        for decoy in f.decoys:
            tip = decoy.xy[-len(decoy.xy) // 3 :]  # its last third: well away from the route
            for x, y in tip[::10]:
                assert net.on_decoy(x, y) == f.index
                assert net.off_route_outcome(x, y) == "wrong_branch"
    x, y, _ = net.route.pose_at(3.0, net.route.half_width_at(3.0, 1.0) + 0.5)
    assert net.off_route_outcome(x, y, 0.05) == "left_trail"  # the grass before the first


NARROW = TrailConfig(length_m=30.0, max_width_m=1.2)
CAMERA = CameraConfig(height_m=0.8, pitch_deg=25.0)


@pytest.mark.parametrize("kind, branch", [("t", "left"), ("cross", "straight"), ("cross", "right")])
def test_a_frame_before_a_junction_shows_every_arm_traversable(kind, branch):
    cfg = SceneConfig(margin_m=6.0, trail_coloured_grass=False, occluders=False, forks=1)
    cfg = replace(cfg, fork_kinds=(kind,))
    net = route_network(2, NARROW, cfg, parse_intent(branch))
    (f,) = net.forks
    scene = build_scene(net.route, cfg, seed=2, rgb=False)
    cam = Camera.from_config(CAMERA).scaled_to(320, 240)
    renderer = Renderer(scene, cam, RenderConfig(width_px=320, height_px=240, rgb=False))
    pose = net.route.pose_at(f.s_m - 2.5)
    labels = renderer.render(pose, t_s=0.0, speed_m_s=0.0).labels
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)

    def seen(points: np.ndarray) -> np.ndarray:
        """The labels at world ground points in view."""
        d = points - (x, y)
        uv, ok = cam.ground_to_pixel(d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c)
        uv = np.round(uv[ok]).astype(int)
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < 320) & (uv[:, 1] >= 0) & (uv[:, 1] < 240)
        return labels[uv[inside, 1], uv[inside, 0]]

    r = net.route
    route_arm = r.xy[(r.s_m >= f.s_m + 1.0) & (r.s_m <= f.s_m + 3.0)]
    for arm in (route_arm, *(_on_arm(d, 1.0, 3.0) for d in f.decoys)):
        classes = seen(arm)
        assert len(classes) >= 10 and np.all(classes == TRAVERSABLE)  # in view, and trail
    if kind == "t":  # the trunk ends: grass straight on beyond the arms
        ahead = np.array([[f.x_m, f.y_m]]) + np.outer(np.linspace(4.0, 5.0, 11), (c, s))
        beyond = seen(ahead)
        assert len(beyond) == 11 and np.all(beyond == UNTRAVERSABLE)


@pytest.mark.parametrize("look", ["procedural", "photo"])
def test_every_kind_s_decoys_are_labelled_traversable_in_both_looks(look):
    trail = TrailConfig(length_m=50.0, max_width_m=1.2)
    cfg = SceneConfig(look=look, margin_m=6.0, trail_coloured_grass=False, forks=3)
    cfg = replace(cfg, fork_kinds=("t", "cross", "spur"))
    net = route_network(1, trail, cfg, parse_intent("left"), 40.0)
    labels = build_scene(net.route, cfg, seed=1, rgb=False)
    for f in net.forks:
        for d in f.decoys:
            assert np.all(labels.ground_class(d.xy[:, 0], d.xy[:, 1]) == TRAVERSABLE)
    assert {f.kind for f in net.forks} == {"t", "cross", "spur"}


def test_bad_fork_kinds_are_refused_naming_the_field_and_the_kinds():
    with pytest.raises(ConfigError, match=r"fork_kinds\[1\]: 'x' is not one of \['y', 't', 'c"):
        SceneConfig(fork_kinds=("t", "x"))
    with pytest.raises(ConfigError, match=r"fork_kinds: expected at least one of \['y'"):
        SceneConfig(fork_kinds=())
    with pytest.raises(ConfigError, match=r"fork_kinds: \['t', 't'\] names a kind twice"):
        SceneConfig(fork_kinds=("t", "t"))


LOOP = ClosedLoopConfig(run_length_m=20.0, render_width_px=160, render_height_px=120)


@pytest.mark.parametrize(
    "kind, branch, seed",
    [("t", "left", 1), ("cross", "straight", 2), ("spur", "left", 3), ("spur", "right", 4)],
)
def test_the_robot_takes_the_asked_branch_to_the_route_s_end(kind, branch, seed):
    """Perfect perception and the improved filter, one junction (``--branch``) of each kind."""
    nav = replace(NavigationConfig(), fork=ForkConfig(branch=branch))
    trail = TrailConfig(max_width_m=0.8)
    scene = SceneConfig(forks=1, fork_kinds=(kind,), occluders=False)
    (fork,) = run_network(seed, LOOP, nav, trail, scene).forks
    assert fork.kind == kind and nav.filter.kind == "improved"
    res = run_closed_loop(seed, LOOP, nav, trail_cfg=trail, scene_cfg=scene)
    assert res.outcome == "success", (res.outcome, res.distance_m, fork.s_m)
