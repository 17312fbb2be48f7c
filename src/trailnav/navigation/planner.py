"""The navigation stack in one object: class map -> trail geometry -> path filter -> command.

:class:`Planner` is the stage behind the segmenter and the scene check of
:class:`~trailnav.navigation.pipeline.NavigationPipeline`, which is what the drivers (both ROS
nodes, :mod:`trailnav.runner` and the closed-loop simulator) step; each pipeline owns one
planner. On the robot it fails safe: a bad class map, a non-finite stamp or any unexpected
error inside the stack gives a zero-velocity FAULT command with the reason (and a log line)
instead of an exception that would leave the last command running.
:meth:`Planner.observe_strict` raises instead, for callers who want the error. Between the
filter and the controller runs the plausibility stage
(:class:`~trailnav.navigation.plausibility.PlausibilityStage`): the command's confidence is
the filter's times the plausibility of the last frame that showed a trail, so a frame that
does not look like a trail gives a DEGRADED command, slowed and with a bounded yaw rate, whose
reason says what was implausible; a view doubted for ``scene.stop_after_s`` stops the robot.
At a T-junction or crossing kept to the side asked for, where its open ground fills the view,
the fork stage's turn in place towards that side (:meth:`~trailnav.navigation.forks.ForkStage.
junction_turn`, bounded, no forward motion) takes the place of that command; the frame that
ends it on the asked arm starts the filter afresh.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import NavigationConfig, PixelGeometryConfig
from trailnav.errors import TrailnavError
from trailnav.navigation.control import Controller
from trailnav.navigation.filters import PathFilter, make_filter
from trailnav.navigation.forks import ForkStage, ForkStatus
from trailnav.navigation.geometry import TrailGeometry
from trailnav.navigation.plausibility import PlausibilityStage
from trailnav.types import (
    BodyMotion,
    PathEstimate,
    TrailObservation,
    VelocityCommand,
)

__all__ = ["Planner", "PlannerOutput"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlannerOutput:
    """Everything one planner step produced.

    Attributes:
        command: the velocity command to send (zero with status FAULT on bad input).
        estimate: the filtered path the command follows; its confidence is the filter's
            times the plausibility of the last frame that showed a trail, the command's.
        observation: the raw trail geometry of this frame (None when the class map was bad).
        fork: the fork in view or just passed, and the branch taken (``branches`` 0: none).
    """

    command: VelocityCommand
    estimate: PathEstimate
    observation: TrailObservation | None
    fork: ForkStatus = field(default_factory=ForkStatus)


class Planner:
    """Geometry -> filter (``cfg.filter.kind``) -> plausibility -> controller, one map at a time.

    Args:
        cfg: the navigation configuration.
        camera: the camera the class maps come from (default: ``Camera.from_config(cfg.camera)``);
            it is scaled to each class map's size.
        pixel: the paper's filters fit in its pixel space with these settings (an experiment's;
            None: on the ground plane, as on the robot).
    """

    def __init__(
        self,
        cfg: NavigationConfig,
        camera: Camera | None = None,
        *,
        pixel: PixelGeometryConfig | None = None,
    ) -> None:
        self.cfg = cfg
        self.camera = camera if camera is not None else Camera.from_config(cfg.camera)
        self.geometry = TrailGeometry(cfg.geometry, self.camera, cfg.fork)
        self.forks = ForkStage(cfg.fork, cfg.controller.speed_m_s)
        self.filter: PathFilter = make_filter(cfg.filter, cfg.geometry, pixel)
        self.plausibility = PlausibilityStage(
            cfg.controller.implausible_plausibility, cfg.scene.stop_after_s
        )
        self.controller = Controller(cfg.controller)
        self._last_command: VelocityCommand | None = None
        self._no_scene_since: float | None = None  # when the scene check started failing

    def reset(self) -> None:
        """Forget the filter state and the last command (standstill)."""
        self.filter.reset()
        self.forks.reset()
        self.plausibility.reset()
        self.controller.reset()
        self._last_command = None
        self._no_scene_since = None

    @property
    def last_command(self) -> VelocityCommand | None:
        """The command of the last step (None: none since the start or a reset)."""
        return self._last_command

    def set_camera(self, camera: Camera) -> None:
        """Turn class maps into geometry with ``camera`` from the next frame on.

        The filter's state is kept: it lives on the ground, not in pixels.
        """
        self.camera = camera
        self.geometry.set_camera(camera)

    def set_branch(self, text: str, where: str = "branch") -> None:
        """Take the intent ``text`` at forks from the next frame on (a route starts again).

        Raises:
            ConfigError: at ``where``, naming what was expected; the intent is unchanged.
        """
        self.forks.set_intent(text, where)

    def observe_strict(
        self,
        class_map: npt.NDArray[np.integer],
        stamp_s: float = 0.0,
        confidence: npt.NDArray[np.floating] | None = None,
    ) -> TrailObservation:
        """The trail geometry of ``class_map``; raises GeometryError on bad input."""
        return self.geometry.observe(class_map, stamp_s, confidence)

    def fault(self, stamp_s: float, reason: str) -> VelocityCommand:
        """A zero FAULT command decided outside the planner (a bad frame, a failed segmenter).

        The next command ramps up from standstill, and the motion held until then is zero.
        """
        cmd = self.controller.fault(stamp_s, reason)
        self._last_command = cmd
        return cmd

    def _fault(self, stamp_s: float, reason: str) -> PlannerOutput:
        log.warning("planner fault at t=%.3f: %s", stamp_s, reason)
        cmd = self.controller.fault(stamp_s, reason)
        self._last_command = cmd
        est = PathEstimate(False, 0.0, 0.0, 0.0, 0.0, cmd.stamp, accepted=False)
        return PlannerOutput(cmd, est, None)

    def step(
        self,
        class_map: npt.NDArray[np.integer],
        stamp_s: float,
        motion: BodyMotion | None = None,
        confidence: npt.NDArray[np.floating] | None = None,
        not_a_scene: str = "",
    ) -> PlannerOutput:
        """One frame: measure the trail, update the filter, compute the command.

        Args:
            class_map: (H, W) class ids of the frame (any resolution).
            stamp_s: the frame's capture time (frame clock).
            motion: the body's velocity since the previous frame (odometry); None uses the
                last command this planner issued (commands are held between frames).
            confidence: optional (H, W) per-pixel segmentation confidence in [0, 1].
            not_a_scene: why the frame is not a trail scene at all
                (:class:`~trailnav.navigation.scene.SceneCheck`; empty: it is). Such a frame is
                not measured: the filter coasts, the command is at most a DEGRADED crawl, and
                after ``scene.stop_after_s`` of such frames the robot stops (STOPPED).

        Returns:
            The command, estimate and observation; never raises for bad input.
        """
        if not isinstance(stamp_s, int | float) or not math.isfinite(stamp_s):
            return self._fault(0.0, f"non-finite frame stamp {stamp_s!r}")
        if motion is None:
            last = self._last_command
            motion = (
                BodyMotion(last.vx, last.vy, last.yaw_rate) if last is not None else BodyMotion()
            )
        if not_a_scene:
            return self._no_scene(stamp_s, motion, not_a_scene)
        self._no_scene_since = None
        try:
            obs = self.geometry.observe(
                class_map,
                stamp_s,
                confidence,
                self.forks.choose,
                self.forks.shares_trunk,
                self.forks.keep_side,
            )
        except TrailnavError as err:
            self.filter.update(None, stamp_s, motion)  # keep the filter's clock running
            return self._fault(stamp_s, f"bad class map: {err}")
        try:
            self.forks.update(obs, stamp_s, motion)
            if self.forks.arm_in_view(obs, self.cfg.controller.min_confidence):
                # The turn at a junction ends on the asked arm: follow it from this frame on.
                self.filter.reset()
            est = self.filter.update(obs, stamp_s, motion)
            verdict = self.plausibility.judge(obs, stamp_s)
            # What was seen last does not look like a trail: the command's confidence falls
            # (the controller slows) and its yaw rate is bounded, but not the filter's weight
            # of the frame. Held through frames without a trail (the filter coasts).
            est = self.forks.weigh(verdict.weigh(est))
            cmd = self.forks.explain(verdict.explain(self.controller.update(est, stamp_s)))
            turn = self.forks.junction_turn(obs, est, self.cfg.controller.min_confidence, stamp_s)
        except Exception as err:  # fail safe on the robot: never leave the last command running
            log.exception("planner: internal error")
            return self._fault(stamp_s, f"internal error: {type(err).__name__}: {err}")
        if verdict.stop:
            # A view that keeps not looking like a trail: stop, as for a lost trail.
            cmd = self.controller.stop(stamp_s, verdict.stop)
        if turn is not None:
            # At a junction kept to a side, its open ground in view: turn in place to the arm
            # (the trail followed again ramps from the turn, as from any command sent).
            cmd = turn
            self.controller.hold(turn)
        self._last_command = cmd
        return PlannerOutput(cmd, est, obs, self.forks.status)

    def _no_scene(self, stamp_s: float, motion: BodyMotion, why: str) -> PlannerOutput:
        """The command for a frame that is not a trail scene: a crawl, then a stop."""
        if self._no_scene_since is None or stamp_s < self._no_scene_since:
            self._no_scene_since = stamp_s
        lasted = stamp_s - self._no_scene_since
        try:
            self.forks.update(None, stamp_s, motion)
            est = self.filter.update(None, stamp_s, motion)  # coast; the frame is not measured
            if lasted >= self.cfg.scene.stop_after_s:
                cmd = self.controller.stop(stamp_s, f"not a trail scene for {lasted:.2f} s: {why}")
            else:
                cmd = self.controller.update(
                    replace(est, confidence=0.0, plausibility=0.0), stamp_s
                )
                cmd = replace(cmd, reason=f"{cmd.reason} (not a trail scene: {why})")
        except Exception as err:  # fail safe on the robot: never leave the last command running
            log.exception("planner: internal error")
            return self._fault(stamp_s, f"internal error: {type(err).__name__}: {err}")
        self._last_command = cmd
        return PlannerOutput(cmd, est, None, self.forks.status)
