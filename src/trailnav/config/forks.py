"""Forks: the user's intent (which branch to take) and how a fork is seen.

An intent is given as text, the same on the CLI (``--branch``), in YAML (``fork.branch``), as a
ROS parameter (``~branch``) and on the ROS topic ``~branch`` (std_msgs/String), where it can
change during a walk:

- ``""`` (none): the straightest branch, slowly, with status ``degraded`` and the reason
  "fork";
- ``left``, ``right`` or ``straight``: that branch at every fork;
- ``route:left,straight,right``: one choice per fork, taken in order; after the last, none;
- ``heading:DEG``: the branch leading closest to this heading in the odometry frame (degrees,
  anticlockwise from the odometry's x axis, as in REP 103).

Left and right are as the robot sees the branches (the camera's left and right); ``straight``
is the branch whose direction is nearest the robot's heading.

>>> parse_intent("route:left,straight").choice(1)
'straight'
>>> parse_intent("right").choice(5)
'right'
>>> print(parse_intent("route:left").choice(1))
None
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from trailnav.config.params import check_params, param
from trailnav.errors import ConfigError

__all__ = ["CHOICES", "BranchIntent", "Choice", "ForkConfig", "parse_intent"]

Choice = Literal["left", "right", "straight"]
CHOICES: tuple[Choice, ...] = ("left", "right", "straight")
_GRAMMAR = "'', 'left', 'right', 'straight', 'route:left,straight,...' or 'heading:DEG'"


@dataclass(frozen=True)
class BranchIntent:
    """A parsed intent.

    Attributes:
        text: the text it was parsed from.
        route: the choices, one per fork in order (a single choice: at every fork).
        every_fork: ``route`` holds one choice that applies at every fork.
        goal_heading_rad: the goal heading in the odometry frame (None: not a heading intent).
    """

    text: str = ""
    route: tuple[Choice, ...] = ()
    every_fork: bool = False
    goal_heading_rad: float | None = None

    def choice(self, fork_index: int) -> Choice | None:
        """The choice at the ``fork_index``-th fork (0: the first); None when there is none."""
        if self.every_fork:
            return self.route[0]
        if 0 <= fork_index < len(self.route):
            return self.route[fork_index]
        return None


def _choice(word: str, where: str, text: str) -> Choice:
    w = word.strip().lower()
    if w not in CHOICES:
        raise ConfigError(
            f"{word.strip()!r} in {text!r} is not a branch; expected {_GRAMMAR}", path=where
        )
    return w


def parse_intent(text: object, where: str = "branch") -> BranchIntent:
    """Parse an intent (see the module's grammar).

    Raises:
        ConfigError: at ``where`` (the field, flag or topic), naming what was expected.
    """
    if not isinstance(text, str):
        raise ConfigError(f"expected a string ({_GRAMMAR}), got {type(text).__name__}", path=where)
    t = text.strip()
    low = t.lower()
    if not t:
        return BranchIntent()
    if low.startswith("route:"):
        words = t[len("route:") :].split(",")
        if not any(w.strip() for w in words):
            raise ConfigError(f"{t!r} names no choice; expected {_GRAMMAR}", path=where)
        return BranchIntent(t, tuple(_choice(w, where, t) for w in words))
    if low.startswith("heading:"):
        try:
            deg = float(t[len("heading:") :])
        except ValueError:
            deg = math.nan
        if not math.isfinite(deg) or abs(deg) > 360.0:
            raise ConfigError(
                f"{t!r}: expected heading:DEG with DEG a number of degrees in [-360, 360]",
                path=where,
            )
        rad = math.atan2(math.sin(math.radians(deg)), math.cos(math.radians(deg)))
        return BranchIntent(t, goal_heading_rad=rad)
    return BranchIntent(t, (_choice(t, where, t),), every_fork=True)


@dataclass(frozen=True)
class ForkConfig:
    """Forks: where the traversable region splits into branches, and which one to take.

    Attributes:
        branch: the intent (the module's grammar); changed at run time on the ROS topic.
        min_branch_rows: a split is a fork when at least two of its runs go on for this many
            sampled rows each without joining again (a grass tuft in the trail joins again).
        min_gap_m: and the ground between the two branches, where they are farthest apart in
            view, is at least this wide (less: ruts or a trail's ragged middle).
        min_frames: a fork counts as seen (in the status, for the slow speed without an
            intent and for a route's progress) once this many frames in a row show it; the
            branch is chosen from the first.
        no_intent_speed_fraction: with no intent, the straightest branch at this fraction of
            the speed (status ``degraded``, reason "fork").
        trail_memory_m: a fork is met on a trail when, within this distance walked before it
            was first seen, a frame showed a trail with nothing implausible; near such a fork
            the fill of the ground counts the branch taken and its share of the trunk (where
            a trail widens into two, its junction fills much of the ground).
        passed_after_m: a fork is passed when it has not been seen for this distance walked;
            the route's next choice applies from then on.
        widening_factor: where no row splits but the trail's rows widen to this many times
            its remembered width (and 0.5 m more), as where a T-junction's or a crossing's
            arms leave sideways, an intent ``left`` or ``right`` keeps to that side's edge
            (:func:`~trailnav.navigation.observation.observe_trail`, ``keep_side``).
        junction_memory_m, junction_lost_s: kept so to ``left`` or ``right`` (two frames or
            more), the robot turns in place towards that side where the trail it follows is
            lost, in every frame for ``junction_lost_s`` (three frames at 4 Hz), within
            ``junction_memory_m`` walked of the last frame kept so: at the junction, whose
            open ground fills the view (a frame or two lost on a wide trail is not it).
        junction_turn_rate: the yaw rate of that turn.
        junction_min_turn_rad, junction_done_rad, junction_turn_max_rad: the turn ends, once
            it is ``junction_min_turn_rad``, where a trail is seen again that leads at most
            ``junction_done_rad`` back to the other side, or at ``junction_turn_max_rad``,
            after which the robot stops as for any lost trail.
    """

    branch: str = param("", help="which branch to take at a fork: " + _GRAMMAR)
    min_branch_rows: int = param(
        3, "rows", (1, 50), help="sampled rows each branch of a fork goes on for"
    )
    min_gap_m: float = param(
        0.2, "m", (0.0, 5.0), help="ground between two branches, at its widest in view"
    )
    min_frames: int = param(
        2, "frames", (1, 20), help="frames in a row that show a fork before it counts as seen"
    )
    no_intent_speed_fraction: float = param(
        0.5, "", (0.0, 1.0), lo_open=True, help="speed at a fork without an intent"
    )
    trail_memory_m: float = param(
        3.0, "m", (0.0, 20.0), help="a fork seen this soon after a plausible trail is met on it"
    )
    passed_after_m: float = param(
        1.5, "m", (0.1, 20.0), help="distance walked without seeing the fork: passed"
    )
    widening_factor: float = param(
        1.8, "", (1.2, 10.0), help="rows this many times the trail's width: keep to the asked side"
    )
    junction_memory_m: float = param(
        1.0, "m", (0.0, 10.0), help="a trail lost this soon after keeping to a side: turn there"
    )
    junction_lost_s: float = param(
        0.45, "s", (0.0, 5.0), help="time the trail is lost at a junction before it turns"
    )
    junction_turn_rate: float = param(
        0.6, "rad/s", (0.05, 2.0), help="yaw rate of the turn at a junction"
    )
    junction_min_turn_rad: float = param(
        0.2, "rad", (0.0, 3.2), help="the least the robot turns at a junction"
    )
    junction_turn_max_rad: float = param(
        2.0, "rad", (0.1, 3.2), help="the most the robot turns at a junction"
    )
    junction_done_rad: float = param(
        0.2, "rad", (0.0, 1.6), help="turned far enough: the trail leads at most this way back"
    )

    def __post_init__(self) -> None:
        check_params(self)
        parse_intent(self.branch, "branch")
        if self.junction_min_turn_rad > self.junction_turn_max_rad:
            raise ConfigError(
                f"junction_min_turn_rad: {self.junction_min_turn_rad!r} must not exceed "
                f"junction_turn_max_rad {self.junction_turn_max_rad!r}"
            )

    @property
    def intent(self) -> BranchIntent:
        """The parsed ``branch``."""
        return parse_intent(self.branch, "branch")
