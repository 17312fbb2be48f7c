"""Trail networks: a route with Y-forks, each with a dead-end decoy branch.

``SceneConfig.forks`` = N puts N forks on the trail of a closed-loop run. At each fork the trail
splits into two branches 20-70 deg apart (the total angle, uniform). The route (the
:class:`~trailnav.sim.trail.Trail` the run is scored against) takes the branch the run's
intent asks for there (``NavigationConfig.fork.intent.choice(i)`` at the i-th fork, ``trailnav
sim --branch``); the other branch is a dead end 8-20 m long, at most the trail's width:

- ``left``: the route turns left by ``a`` (uniform in [0.3, 0.7] of the angle), the decoy right
  by the rest; ``right`` mirrored;
- ``straight``: the route turns by at most 5 deg, the decoy 20-70 deg from it to a random side;
- no choice (no intent, or a ``route:`` with fewer choices than forks): the route is the
  straighter branch (``a`` in [0.3, 0.5] of the angle, to a random side), the decoy the other.

The fork's places and angles are drawn from their own random stream of the seed, the same
whatever the intent, so two intents on one seed differ only in which branch is the route.

The route's turn is a kink of its curvature (``TrailConfig.kinks``), the decoy a branch
(``TrailConfig.branches``) that leaves from the same point along the heading there with a kink
of its own: the whole network is the route's :class:`Trail`, and the garden draws and labels
its branches as traversable in both looks (:func:`branch_trails`). A decoy that comes within a
few widths of the route (or of another decoy) beyond the point where they part is redrawn, and
when none fits, the forks are redrawn, all deterministically.

A ``heading:`` intent is refused: the simulated world has no goal heading to place branches by.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import cv2
import numpy as np
from scipy.spatial import cKDTree

from trailnav.config.forks import BranchIntent, Choice
from trailnav.errors import SimError
from trailnav.sim.config import SceneConfig, TrailConfig
from trailnav.sim.meadow import SideTrail, branch_config
from trailnav.sim.raster import _rng
from trailnav.sim.trail import Trail

__all__ = [
    "FORK_MARGIN_M",
    "FORK_SPACING_M",
    "Fork",
    "TrailNetwork",
    "branch_trails",
    "check_sim_intent",
    "fork_places",
    "route_network",
]

FORK_MARGIN_M = 8.0  # forks lie at least this far from the start and from the finish
FORK_SPACING_M = 10.0  # and at least this far apart
_ANGLE_DEG = (20.0, 70.0)  # total angle between the two branches
_STRAIGHT_DEG = 5.0  # a straight route turns by at most this
_GAP_M = 0.3  # ground kept between a decoy and the route beyond where they part
_PARTED_BEFORE_END_M = 4.0  # a decoy parts from the route at least this far before its end
_DECOY_ATTEMPTS = 20
_PLAN_ATTEMPTS = 20


def check_sim_intent(intent: BranchIntent, where: str = "--branch") -> None:
    """Refuse an intent the simulator cannot place branches by (``heading:``).

    Raises:
        SimError: naming ``where`` (the flag or field) and what the simulator takes.
    """
    if intent.goal_heading_rad is not None:
        raise SimError(
            f"{where} {intent.text!r}: the simulator takes left, right, straight or "
            "route:left,straight,... (a heading needs a goal in the odometry frame, which the "
            "simulated trail network does not have)"
        )


@dataclass(frozen=True, eq=False)
class Fork:
    """One fork of a route, in world coordinates.

    Attributes:
        index: 0 for the first fork along the route.
        s_m: arc length on the route where the branches part.
        x_m, y_m: the fork's world position (on the centreline).
        heading_rad: the trail's heading before the fork (world yaw).
        choice: what the intent asked for here (None: nothing; the straighter branch).
        route_turn_rad: the route's turn after the fork (left positive).
        decoy_turn_rad: the decoy's turn from the same heading.
        decoy: the dead-end branch.
    """

    index: int
    s_m: float
    x_m: float
    y_m: float
    heading_rad: float
    choice: Choice | None
    route_turn_rad: float
    decoy_turn_rad: float
    decoy: SideTrail

    @property
    def route_side(self) -> Literal["left", "right"]:
        """The side of the decoy the route took (as the robot sees the two branches)."""
        return "left" if self.route_turn_rad > self.decoy_turn_rad else "right"

    @property
    def angle_rad(self) -> float:
        """The angle between the two branches."""
        return abs(self.route_turn_rad - self.decoy_turn_rad)


@dataclass(frozen=True, eq=False)
class TrailNetwork:
    """A route and its forks (none: a plain trail).

    Attributes:
        route: the trail a run follows and is scored against; its ``cfg.kinks`` and
            ``cfg.branches`` hold the forks.
        forks: the forks, in order along the route.
    """

    route: Trail
    forks: tuple[Fork, ...] = ()

    def on_decoy(self, x: float, y: float, tolerance_m: float = 0.0) -> int | None:
        """The index of the fork whose decoy the point ``(x, y)`` is on, or None.

        On a decoy: inside its ragged outline or within ``tolerance_m`` of it.
        """
        for f in self.forks:
            poly = f.decoy.polygon.astype(np.float32).reshape(-1, 1, 2)
            if cv2.pointPolygonTest(poly, (float(x), float(y)), True) >= -tolerance_m:
                return f.index
        return None

    def off_route_outcome(self, x: float, y: float, tolerance_m: float = 0.0) -> str:
        """How a run that left the route at ``(x, y)`` ends: on a decoy, or off into the grass.

        Returns:
            ``wrong_branch`` on a decoy (:meth:`on_decoy`), else ``left_trail``.
        """
        return "left_trail" if self.on_decoy(x, y, tolerance_m) is None else "wrong_branch"


def fork_places(n: int, finish_m: float, rng: np.random.Generator) -> list[float]:
    """Arc lengths of ``n`` forks, uniform in [8 m, finish - 8 m] and at least 10 m apart.

    Fewer when they do not fit: ``1 + (finish - 16 m) // 10 m`` at most, none before 16 m.

    >>> fork_places(4, 26.0, np.random.default_rng(0))
    [8.0, 18.0]
    """
    span = finish_m - 2.0 * FORK_MARGIN_M
    if n <= 0 or span < 0:
        return []
    n = min(n, 1 + int(span // FORK_SPACING_M))
    free = span - FORK_SPACING_M * (n - 1)
    u = np.sort(rng.uniform(0.0, free, n))
    return [float(FORK_MARGIN_M + v + FORK_SPACING_M * i) for i, v in enumerate(u)]


def _turns(rng: np.random.Generator, choice: Choice | None) -> tuple[float, float]:
    """(route turn, decoy turn) at a fork; every draw is made whatever the choice."""
    angle = math.radians(rng.uniform(*_ANGLE_DEG))
    frac = rng.uniform(0.3, 0.7)
    side = 1.0 if rng.random() < 0.5 else -1.0
    straight = math.radians(rng.uniform(-_STRAIGHT_DEG, _STRAIGHT_DEG))
    if choice == "left":
        return frac * angle, frac * angle - angle
    if choice == "right":
        return -frac * angle, angle - frac * angle
    if choice == "straight":
        return straight, straight + side * angle
    a = side * min(frac, 1.0 - frac) * angle
    return a, a - side * angle


def _decoy(trail: Trail, i: int, s_m: float, turn: float, avoid: list[SideTrail]) -> SideTrail:
    """The dead-end branch ``i`` of ``trail``: clear of the trail beyond where they part."""
    x, y, yaw = trail.pose_at(s_m)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    shift = np.array([x, y])
    route_half = np.maximum(trail.half_width_left_m, trail.half_width_right_m)
    route_tree = cKDTree(trail.xy)
    for attempt in range(_DECOY_ATTEMPTS):
        rng = _rng(trail.seed, 99, 1, i, attempt)
        tc = branch_config(trail.cfg, rng, kinks=((0.0, turn),))
        st = Trail(tc, seed=int(rng.integers(0, 2**31 - 1)))
        xy = st.xy @ rot.T + shift
        half = np.maximum(st.half_width_left_m, st.half_width_right_m)
        d, j = route_tree.query(xy)
        clear = d - route_half[j] - half - _GAP_M > 0
        for other in avoid:  # earlier decoys: never within reach
            d_o, _ = cKDTree(other.xy).query(xy)
            clear &= d_o - other.max_half_width_m - half - _GAP_M > 0
        parted = int(np.argmax(clear)) if clear.any() else len(clear)
        parts_early = parted < len(clear) and st.s_m[parted] <= st.length_m - _PARTED_BEFORE_END_M
        if parts_early and clear[parted:].all():
            poly = st.polygon() @ rot.T + shift
            return SideTrail(xy, poly, float(half.max()), float(s_m))
    raise SimError(
        f"trail seed {trail.seed}: no branch at s = {s_m:.1f} m clear of the trail in "
        f"{_DECOY_ATTEMPTS} tries"
    )


def branch_trails(trail: Trail) -> tuple[SideTrail, ...]:
    """The dead-end branches of ``trail`` (its ``cfg.branches``), in world coordinates.

    Each is a trail of its own (8-20 m, at most the trail's width, the same raggedness and
    curvature), drawn from the trail's seed: it leaves the centreline at its ``s_m`` along the
    heading there and turns by its ``turn_rad`` with a kink of its own. One that comes within
    0.3 m of the trail or of an earlier branch beyond where it parts from the trail, or parts
    less than 4 m before its end, is redrawn.

    Raises:
        SimError: no branch fits in 20 tries.
    """
    out: list[SideTrail] = []
    for i, (s_m, turn) in enumerate(trail.cfg.branches):
        out.append(_decoy(trail, i, s_m, turn, out))
    return tuple(out)


def route_network(
    seed: int,
    trail_cfg: TrailConfig,
    scene_cfg: SceneConfig,
    intent: BranchIntent,
    finish_m: float | None = None,
) -> TrailNetwork:
    """The route of seed ``seed`` with ``scene_cfg.forks`` forks, and where they are.

    Args:
        seed: the trail's seed (the route is ``Trail(cfg, seed)``; its branches come from it).
        trail_cfg: the trail's configuration (``length_m``: the built trail's length).
        scene_cfg: ``forks`` (0: the plain ``Trail(trail_cfg, seed)``, no forks).
        intent: which branch the route takes at each fork.
        finish_m: forks lie in [8 m, finish_m - 8 m] (None: the trail's length).

    Returns:
        The network; fewer forks than asked where they do not fit (:func:`fork_places`).

    Raises:
        SimError: a ``heading:`` intent, a trail configuration with kinks or branches of its
            own, or no forks that fit in 20 tries.
    """
    if scene_cfg.forks == 0:
        return TrailNetwork(Trail(trail_cfg, seed))
    check_sim_intent(intent, "navigation.fork.branch (--branch)")
    if trail_cfg.kinks or trail_cfg.branches:
        raise SimError(
            "SceneConfig.forks draws the trail's kinks and branches; leave TrailConfig.kinks "
            "and TrailConfig.branches empty"
        )
    finish = trail_cfg.length_m if finish_m is None else finish_m
    for attempt in range(_PLAN_ATTEMPTS):
        rng = _rng(seed, 99, 0, attempt)
        places = fork_places(scene_cfg.forks, finish, rng)
        turns = [_turns(rng, intent.choice(i)) for i in range(len(places))]
        cfg = replace(
            trail_cfg,
            kinks=tuple((s, r) for s, (r, _) in zip(places, turns, strict=True)),
            branches=tuple((s, d) for s, (_, d) in zip(places, turns, strict=True)),
        )
        route = Trail(cfg, seed)
        try:
            decoys = branch_trails(route)
        except SimError:
            continue
        forks = []
        for i, (s, (r, d), decoy) in enumerate(zip(places, turns, decoys, strict=True)):
            x, y, yaw = route.pose_at(s)
            forks.append(Fork(i, s, x, y, yaw, intent.choice(i), r, d, decoy))
        return TrailNetwork(route, tuple(forks))
    raise SimError(
        f"seed {seed}: no {scene_cfg.forks} forks whose decoys keep clear of the route in "
        f"{_PLAN_ATTEMPTS} tries; ask for fewer forks or narrower trails"
    )
