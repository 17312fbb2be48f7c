"""The junctions of a trail network: Y-forks, T-junctions, crossings and dead-end spurs.

A junction is where the route (:func:`~trailnav.sim.forks.route_network`) meets dead-end
branches (decoys). Each kind (``SceneConfig.fork_kinds``) and how the route takes the branch the
intent asks for (``choice``, left positive turns):

- ``y``, a Y-fork: two branches 20-70 deg apart (:func:`y_turns`).
- ``t``, a T-junction: the trunk ends, the two arms leave at 75-105 deg to each side, each
  drawn on its own. The route takes the asked side (``left`` / ``right``), the other arm is the
  decoy. ``straight`` or no choice cannot be honoured there: the junction is the Y-fork of the
  same place instead.
- ``cross``, a crossing: a second trail crosses the route; arms leave to the left (60-120 deg),
  to the right (60-120 deg) and straight on (within 10 deg). The route takes the asked arm (no
  choice: straight on), the other two are decoys.
- ``spur``, a dead-end spur: a short side trail leaving at 30-80 deg, reaching 2-4 m beyond
  the route's edge, at most the trail's width; the route goes on, turning by at most 10 deg.
  The spur lies on the side away from the asked one (``left``: on the right, so the leftmost
  branch is the route; ``right`` mirrored; ``straight`` or no choice: a random side), so an
  intent always names the route.

The sideways arms of T-junctions and crossings turn along sharp kinks, of the tightest radius
:func:`sharp_radius_m` (their trunk ends within a few metres); the other turns along the
trail's smooth kinks; a spur leaves already turned. Every junction's angles are drawn whatever
its kind and choice (:func:`junction_plan`), so two intents on one seed see the same angles.

Each decoy is a trail of its own (:func:`branch_trails`), drawn from the route's seed and its
place in ``TrailConfig.branches``; one that comes within reach of the route (or of an earlier
decoy) beyond where it parts from it is redrawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from trailnav.config.forks import Choice
from trailnav.errors import SimError
from trailnav.sim.config import ForkKind, TrailConfig
from trailnav.sim.meadow import SideTrail, branch_config
from trailnav.sim.raster import _rng
from trailnav.sim.trail import Trail

__all__ = [
    "JUNCTION_DRAWS",
    "JunctionPlan",
    "branch_trails",
    "junction_plan",
    "sharp_radius_m",
    "y_turns",
]

JUNCTION_DRAWS = 6  # uniform draws a junction of a kind other than y takes, whatever its kind
_ANGLE_DEG = (20.0, 70.0)  # a Y-fork's total angle between the two branches
_STRAIGHT_DEG = 5.0  # a Y-fork's straight route turns by at most this
_T_DEG = (75.0, 105.0)  # a T-junction's arms, each from the trunk's heading
_CROSS_DEG = (60.0, 120.0)  # a crossing's sideways arms
_ON_DEG = 10.0  # a crossing's straight-on arm and a spur's route turn by at most this
_SPUR_DEG = (30.0, 80.0)
_SPUR_M = (2.0, 4.0)  # how far a spur reaches beyond the route's edge
_SHARP_MARGIN_M = 0.5  # a sharp kink's tightest radius: the half width and this
_GAP_M = 0.3  # ground kept between a decoy and the route beyond where they part
_PARTED_BEFORE_END_M = 4.0  # a decoy parts from the route at least this far before its end
_SPUR_PARTED_BEFORE_END_M = 1.0  # and a spur's centreline this far before its end
_DECOY_ATTEMPTS = 20


def _uniform(u: float, lo_hi: tuple[float, float]) -> float:
    """``u`` in [0, 1) mapped onto the degree range ``lo_hi``, in radians."""
    return math.radians(lo_hi[0] + u * (lo_hi[1] - lo_hi[0]))


def y_turns(rng: np.random.Generator, choice: Choice | None) -> tuple[float, float]:
    """(route turn, decoy turn) at a Y-fork; every draw is made whatever the choice.

    - ``left``: the route turns left by ``a`` (uniform in [0.3, 0.7] of the angle), the decoy
      right by the rest; ``right`` mirrored;
    - ``straight``: the route turns by at most 5 deg, the decoy 20-70 deg from it to a random
      side;
    - no choice: the route is the straighter branch (``a`` in [0.3, 0.5] of the angle, to a
      random side), the decoy the other.
    """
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


def sharp_radius_m(cfg: TrailConfig) -> float:
    """The tightest radius of a T-junction's or a crossing's sideways turn on a trail of ``cfg``.

    The trail's largest half width (with its raggedness) and 0.5 m: the inner edge of the turn
    keeps 0.5 m of radius.

    >>> sharp_radius_m(TrailConfig(max_width_m=2.0, raggedness_m=0.05))
    1.55
    """
    return cfg.max_width_m / 2.0 + cfg.raggedness_m + _SHARP_MARGIN_M


@dataclass(frozen=True)
class JunctionPlan:
    """What a junction is before the route is built: its kind and its turns.

    Attributes:
        kind: ``y``, ``t``, ``cross`` or ``spur`` (a ``t`` whose choice cannot be honoured is
            planned as the ``y`` of its place).
        route: the route's kink without its place: ``(turn_rad,)`` or ``(turn_rad,
            radius_m)`` (``TrailConfig.kinks``).
        decoys: each decoy's branch without its place (``TrailConfig.branches``); a spur's is
            ``(turn_rad, 0.0, reach_m)``, ``reach_m`` how far it reaches beyond the route's
            edge (:meth:`branches` turns that into its length).
    """

    kind: ForkKind
    route: tuple[float, ...]
    decoys: tuple[tuple[float, ...], ...]

    @property
    def route_turn_rad(self) -> float:
        """The route's turn."""
        return self.route[0]

    def branches(self, route: Trail, s_m: float) -> tuple[tuple[float, ...], ...]:
        """The decoys as ``TrailConfig.branches`` entries at ``s_m`` on the built ``route``."""
        if self.kind != "spur":
            return tuple((s_m, *d) for d in self.decoys)
        ((turn, _, reach),) = self.decoys
        edge_m = route.half_width_at(s_m, turn) / math.sin(abs(turn))  # along the spur
        return ((s_m, turn, 0.0, reach + edge_m),)


def junction_plan(
    kind: ForkKind,
    choice: Choice | None,
    y: tuple[float, float],
    u: np.ndarray,
    radius_m: float,
) -> JunctionPlan:
    """The turns of one junction of ``kind`` where the intent asks for ``choice``.

    Args:
        kind: the junction's kind.
        choice: what the intent asks for there (None: nothing).
        y: the Y-fork of this place (:func:`y_turns`): a ``y``'s turns, and a ``t``'s where
            ``choice`` is ``straight`` or None.
        u: :data:`JUNCTION_DRAWS` uniforms in [0, 1), drawn whatever the kind and choice.
        radius_m: the sharp turns' tightest radius (:func:`sharp_radius_m`).

    Returns:
        The plan; its decoys in order from the left.
    """
    if kind == "y" or (kind == "t" and choice not in ("left", "right")):
        return JunctionPlan("y", (y[0],), ((y[1],),))
    on = _uniform(u[2], (-_ON_DEG, _ON_DEG))
    if kind == "t":
        sign = 1.0 if choice == "left" else -1.0
        route, decoy = sign * _uniform(u[0], _T_DEG), -sign * _uniform(u[1], _T_DEG)
        return JunctionPlan("t", (route, radius_m), ((decoy, radius_m),))
    if kind == "cross":
        arms = {
            "left": (_uniform(u[0], _CROSS_DEG), radius_m),
            "straight": (on,),
            "right": (-_uniform(u[1], _CROSS_DEG), radius_m),
        }
        taken = choice if choice in arms else "straight"
        others = tuple(arm for name, arm in arms.items() if name != taken)
        return JunctionPlan("cross", arms[taken], others)
    side = {"left": -1.0, "right": 1.0}.get(str(choice), 1.0 if u[4] < 0.5 else -1.0)
    reach = _SPUR_M[0] + u[5] * (_SPUR_M[1] - _SPUR_M[0])
    return JunctionPlan("spur", (on,), ((side * _uniform(u[3], _SPUR_DEG), 0.0, reach),))


def _decoy(trail: Trail, i: int, branch: tuple[float, ...], avoid: list[SideTrail]) -> SideTrail:
    """The dead-end branch ``i`` of ``trail``: clear of the trail beyond where they part.

    A branch that leaves already turned (radius 0, a spur) parts where its centreline is clear
    of the trail, at least 1 m before its end; any other where its whole width is, at least
    4 m before its end.
    """
    s_m, turn = branch[0], branch[1]
    corner = len(branch) > 2 and branch[2] == 0.0
    x, y, yaw = trail.pose_at(s_m)
    start = yaw + turn if corner else yaw
    c, s = math.cos(start), math.sin(start)
    rot = np.array([[c, -s], [s, c]])
    shift = np.array([x, y])
    route_half = np.maximum(trail.half_width_left_m, trail.half_width_right_m)
    route_tree = cKDTree(trail.xy)
    kinks = () if corner else ((0.0, *branch[1:3]),)
    length = branch[3] if len(branch) > 3 else None
    before_end = _SPUR_PARTED_BEFORE_END_M if corner else _PARTED_BEFORE_END_M
    for attempt in range(_DECOY_ATTEMPTS):
        rng = _rng(trail.seed, 99, 1, i, attempt)
        tc = branch_config(trail.cfg, rng, kinks=kinks, length_m=length)
        st = Trail(tc, seed=int(rng.integers(0, 2**31 - 1)))
        xy = st.xy @ rot.T + shift
        half = np.maximum(st.half_width_left_m, st.half_width_right_m)
        d, j = route_tree.query(xy)
        clear = d - route_half[j] - (0.0 if corner else half) - _GAP_M > 0
        for other in avoid:  # earlier decoys: never within reach
            d_o, _ = cKDTree(other.xy).query(xy)
            clear &= d_o - other.max_half_width_m - half - _GAP_M > 0
        parted = int(np.argmax(clear)) if clear.any() else len(clear)
        parts_early = parted < len(clear) and st.s_m[parted] <= st.length_m - before_end
        if parts_early and clear[parted:].all():
            poly = st.polygon() @ rot.T + shift
            return SideTrail(xy, poly, float(half.max()), float(s_m))
    raise SimError(
        f"trail seed {trail.seed}: no branch at s = {s_m:.1f} m clear of the trail in "
        f"{_DECOY_ATTEMPTS} tries"
    )


def branch_trails(trail: Trail) -> tuple[SideTrail, ...]:
    """The dead-end branches of ``trail`` (its ``cfg.branches``), in world coordinates.

    Each is a trail of its own (8-20 m or the length its entry gives, at most the trail's
    width, the same raggedness and curvature), drawn from the trail's seed: it leaves the
    centreline at its ``s_m`` along the heading there and turns by its ``turn_rad`` with a kink
    of its own (or, with radius 0, leaves already turned). One that comes within 0.3 m of the
    trail or of an earlier branch beyond where it parts from the trail, or parts less than
    4 m before its end (a spur's centreline: 1 m), is redrawn.

    Raises:
        SimError: no branch fits in 20 tries.
    """
    out: list[SideTrail] = []
    for i, branch in enumerate(trail.cfg.branches):
        out.append(_decoy(trail, i, branch, out))
    return tuple(out)
