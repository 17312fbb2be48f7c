"""Trail networks: a route with junctions, each with dead-end decoy branches.

``SceneConfig.forks`` = N puts N junctions on the trail of a closed-loop run, each of a kind
drawn uniformly from ``SceneConfig.fork_kinds``: Y-forks (the default), T-junctions, crossings
and dead-end spurs (:mod:`~trailnav.sim.junctions` has their geometry). The route (the
:class:`~trailnav.sim.trail.Trail` the run is scored against) takes the branch the run's
intent asks for at each (``NavigationConfig.fork.intent.choice(i)`` at the i-th junction,
``trailnav sim --branch``); the others are dead ends, at most the trail's width. At a Y-fork
the two branches are 20-70 deg apart (the total angle, uniform):

- ``left``: the route turns left by ``a`` (uniform in [0.3, 0.7] of the angle), the decoy right
  by the rest; ``right`` mirrored;
- ``straight``: the route turns by at most 5 deg, the decoy 20-70 deg from it to a random side;
- no choice (no intent, or a ``route:`` with fewer choices than junctions): the route is the
  straighter branch (``a`` in [0.3, 0.5] of the angle, to a random side), the decoy the other.

The junctions' places and angles are drawn from their own random streams of the seed, the same
whatever the intent, and their kinds from another, so two intents on one seed differ only in
which branch is the route (and a T-junction asked for ``straight`` or nothing is the Y-fork of
its place); with ``fork_kinds`` ``("y",)`` the network is that of Y-forks alone.

The route's turn is a kink of its curvature (``TrailConfig.kinks``), each decoy a branch
(``TrailConfig.branches``) that leaves from the same point: the whole network is the route's
:class:`Trail`, and the garden draws and labels its branches as traversable in both looks
(:func:`~trailnav.sim.junctions.branch_trails`). A decoy that comes within a few widths of the
route (or of another decoy) beyond the point where they part is redrawn, and when none fits,
the junctions are redrawn, all deterministically.

A ``heading:`` intent is refused: the simulated world has no goal heading to place branches by.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import cv2
import numpy as np

from trailnav.config.forks import BranchIntent, Choice
from trailnav.errors import SimError
from trailnav.sim.config import ForkKind, SceneConfig, TrailConfig
from trailnav.sim.junctions import (
    JUNCTION_DRAWS,
    branch_trails,
    junction_plan,
    sharp_radius_m,
    y_turns,
)
from trailnav.sim.meadow import SideTrail
from trailnav.sim.raster import _rng
from trailnav.sim.trail import Trail

__all__ = [
    "FORK_MARGIN_M",
    "FORK_SPACING_M",
    "Fork",
    "TrailNetwork",
    "check_sim_intent",
    "fork_places",
    "route_network",
]

FORK_MARGIN_M = 8.0  # forks lie at least this far from the start and from the finish
FORK_SPACING_M = 10.0  # and at least this far apart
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
    """One junction of a route, in world coordinates.

    Attributes:
        index: 0 for the first junction along the route.
        s_m: arc length on the route where the branches part.
        x_m, y_m: the junction's world position (on the centreline).
        heading_rad: the trail's heading before the junction (world yaw).
        choice: what the intent asked for here (None: nothing).
        route_turn_rad: the route's turn after the junction (left positive).
        decoy_turns_rad: each decoy's turn from the same heading, in order from the left.
        decoys: the dead-end branches, in the same order.
        kind: ``y``, ``t``, ``cross`` or ``spur`` (a T-junction whose choice cannot be
            honoured is the Y-fork of its place, ``y``).
    """

    index: int
    s_m: float
    x_m: float
    y_m: float
    heading_rad: float
    choice: Choice | None
    route_turn_rad: float
    decoy_turns_rad: tuple[float, ...]
    decoys: tuple[SideTrail, ...]
    kind: ForkKind = "y"

    @property
    def route_side(self) -> Literal["left", "right", "middle"]:
        """Where the route lies among the branches as the robot sees them, left to right."""
        if all(self.route_turn_rad > d for d in self.decoy_turns_rad):
            return "left"
        if all(self.route_turn_rad < d for d in self.decoy_turns_rad):
            return "right"
        return "middle"

    @property
    def angle_rad(self) -> float:
        """The angle between the route and the decoy nearest it."""
        return min(abs(self.route_turn_rad - d) for d in self.decoy_turns_rad)


@dataclass(frozen=True, eq=False)
class TrailNetwork:
    """A route and its junctions (none: a plain trail).

    Attributes:
        route: the trail a run follows and is scored against; its ``cfg.kinks`` and
            ``cfg.branches`` hold the junctions.
        forks: the junctions, in order along the route.
    """

    route: Trail
    forks: tuple[Fork, ...] = ()

    def on_decoy(self, x: float, y: float, tolerance_m: float = 0.0) -> int | None:
        """The index of the junction on one of whose decoys the point ``(x, y)`` is, or None.

        On a decoy: inside its ragged outline or within ``tolerance_m`` of it.
        """
        for f in self.forks:
            for decoy in f.decoys:
                poly = decoy.polygon.astype(np.float32).reshape(-1, 1, 2)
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


def route_network(
    seed: int,
    trail_cfg: TrailConfig,
    scene_cfg: SceneConfig,
    intent: BranchIntent,
    finish_m: float | None = None,
) -> TrailNetwork:
    """The route of seed ``seed`` with ``scene_cfg.forks`` junctions, and where they are.

    Args:
        seed: the trail's seed (the route is ``Trail(cfg, seed)``; its branches come from it).
        trail_cfg: the trail's configuration (``length_m``: the built trail's length).
        scene_cfg: ``forks`` (0: the plain ``Trail(trail_cfg, seed)``, no junctions) and
            ``fork_kinds``.
        intent: which branch the route takes at each junction.
        finish_m: junctions lie in [8 m, finish_m - 8 m] (None: the trail's length).

    Returns:
        The network; fewer junctions than asked where they do not fit (:func:`fork_places`).

    Raises:
        SimError: a ``heading:`` intent, a trail configuration with kinks or branches of its
            own, or no junctions that fit in 20 tries.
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
    kinds = scene_cfg.fork_kinds
    radius = sharp_radius_m(trail_cfg)
    for attempt in range(_PLAN_ATTEMPTS):
        rng = _rng(seed, 99, 0, attempt)  # places and the Y-forks' angles
        places = fork_places(scene_cfg.forks, finish, rng)
        ys = [y_turns(rng, intent.choice(i)) for i in range(len(places))]
        kind_rng = _rng(seed, 99, 2, attempt)
        drawn = [kinds[int(kind_rng.integers(len(kinds)))] for _ in places]
        draws = _rng(seed, 99, 3, attempt).random((len(places), JUNCTION_DRAWS))
        plans = [
            junction_plan(k, intent.choice(i), y, u, radius)
            for i, (k, y, u) in enumerate(zip(drawn, ys, draws, strict=True))
        ]
        kinked = replace(
            trail_cfg, kinks=tuple((s, *p.route) for s, p in zip(places, plans, strict=True))
        )
        try:
            route = Trail(kinked, seed)
            entries = [p.branches(route, s) for s, p in zip(places, plans, strict=True)]
            route = Trail(replace(kinked, branches=sum(entries, ())), seed)
            decoys = iter(branch_trails(route))
        except SimError:
            continue
        forks = []
        for i, (s, p, own) in enumerate(zip(places, plans, entries, strict=True)):
            x, y, yaw = route.pose_at(s)
            turns = tuple(b[1] for b in own)
            mine = tuple(next(decoys) for _ in own)
            forks.append(
                Fork(i, s, x, y, yaw, intent.choice(i), p.route_turn_rad, turns, mine, p.kind)
            )
        return TrailNetwork(route, tuple(forks))
    raise SimError(
        f"seed {seed}: no {scene_cfg.forks} junctions whose decoys keep clear of the route in "
        f"{_PLAN_ATTEMPTS} tries; ask for fewer forks or narrower trails"
    )
