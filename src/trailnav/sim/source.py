"""The simulator as a frame source: the closed loop's camera, and ``sim:SEED`` in ``trailnav run``.

- :class:`SimCamera`: the robot's camera in the closed loop, the frame source of the
  :class:`~trailnav.navigation.driver.Driver` the simulator steps (as a camera topic is the
  ROS node's);
- :class:`SimSource`: frames along a trail's centreline, without a loop (``sim:SEED``).

Importing this module registers the ``sim`` scheme with :func:`trailnav.io.open_source`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from trailnav.io.images import SourceError
from trailnav.io.sources import check_fps, register_source
from trailnav.sim.faults import FaultInjector
from trailnav.sim.frames import trail_frames
from trailnav.sim.perception import label_image
from trailnav.sim.renderer import Rendered, Renderer
from trailnav.sim.robot import Robot
from trailnav.types import BodyMotion, Frame

__all__ = ["Capture", "SimCamera", "SimSource", "open_sim_source"]

_EPS_S = 1e-9  # a frame due within this of now is taken now


@dataclass(frozen=True)
class Capture:
    """One frame time of :class:`SimCamera`: what it rendered and whether it was dropped."""

    t_s: float
    pose: tuple[float, float, float]
    rendered: Rendered
    dropped: bool


class SimCamera:
    """The robot's camera in the closed loop: a :class:`~trailnav.navigation.driver.LiveSource`.

    Every ``period_s`` of ``clock`` time, :meth:`poll` renders what the camera sees from the
    robot's pose (the renderer adds the trot disturbance) and delivers it as a frame stamped
    with that time. The frame's image is the rendered RGB for a segmenter of camera images, or,
    with ``truth``, the rendered labels as the label image the ground-truth perception reads
    (:func:`~trailnav.sim.perception.label_image`). An ``injector`` starts every frame
    (:meth:`~trailnav.sim.faults.FaultInjector.begin_frame`); a frame it drops is rendered but
    never delivered, as a camera hiccup on the robot. :meth:`motion` is the robot's odometry.

    Args:
        renderer: renders the frames.
        robot: the body the camera rides on.
        clock: the simulated time.
        period_s: time between frames (the first at the clock's start).
        rgb: render the camera image (the segmenter's input, or asked for by a recording).
        truth: deliver the labels as the frame's image (the ``oracle`` perceptions).
        injector: drops frames (and is started on each, for the faults it draws).
    """

    def __init__(
        self,
        renderer: Renderer,
        robot: Robot,
        clock: Callable[[], float],
        period_s: float,
        *,
        rgb: bool,
        truth: bool,
        injector: FaultInjector | None = None,
    ) -> None:
        self.renderer = renderer
        self.robot = robot
        self.clock = clock
        self.period_s = period_s
        self.rgb = rgb
        self.truth = truth
        self.injector = injector
        self.captured: Capture | None = None  # this poll's capture (None: no frame time)
        self.frames = 0  # frame times so far, dropped frames included
        self._next_s = clock()

    def poll(self) -> Frame | None:
        """The frame of this frame time; None between frame times and for a dropped frame."""
        t = self.clock()
        self.captured = None
        if t < self._next_s - _EPS_S:
            return None
        self._next_s += self.period_s
        st = self.robot.state
        pose = (st.x, st.y, st.yaw)
        rendered = self.renderer.render(pose, t, st.vx, rgb=self.rgb)
        dropped = self.injector is not None and self.injector.begin_frame(t)
        self.captured = Capture(t, pose, rendered, dropped)
        frame_id = self.frames
        self.frames += 1
        if dropped:
            return None
        if self.truth:
            return Frame(label_image(rendered.labels), t, frame_id)
        if rendered.image is None:
            raise SourceError("sim camera: no RGB rendered for a segmenter of camera images")
        return Frame(rendered.image, t, frame_id)

    def motion(self) -> BodyMotion:
        """The body's velocity as its odometry reports it."""
        return self.robot.odometry()


class SimSource:
    """Camera frames rendered by the simulator along a seeded garden trail (open loop).

    The camera rides the trail's centreline at ``speed_m_s`` with the trot disturbance, so a
    pipeline can be run on "video" of a known trail without a closed loop (``sim:SEED``).
    """

    def __init__(
        self,
        seed: int,
        length_m: float = 20.0,
        speed_m_s: float = 0.6,
        fps: float = 4.0,
        size: tuple[int, int] = (640, 480),
    ) -> None:
        check_fps(fps, f"sim:{seed}: fps")
        if not (length_m > 0 and speed_m_s > 0):
            raise SourceError(
                f"sim:{seed}: length and speed must be positive, got {length_m}, {speed_m_s}"
            )
        self.seed, self.length_m, self.speed_m_s, self.fps, self.size = (
            seed,
            length_m,
            speed_m_s,
            fps,
            size,
        )
        self.name = f"sim:{seed}"

    def __len__(self) -> int:
        return int(self.length_m / self.speed_m_s * self.fps)

    def __iter__(self) -> Iterator[Frame]:
        frames = trail_frames(
            self.seed, len(self), self.size, speed_m_s=self.speed_m_s, fps=self.fps
        )
        for i, rendered in enumerate(frames):
            assert rendered.image is not None
            yield Frame(rendered.image, rendered.t_s, i)


def open_sim_source(spec: str, fps: float) -> SimSource:
    """``sim:SEED``: the simulator's camera along trail SEED at ``fps`` (the ``sim`` scheme).

    Raises:
        SourceError: SEED is not an integer.
    """
    try:
        seed = int(spec.partition(":")[2])
    except ValueError:
        raise SourceError(f"{spec}: expected sim:SEED with an integer seed") from None
    return SimSource(seed, fps=fps)


register_source("sim", open_sim_source)
