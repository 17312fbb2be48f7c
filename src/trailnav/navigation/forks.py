"""The fork stage of the planner: which branch to take, the route's progress, what the status says.

The trail geometry sees a fork (:mod:`~trailnav.navigation.branches`) and measures every
branch; :meth:`ForkStage.choose` says which one it reports, from the user's intent
(:mod:`trailnav.config.forks`):

- ``left`` / ``right``: the leftmost / rightmost branch in view; ``straight``: the branch whose
  direction is nearest the robot's heading;
- a route: its choices in order, the next one once a fork is passed (not seen for
  ``passed_after_m`` walked);
- ``heading:DEG``: the branch leading nearest that heading in the odometry frame, the robot's
  own heading being its yaw integrated from the odometry (or the commands) since the start or
  the last reset;
- none: the straightest branch, at ``no_intent_speed_fraction`` of the speed, with status
  ``degraded`` and the reason "fork".

A fork counts as seen once ``min_frames`` frames in a row show it. From then on the geometry
reports the chosen branch as the trail, so every filter follows it, and the stage marks each
command made while the fork is in view, or was seen within ``passed_after_m``. Before then the
trail is followed as if there were no fork: a segmentation that splits the trail in a single
frame neither steers the robot, nor slows it, nor uses up a choice of the route.

A T-junction's or a crossing's arms leave sideways, and no row splits: :attr:`ForkStage.
keep_side` tells the geometry the side an intent for every junction asks for, whose edge it
keeps to where the trail widens (``TrailObservation.kept_side``). At the junction itself its
open ground fills the view and the trail is lost: kept to ``left`` or ``right``, the robot then
turns in place towards that side (:meth:`ForkStage.junction_turn`) until a trail is seen again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from trailnav.config import BranchIntent, ForkConfig, parse_intent
from trailnav.config.forks import Choice
from trailnav.navigation.observation import straightest
from trailnav.types import (
    BodyMotion,
    Branch,
    CommandStatus,
    PathEstimate,
    TrailObservation,
    VelocityCommand,
)

__all__ = ["ForkStage", "ForkStatus"]


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def branch_name(index: int, count: int) -> str:
    """``left``, ``right`` or, between them, ``middle K`` (K from the left, 1-based)."""
    if index == 0:
        return "left"
    if index == count - 1:
        return "right"
    return f"middle {index}"


def measured(branches: tuple[Branch, ...]) -> list[int]:
    """The branches whose width is seen (both edges, in two of their rows), or all if none is.

    Ground beside the trail that runs off the side of the view, which a segmentation splits
    off now and then, has no width to see, and its midline is a guess: ``straight`` and no
    intent never take it for the straightest branch where one with a width is in view.
    """
    seen = [i for i, b in enumerate(branches) if b.width_m > 0.0]
    return seen or list(range(len(branches)))


@dataclass(frozen=True)
class ForkStatus:
    """What the stage knows of the fork in view (or just passed).

    Attributes:
        branches: branches in view at the latest fork (0: no fork in view or near).
        taken: the branch taken there (``left``, ``right``, ``middle K``).
        choice: what the intent asked for there (``left``, ``right``, ``straight``,
            ``heading``; ``""``: no intent, the straightest).
        fork_index: forks passed so far (the route's next choice is ``route[fork_index]``).
    """

    branches: int = 0
    taken: str = ""
    choice: str = ""
    fork_index: int = 0

    def describe(self) -> str:
        """``fork: 2 branches, took left (asked left)``; empty without a fork."""
        if not self.branches:
            return ""
        asked = f"asked {self.choice}" if self.choice else "no intent: the straightest, slowly"
        return f"fork: {self.branches} branches, took {self.taken} ({asked})"


class ForkStage:
    """The intent at forks, between the geometry and the controller (one per planner).

    Args:
        cfg: the fork settings (``cfg.branch`` is the intent at the start).
        speed_m_s: the controller's speed (the slow speed at a fork without an intent is a
            fraction of it).
    """

    def __init__(self, cfg: ForkConfig, speed_m_s: float) -> None:
        self.cfg = cfg
        self.speed_m_s = speed_m_s
        self.intent: BranchIntent = cfg.intent
        self.reset()

    def reset(self) -> None:
        """Back to the route's first choice; forget the heading and any fork in view."""
        self.fork_index = 0
        self.yaw_rad = 0.0
        self._stamp: float | None = None
        self._since_fork_m: float | None = None  # walked since a fork was last seen
        self._streak = 0  # frames in a row that showed a fork
        self._status = ForkStatus()
        self._since_trail_m: float | None = None  # walked since a frame showed a trail, plausibly
        self._fork_on_trail = False  # the fork near was met on such a trail
        self._since_kept_m: float | None = None  # walked since a frame kept to left or right
        self._kept_frames = 0  # frames kept so within junction_memory_m walked of each other
        self._lost_since: float | None = None  # stamp of the first frame lost in a row
        self._turned_rad: float | None = None  # turned in place at a junction (None: not turning)
        self._toward = 1.0  # the turn's sense: +1 to the left, -1 to the right

    def set_intent(self, text: str, where: str = "branch") -> None:
        """Take ``text`` as the intent from now on; a route starts again at its first choice.

        Raises:
            ConfigError: at ``where`` (the topic or parameter), naming what was expected.
        """
        self.intent = parse_intent(text, where)
        self.fork_index = 0
        self._status = replace(self._status, fork_index=0)

    @property
    def choice(self) -> str:
        """What the intent asks for at the next fork (``""``: nothing)."""
        if self.intent.goal_heading_rad is not None:
            return "heading"
        return self.intent.choice(self.fork_index) or ""

    def choose(self, branches: tuple[Branch, ...]) -> int | None:
        """The branch to take among ``branches`` (left to right), by the intent.

        None until the fork is confirmed (this frame makes ``min_frames`` in a row that show
        one, or a fork is near): the trail is followed as without a fork till then.
        """
        if self._since_fork_m is None and self._streak + 1 < self.cfg.min_frames:
            return None
        goal = self.intent.goal_heading_rad
        c = self.choice
        if c == "left":
            return 0
        if c == "right":
            return len(branches) - 1
        pick = measured(branches)
        if goal is not None:
            want = _wrap(goal - self.yaw_rad)
            return min(pick, key=lambda i: abs(_wrap(branches[i].direction_rad - want)))
        return pick[straightest([branches[i] for i in pick])]

    def update(self, obs: TrailObservation | None, stamp_s: float, motion: BodyMotion) -> None:
        """Advance the heading and the walked distance to ``stamp_s``; note a fork in ``obs``."""
        if self._stamp is not None and stamp_s > self._stamp:
            dt = stamp_s - self._stamp
            self.yaw_rad = _wrap(self.yaw_rad + motion.yaw_rate_rad_s * dt)
            walked = math.hypot(motion.vx_m_s, motion.vy_m_s) * dt
            if self._since_fork_m is not None:
                self._since_fork_m += walked
            if self._since_trail_m is not None:
                self._since_trail_m += walked
            if self._since_kept_m is not None:
                self._since_kept_m += walked
            if self._turned_rad is not None:
                self._turned_rad += self._toward * motion.yaw_rate_rad_s * dt
        self._stamp = stamp_s
        if obs is not None and obs.kept_side in ("left", "right"):
            self._since_kept_m = 0.0
            self._kept_frames += 1
        elif self._since_kept_m is not None and self._since_kept_m > self.cfg.junction_memory_m:
            self._since_kept_m, self._kept_frames = None, 0
        self._streak = self._streak + 1 if obs is not None and obs.branches else 0
        if obs is not None and obs.branch_index >= 0:
            n = len(obs.branches)
            if self._since_fork_m is None:
                self._fork_on_trail = self._on_trail
            self._since_fork_m = 0.0
            self._status = ForkStatus(
                n, branch_name(obs.branch_index, n), self.choice, self.fork_index
            )
        elif self._since_fork_m is not None and self._since_fork_m >= self.cfg.passed_after_m:
            self._since_fork_m = None
            self.fork_index += 1
            self._status = ForkStatus(fork_index=self.fork_index)
        if (
            obs is not None
            and obs.branch_index < 0
            and not obs.kept_open
            and obs.found
            and obs.plausibility >= 1.0
        ):
            # a trail, measured as without a fork, looked like one (and not only kept to a
            # side of open ground)
            self._since_trail_m = 0.0

    @property
    def _on_trail(self) -> bool:
        """A frame without a fork showed a trail, plausibly, within ``trail_memory_m``."""
        return self._since_trail_m is not None and self._since_trail_m <= self.cfg.trail_memory_m

    @property
    def shares_trunk(self) -> bool:
        """Whether the next frame is judged as near a fork met on a trail.

        Where the trail widens into a fork's branches, its trunk fills much of the ground,
        and past the fork the other branch runs beside: while a fork is near (or would be
        one in the next frame), the geometry counts only the tracked runs, and a share of the
        trunk to each branch, in the fill of the ground, as long as the fork was first seen
        on a trail that looked like one (nothing implausible) within ``trail_memory_m``
        walked. A meadow called traversable that a bush splits into two "branches" is not met
        that way, and is doubted as before.
        """
        if self._since_fork_m is not None:
            return self._fork_on_trail
        return self._on_trail

    @property
    def keep_side(self) -> Choice | None:
        """The side the geometry keeps to where the trail widens without splitting.

        A T-junction's or a crossing's arms leave sideways: no row splits, the trail widens.
        ``left``, ``right`` or ``straight`` when the intent asks for it at every junction and a
        trail that looked like one was seen within ``trail_memory_m`` walked (a frame that
        looks like one only kept to a side of open ground does not count). None otherwise:
        no intent, ``heading:``, a route (whose choices are taken fork by fork, where the
        branches are seen, and would fall out of step with an arm taken unseen), or no trail
        seen lately (open ground called traversable is measured as it is, and doubted).
        """
        if self.intent.every_fork and self._on_trail:
            return self.intent.choice(self.fork_index)
        return None

    def junction_turn(
        self,
        obs: TrailObservation | None,
        est: PathEstimate,
        min_confidence: float,
        stamp_s: float,
    ) -> VelocityCommand | None:
        """The turn in place at a junction kept to a side, or None to follow the trail.

        Kept to ``left`` or ``right`` (:attr:`keep_side`) in two frames or more, where the estimate
        is then lost or below ``min_confidence`` (the controller's: it would slow for it) in every
        frame for ``cfg.junction_lost_s``, within ``cfg.junction_memory_m`` walked of the
        last frame kept to that side, the robot is at the junction, whose open ground fills the
        view: it turns in place (no forward motion) towards that side at ``cfg.junction_turn_rate``,
        status ``degraded``, until a frame (``obs``) shows a trail, plausibly and with that
        confidence, that leads no more than ``cfg.junction_done_rad`` back to the other side, once
        it has turned ``cfg.junction_min_turn_rad`` (a frame that flickers back is not the arm), or
        it has turned ``cfg.junction_turn_max_rad``. Then the trail is followed as before, or, if
        none is seen, the robot stops as for any lost trail; the junction is not turned at again
        until a frame is kept to the side anew.
        """
        side = self.keep_side
        lost = not est.valid or est.confidence < min_confidence
        if not lost or self._turned_rad is not None:
            self._lost_since = None
        elif self._lost_since is None or stamp_s < self._lost_since:
            self._lost_since = stamp_s
        limit = self.cfg.junction_turn_max_rad
        if self._turned_rad is not None:
            if (
                side not in ("left", "right")
                or self._turned_rad >= limit
                or self.arm_in_view(obs, min_confidence)
            ):
                self._turned_rad = self._since_kept_m = None
                self._kept_frames = 0
                return None
        elif (
            side in ("left", "right")
            and self._lost_since is not None
            and stamp_s - self._lost_since >= self.cfg.junction_lost_s
            and self._kept_frames >= 2
            and self._since_kept_m is not None
            and self._since_kept_m <= self.cfg.junction_memory_m
        ):
            self._turned_rad = 0.0
            self._toward = 1.0 if side == "left" else -1.0
        else:
            return None
        rate = self._toward * self.cfg.junction_turn_rate
        reason = (
            f"junction: turning {side} in place to the asked arm "
            f"({self._turned_rad:.1f} of at most {limit:.1f} rad)"
        )
        return VelocityCommand(0.0, 0.0, rate, stamp_s, CommandStatus.DEGRADED, reason)

    def arm_in_view(self, obs: TrailObservation | None, min_confidence: float) -> bool:
        """Whether this frame ends the turn at a junction on the arm it turned to.

        Turning, and turned at least ``cfg.junction_min_turn_rad``: the frame shows a trail,
        plausibly and with ``min_confidence``, that leads no more than ``cfg.junction_done_rad``
        back to the other side. The planner then follows that trail afresh (its filter starts
        from it), not the one the robot came along, whose line, carried through the turn by
        the odometry, now leads back.
        """
        return (
            self._turned_rad is not None
            and self._turned_rad >= self.cfg.junction_min_turn_rad
            and obs is not None
            and obs.found
            and obs.plausibility >= 1.0
            and obs.confidence >= min_confidence
            and self._toward * obs.heading_error_rad >= -self.cfg.junction_done_rad
        )

    @property
    def status(self) -> ForkStatus:
        """The fork in view or just passed (``branches`` 0: none)."""
        return self._status

    def weigh(self, est: PathEstimate) -> PathEstimate:
        """At a fork without an intent: no faster than the slow speed."""
        if self._status.branches and not self._status.choice:
            slow = self.cfg.no_intent_speed_fraction * self.speed_m_s
            return replace(est, max_speed_m_s=min(est.max_speed_m_s, slow))
        return est

    def explain(self, cmd: VelocityCommand) -> VelocityCommand:
        """The command with the fork in its reason; ``degraded`` at a fork without an intent."""
        text = self._status.describe()
        if not text:
            return cmd
        reason = f"{cmd.reason}; {text}" if cmd.reason else text
        status = cmd.status
        if status is CommandStatus.TRACKING and not self._status.choice:
            status = CommandStatus.DEGRADED
        return replace(cmd, status=status, reason=reason)
