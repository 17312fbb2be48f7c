"""The closed loop: camera -> perception -> planner -> robot, in a procedural garden.

Time runs in steps of ``dt_s`` (robot dynamics). The robot's camera
(:class:`~trailnav.sim.source.SimCamera`) is the frame source of the same
:class:`~trailnav.navigation.driver.Driver` the ROS nodes and ``trailnav run`` step: every
``1 / perception_hz`` seconds it renders a frame at the robot's (trot-disturbed) camera pose,
and the driver runs it through the :class:`~trailnav.navigation.pipeline.NavigationPipeline`
with the perception mode as its segmenter (:mod:`trailnav.sim.perception`: the rendered labels,
the labels with injected faults, or a model on the rendered RGB). The driver puts the command
into effect ``latency_s`` later and holds it until the next one, and zeroes it when no frame has
given a command for ``no_frame_timeout_s``, as on the robot; the simulated robot is its command
sink. Simulated time stands still while a frame is processed (``latency_s`` is the delay), so
the pipeline's segmentation time limit never fires here and a slow host never changes a run.

The navigation configuration is used as given: its controller speed is the speed asked for, and
the filter's latency compensation is what the configuration says (the grid in
:mod:`trailnav.experiments.grid` sets both per cell, so what a run saves is what ran).

A run succeeds when the body centre reaches ``run_length_m`` along the trail and stayed on the
trail the whole way: ``|lateral offset from the centreline| <= local half-width +
on_trail_tolerance_m`` (the smooth half-width, so a ragged edge's bumps neither help nor hurt).
It fails when the body leaves the trail (``left_trail``; ``wrong_branch`` onto a fork's decoy),
makes less than ``stuck_min_progress_m`` of progress in ``stuck_window_s`` (``stuck``, e.g.
stopped after losing the trail), or exceeds ``timeout_factor`` times the nominal time (``timeout``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import (
    NavigationConfig,
    PixelGeometryConfig,
    check_fields,
    check_int,
    check_nonnegative,
    check_params,
    check_positive,
    param,
)
from trailnav.errors import SimError
from trailnav.navigation.driver import Driver
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput, Segmenter
from trailnav.navigation.planner import PlannerOutput
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig
from trailnav.sim.faults import FaultConfig, FaultInjector
from trailnav.sim.forks import TrailNetwork, route_network
from trailnav.sim.operator import Operator, WeaveConfig
from trailnav.sim.perception import FaultySegmenter, OracleSegmenter
from trailnav.sim.renderer import Rendered, Renderer
from trailnav.sim.robot import Robot, RobotConfig, RobotState
from trailnav.sim.scene import build_scene
from trailnav.sim.source import Capture, SimCamera
from trailnav.sim.trail import Trail, TrailTracker
from trailnav.types import CommandStatus, Frame, VelocityCommand

__all__ = [
    "ClosedLoopConfig",
    "FrameRecord",
    "RunResult",
    "run_closed_loop",
    "run_network",
]

# Trail kept beyond the finish line, so the camera still sees trail when the run ends.
_TRAIL_MARGIN_M = 12.0


@dataclass(frozen=True)
class ClosedLoopConfig:
    """One closed-loop run.

    Attributes:
        run_length_m: distance along the trail to reach (at the navigation configuration's
            ``controller.speed_m_s``).
        perception_hz: frames per second through perception and planning (paper: 4 Hz).
        latency_s: delay from frame capture to the command taking effect (paper: < 0.25 s).
        dt_s: robot integration step.
        render_width_px, render_height_px: size of the rendered frame / class map (the
            geometry subsamples any map to about 160 px wide, so the oracle renders at that).
        on_trail_tolerance_m: slack beyond the smooth trail edge before a run counts as failed.
        no_frame_timeout_s: no command from a frame for this long (dropped frames) -> zero
            velocity, as the ROS nodes' ``no_frame_timeout_s`` on the robot; 0 turns the
            watchdog off (the last command is then held until the next frame).
        stuck_window_s, stuck_min_progress_m: less progress than this in the window = stuck.
        timeout_factor: a run may take this many times ``run_length_m / speed`` (+ 10 s).
    """

    run_length_m: float = param(
        40.0, "m", (0.0, None), lo_open=True, help="distance along the trail to reach"
    )
    perception_hz: float = param(
        4.0, "Hz", (0.0, None), lo_open=True, help="frames through perception per second"
    )
    latency_s: float = param(
        0.1, "s", (0.0, None), help="from frame capture to the command taking effect"
    )
    dt_s: float = 0.02
    render_width_px: int = 160
    render_height_px: int = 120
    on_trail_tolerance_m: float = 0.05
    no_frame_timeout_s: float = 0.5
    stuck_window_s: float = 10.0
    stuck_min_progress_m: float = 0.3
    timeout_factor: float = 3.0

    RENAMED_KEYS: ClassVar[dict[str, str]] = {"watchdog_s": "no_frame_timeout_s"}

    def __post_init__(self) -> None:
        check_params(self)
        check_fields(
            self,
            check_positive,
            "dt_s",
            "stuck_window_s",
            "timeout_factor",
        )
        check_fields(
            self,
            check_nonnegative,
            "on_trail_tolerance_m",
            "no_frame_timeout_s",
            "stuck_min_progress_m",
        )
        check_int("render_width_px", self.render_width_px, lo=8)
        check_int("render_height_px", self.render_height_px, lo=8)


@dataclass(frozen=True)
class FrameRecord:
    """What one perception frame saw and decided (for videos and plots)."""

    t_s: float
    pose: tuple[float, float, float]
    trail: Trail
    camera: Camera  # the nominal camera the planner uses
    rendered: Rendered
    class_map: npt.NDArray[np.uint8] | None  # None: dropped, or the pipeline refused the frame
    faults: tuple[str, ...]
    output: PlannerOutput | None  # None: no command came from this frame


@dataclass
class RunResult:
    """Outcome and metrics of one run."""

    seed: int
    success: bool
    outcome: str  # success | left_trail | wrong_branch | stuck | timeout
    distance_m: float
    time_s: float
    mean_abs_lateral_m: float
    max_abs_lateral_m: float
    mean_abs_heading_rad: float
    yaw_jerk_rms_rad_s2: float
    time_lost_s: float
    frames: int
    faults: int
    trajectory: list[tuple[float, float]] = field(default_factory=list, repr=False)

    def row(self) -> dict[str, float | int | str | bool]:
        """The scalar metrics, for a CSV row."""
        return {
            "seed": self.seed,
            "success": self.success,
            "outcome": self.outcome,
            "distance_m": round(self.distance_m, 3),
            "time_s": round(self.time_s, 3),
            "mean_abs_lateral_m": round(self.mean_abs_lateral_m, 4),
            "max_abs_lateral_m": round(self.max_abs_lateral_m, 4),
            "mean_abs_heading_rad": round(self.mean_abs_heading_rad, 4),
            "yaw_jerk_rms_rad_s2": round(self.yaw_jerk_rms_rad_s2, 4),
            "time_lost_s": round(self.time_lost_s, 3),
            "frames": self.frames,
            "faults": self.faults,
        }


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class _Actuator:
    """The simulated robot's command input: the driver's command sink."""

    def __init__(self) -> None:
        self.velocity = (0.0, 0.0, 0.0)  # (vx, vy, yaw rate) in force

    def send(
        self, command: VelocityCommand, output: PipelineOutput | None, frame: Frame | None
    ) -> None:
        self.velocity = (command.vx, command.vy, command.yaw_rate)


def _faults_of(cap: Capture, segmenter: Segmenter) -> tuple[str, ...]:
    """The faults injected into the frame of ``cap`` (``drop``: it never reached the pipeline)."""
    if cap.dropped:
        return ("drop",)
    return segmenter.faults if isinstance(segmenter, FaultySegmenter) else ()


def _frame_record(
    cap: Capture,
    trail: Trail,
    camera: Camera,
    faults: tuple[str, ...],
    step: PipelineOutput | None,
) -> FrameRecord:
    class_map = step.segmentation.class_map if step is not None and step.segmentation else None
    planner = step.planner if step is not None else None
    return FrameRecord(cap.t_s, cap.pose, trail, camera, cap.rendered, class_map, faults, planner)


def run_network(
    seed: int,
    loop: ClosedLoopConfig,
    nav: NavigationConfig,
    trail_cfg: TrailConfig | None = None,
    scene_cfg: SceneConfig | None = None,
) -> TrailNetwork:
    """The route and forks that :func:`run_closed_loop` with these arguments runs on."""
    trail_cfg = replace(trail_cfg or TrailConfig(), length_m=loop.run_length_m + _TRAIL_MARGIN_M)
    scene = scene_cfg or SceneConfig()
    return route_network(seed, trail_cfg, scene, nav.fork.intent, loop.run_length_m)


def run_closed_loop(
    seed: int,
    loop: ClosedLoopConfig,
    nav: NavigationConfig,
    trail_cfg: TrailConfig | None = None,
    scene_cfg: SceneConfig | None = None,
    robot_cfg: RobotConfig | None = None,
    faults: FaultConfig | None = None,
    trot: TrotConfig | None = None,
    segmenter: Segmenter | None = None,
    record: Callable[[FrameRecord], None] | None = None,
    keep_trajectory: bool = False,
    on_step: Callable[[float, RobotState], None] | None = None,
    pixel: PixelGeometryConfig | None = None,
    operator: WeaveConfig | None = None,
) -> RunResult:
    """Run one closed-loop trail-following episode in the garden made from ``seed``.

    Args:
        seed: the trail, garden and robot noise.
        loop: timing, render size and the success criteria.
        nav: the navigation configuration, used as given (speed: ``nav.controller.speed_m_s``).
        faults: inject these faults into the rendered labels (``oracle+faults``).
        segmenter: segment the rendered RGB frames with this (``model``); None with no
            ``faults``: the rendered labels (``oracle``).
        record: called with every perception frame.
        keep_trajectory: keep the body's positions, one per frame, in the result.
        on_step: called with the simulated time and the body's state (world pose, body-frame
            velocity as its odometry reports it) before every step of ``dt_s``.
        pixel: the paper's filters fit in its pixel space (an experiment's setting; None: on
            the ground plane, as on the robot).
        operator: a person drives the body instead, weaving along the route as this says
            (:mod:`trailnav.sim.operator`, a recorded walk); the pipeline still sees every
            frame and its commands are reported, but not sent to the legs.

    The pipeline measures with the nominal camera of ``nav.camera`` (scaled to the render size);
    the renderer moves it with the trot disturbance, as the real body does.

    Raises:
        SimError: both faults and a segmenter (faults are drawn on the rendered labels).
    """
    speed = nav.controller.speed_m_s
    if faults is not None and segmenter is not None:
        raise SimError(
            "closed loop: faults are drawn on the rendered labels (oracle perception); "
            "give either faults or a segmenter"
        )
    scene_cfg = scene_cfg or SceneConfig()
    robot_cfg = robot_cfg or RobotConfig()
    rng = np.random.default_rng([seed, 1])

    network = run_network(seed, loop, nav, trail_cfg, scene_cfg)
    trail = network.route
    want_rgb = segmenter is not None or record is not None
    scene = build_scene(trail, scene_cfg, seed, rgb=want_rgb)
    camera = Camera.from_config(nav.camera).scaled_to(loop.render_width_px, loop.render_height_px)
    renderer = Renderer(
        scene,
        camera,
        RenderConfig(width_px=loop.render_width_px, height_px=loop.render_height_px),
        trot or TrotConfig(),
    )
    injector = FaultInjector(faults, rng) if faults is not None else None
    truth = segmenter is None
    if segmenter is None:
        oracle = OracleSegmenter()
        segmenter = oracle if injector is None else FaultySegmenter(oracle, injector)
    t = 0.0
    # The oracle sees no camera image: the scene check judges its class maps only.
    pipeline = NavigationPipeline(
        segmenter, nav, clock=lambda: t, camera=camera, image_checks=not truth, pixel=pixel
    )
    x0, y0, yaw0 = trail.start_pose()
    robot = Robot(robot_cfg, RobotState(x0, y0, yaw0), rng)
    period = 1.0 / loop.perception_hz
    eyes = SimCamera(
        renderer, robot, lambda: t, period, rgb=want_rgb, truth=truth, injector=injector
    )
    legs = _Actuator()
    pilot = Operator(trail, operator, speed) if operator is not None else None
    driver = Driver(
        pipeline,
        legs,
        source=eyes,
        clock=lambda: t,
        no_frame_timeout_s=loop.no_frame_timeout_s,
        latency_s=loop.latency_s,
    )

    last_yaw_cmd: tuple[float, float] | None = None
    jerk_sq: list[float] = []
    lat_abs: list[float] = []
    head_abs: list[float] = []
    time_lost = 0.0
    lost = False
    n_faults = 0
    tracker = TrailTracker(trail)
    progress_log: list[tuple[float, float]] = [(0.0, 0.0)]
    trajectory: list[tuple[float, float]] = []
    t_max = loop.timeout_factor * loop.run_length_m / speed + 10.0
    outcome = "timeout"
    s_now = 0.0
    steps = round(period / loop.dt_s)
    check_every = max(1, steps // 5)  # on-trail check 5x per perception frame
    tol = loop.on_trail_tolerance_m

    step_i = 0
    while t < t_max:
        step = driver.tick()  # a frame when one is due; then the command in force
        cap = eyes.captured
        if cap is not None:
            if step is not None:
                cmd = step.command
                lost = cmd.status in (CommandStatus.SEARCHING, CommandStatus.STOPPED)
                if last_yaw_cmd is not None:
                    dy = (cmd.yaw_rate - last_yaw_cmd[1]) / max(t - last_yaw_cmd[0], 1e-6)
                    jerk_sq.append(dy * dy)
                last_yaw_cmd = (t, cmd.yaw_rate)
            frame_faults = _faults_of(cap, segmenter)
            n_faults += bool(frame_faults)
            if record is not None:
                record(_frame_record(cap, trail, camera, frame_faults, step))
            if keep_trajectory:
                trajectory.append((cap.pose[0], cap.pose[1]))
        if on_step is not None:
            on_step(t, robot.state)
        robot.step(legs.velocity if pilot is None else pilot.command(robot.state), loop.dt_s)
        t += loop.dt_s
        step_i += 1
        if lost:
            time_lost += loop.dt_s
        if step_i % check_every:
            continue
        st = robot.state
        s_now, lat, heading, half_width = tracker.query(st.x, st.y)
        lat_abs.append(abs(lat))
        head_abs.append(abs(_wrap(st.yaw - heading)))
        if abs(lat) > half_width + tol:
            outcome = network.off_route_outcome(st.x, st.y, tol)
            break
        if s_now >= loop.run_length_m:
            outcome = "success"
            break
        progress_log.append((t, s_now))
        while progress_log and progress_log[0][0] < t - loop.stuck_window_s:
            old = progress_log.pop(0)
            if s_now - old[1] < loop.stuck_min_progress_m:
                outcome = "stuck"
                break
        if outcome == "stuck":
            break

    lat_arr = np.asarray(lat_abs) if lat_abs else np.zeros(1)
    return RunResult(
        seed=seed,
        success=outcome == "success",
        outcome=outcome,
        distance_m=float(min(s_now, loop.run_length_m)),
        time_s=t,
        mean_abs_lateral_m=float(lat_arr.mean()),
        max_abs_lateral_m=float(lat_arr.max()),
        mean_abs_heading_rad=float(np.mean(head_abs)) if head_abs else 0.0,
        yaw_jerk_rms_rad_s2=float(math.sqrt(np.mean(jerk_sq))) if jerk_sq else 0.0,
        time_lost_s=time_lost,
        frames=eyes.frames,
        faults=n_faults,
        trajectory=trajectory,
    )
