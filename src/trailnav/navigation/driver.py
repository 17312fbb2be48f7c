"""``Driver``: the one loop around the pipeline that every front end runs.

The ROS 1 and ROS 2 nodes (:class:`~trailnav.ros.core.NodeCore`), ``trailnav run``
(:mod:`trailnav.runner`) and the closed-loop simulator (:mod:`trailnav.sim.world`) each give a
:class:`Driver` a frame source (:class:`LiveSource`), a command sink and a clock; the driver
does the rest, the same way for all of them, so what the simulator measures is what the robot
runs:

- **the pipeline**: every frame goes through :meth:`NavigationPipeline.step
  <trailnav.navigation.pipeline.NavigationPipeline.step>` with the body motion the source
  reports (odometry; None: the last command stands in);
- **admission** (live sources): a frame stamped more than ``max_clock_skew_s`` ahead of the
  stamp clock is a clock fault (a zero FAULT command that says by how much), one older than
  ``max_frame_age_s`` when it is picked up is dropped (counted in :attr:`Driver.dropped_old`);
- **latency**: a frame's command takes effect ``latency_s`` after the frame was processed (the
  simulator's model of the capture-to-command delay; 0 on the robot, whose delay is real);
- **the command hold**: the command in force (:attr:`Driver.command`) stays until the next one
  takes effect;
- **the watchdog**: when no frame has given a command for ``no_frame_timeout_s`` and none is
  waiting to take effect, every :meth:`Driver.check` sends a zero STOPPED command that says
  whether no frame came or frames come but are stale;
- **the fail-safe zero**: a frame refused before the pipeline (:meth:`Driver.refuse`) gives a
  zero FAULT command through the planner (the next command ramps up from standstill);
  :meth:`Driver.final_zero` sends the last command, a zero, after which nothing is sent.

Time: ``clock`` (seconds, monotonic) times the watchdog and the latency; ``stamp_clock`` is the
clock the frame stamps are in (ROS time on the robot; by default ``clock``). Without a clock
the driver runs on frame time, the stamp of the latest frame (a replay of recorded frames,
which has no live time and so no watchdog).

>>> import numpy as np
>>> from trailnav.types import SegmentationResult
>>> class Sky:
...     def segment(self, image):
...         return SegmentationResult(np.full(image.shape[:2], 2, np.uint8))
>>> sent = []
>>> class Sink:
...     def send(self, command, output, frame):
...         sent.append(command.status.value)
>>> t = 0.0
>>> d = Driver(NavigationPipeline(Sky()), Sink(), clock=lambda: t, no_frame_timeout_s=0.5)
>>> _ = d.step(Frame(np.zeros((8, 8, 3), np.uint8), 0.0))
>>> t = 0.6; d.check().reason
'no frame for 0.5 s on the camera'
>>> sent
['searching', 'stopped']
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable
from typing import Protocol

from trailnav.errors import ConfigError
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.navigation.watchdog import Watchdog
from trailnav.types import BodyMotion, CommandStatus, Frame, VelocityCommand

__all__ = ["Clock", "CommandSink", "Driver", "LiveSource"]

_EPS_S = 1e-9  # a command due within this of now takes effect now


class Clock(Protocol):
    """Seconds (monotonic where it times the watchdog)."""

    def __call__(self) -> float:
        """The time now."""
        ...


class LiveSource(Protocol):
    """Where a live driver's frames come from (a camera topic, the simulator's camera)."""

    def poll(self) -> Frame | None:
        """The frame captured since the last poll; None when there is none (or it was refused)."""
        ...

    def motion(self) -> BodyMotion | None:
        """The body's velocity now, as odometry reports it; None: the last command stands in."""
        ...


class CommandSink(Protocol):
    """Where commands go when they take effect (a Twist publisher, files, the simulated robot)."""

    def send(
        self, command: VelocityCommand, output: PipelineOutput | None, frame: Frame | None
    ) -> None:
        """``command``, with the pipeline output and frame behind it (None: a zero, no frame)."""
        ...


def _check_timeout(name: str, value: float | None, positive: bool) -> None:
    if value is None:
        return
    ok = isinstance(value, int | float) and math.isfinite(value)
    if not ok or value < 0 or (positive and value == 0):
        what = "a positive" if positive else "a non-negative"
        raise ConfigError(f"expected {what} number of seconds, got {value!r}", path=name)


class Driver:
    """Pipeline, admission, latency, command hold, watchdog and fail-safe zero.

    Args:
        pipeline: the navigation pipeline.
        sink: receives every command when it takes effect.
        source: the frame source :meth:`poll` and :meth:`tick` take frames from (None: frames
            are handed to :meth:`step` or :meth:`run`).
        clock: times the watchdog and the latency (None: frame time, the latest frame's stamp).
        stamp_clock: the clock frame stamps are in, for their age and the zero commands' stamps
            (default: ``clock``).
        no_frame_timeout_s: no command from a frame for this long -> zero command (0: no
            watchdog; the command in force is then held until the next frame's).
        latency_s: a frame's command takes effect this long after the frame was processed.
        max_frame_age_s: frames older than this when picked up are dropped (None: any age).
        max_clock_skew_s: frames stamped further ahead of ``stamp_clock`` are refused with a
            clock fault (None: no check).
        where: where the frames come from, for the reasons (an image topic).
        log: ``log(level, message)`` with ``debug``, ``info`` or ``warn`` (None: silent).
    """

    def __init__(
        self,
        pipeline: NavigationPipeline,
        sink: CommandSink,
        *,
        source: LiveSource | None = None,
        clock: Clock | None = None,
        stamp_clock: Clock | None = None,
        no_frame_timeout_s: float = 0.0,
        latency_s: float = 0.0,
        max_frame_age_s: float | None = None,
        max_clock_skew_s: float | None = None,
        where: str = "the camera",
        log: Callable[[str, str], None] | None = None,
    ) -> None:
        _check_timeout("no_frame_timeout_s", no_frame_timeout_s, False)
        _check_timeout("latency_s", latency_s, False)
        _check_timeout("max_frame_age_s", max_frame_age_s, True)
        _check_timeout("max_clock_skew_s", max_clock_skew_s, True)
        if clock is None and no_frame_timeout_s > 0:
            raise ConfigError(
                "a watchdog needs a clock: frame time stands still when frames stop",
                path="no_frame_timeout_s",
            )
        self.pipeline = pipeline
        self.sink = sink
        self.source = source
        self.no_frame_timeout_s = float(no_frame_timeout_s)
        self.latency_s = float(latency_s)
        self.max_frame_age_s = max_frame_age_s
        self.max_clock_skew_s = max_clock_skew_s
        self.where = where
        self._log = log
        self._frame_time = 0.0
        self._clock: Clock = clock if clock is not None else self._latest_stamp
        self._stamp_clock: Clock = stamp_clock if stamp_clock is not None else self._clock
        self.watchdog = (
            Watchdog(self.no_frame_timeout_s, self._clock()) if self.no_frame_timeout_s else None
        )
        self.command = VelocityCommand.zero(self._stamp_now(), CommandStatus.STOPPED, "no frame")
        self.processed = 0  # frames through the pipeline
        self.dropped_old = 0  # frames dropped as older than max_frame_age_s
        self.stopping = False  # set by final_zero: nothing is sent after it
        self._pending: list[tuple[float, VelocityCommand, PipelineOutput | None, Frame | None]]
        self._pending = []
        self._lock = threading.Lock()  # the pending queue (the watchdog may run on a timer)
        self._send_lock = threading.Lock()  # held while a command goes out
        self._stale: str | None = None  # the watchdog's reason while it is zeroing
        self._last_old: tuple[float, float] | None = None  # (age s, clock) of a dropped frame
        self._ahead: str | None = None  # the clock fault's reason while frames are ahead

    # ---------------------------------------------------------------------------- frames
    def tick(self) -> PipelineOutput | None:
        """One turn of a single-threaded loop: :meth:`poll`, then :meth:`check`."""
        out = self.poll()
        self.check()
        return out

    def poll(self) -> PipelineOutput | None:
        """Step the pipeline on the source's next frame, if it has one; that frame's output."""
        if self.source is None:
            raise ConfigError("this driver has no frame source: hand it frames with step()")
        frame = self.source.poll()
        if frame is None:
            return None
        return self.step(frame, self.source.motion())

    def run(
        self, frames: Iterable[Frame], motion: Callable[[], BodyMotion | None] | None = None
    ) -> None:
        """Step every frame of a recorded sequence, in order.

        Args:
            frames: the frames.
            motion: the body's motion with the frame just taken (a recording's odometry);
                None: the last command stands in.
        """
        for frame in frames:
            self.step(frame, motion() if motion is not None else None)

    def admit(self, stamp_s: float) -> bool:
        """Whether a frame stamped ``stamp_s`` may be processed now (before it is decoded).

        A frame stamped ahead of the stamp clock by more than ``max_clock_skew_s`` is refused
        with a zero FAULT command (warned once while frames stay ahead); one older than
        ``max_frame_age_s`` is dropped without a command.
        """
        now = self._stamp_now()
        age = now - stamp_s
        skew = self.max_clock_skew_s
        if skew is not None and -age > skew:
            reason = (
                f"clock fault: a frame on {self.where} is stamped {-age:.2f} s ahead of "
                f"this computer's clock (more than max_clock_skew_s {skew:g} s), so it is "
                "refused; are the camera's and this computer's clocks in step (NTP, chrony)?"
            )
            if self._ahead is None:
                self._say("warn", f"{reason} -> zero velocity")
            self._ahead = reason
            self.refuse(now, reason)
            return False
        if self._ahead is not None:
            self._say("info", "frame stamps are in step with this clock again")
            self._ahead = None
        if self.max_frame_age_s is not None and age > self.max_frame_age_s:
            self.dropped_old += 1
            self._last_old = (age, self._clock())
            self._say("debug", f"dropped a frame {age:.3f} s old")
            return False
        return True

    def step(self, frame: Frame, motion: BodyMotion | None = None) -> PipelineOutput:
        """Run the pipeline on ``frame``; its command takes effect ``latency_s`` later."""
        self._frame_time = float(frame.stamp_s)
        out = self.pipeline.step(frame, motion)
        self.processed += 1
        self._kick()
        if self._stale is not None:
            self._say("info", "frames are back")
            self._stale = None
        self._queue(out.command, out, frame)
        return out

    def refuse(self, stamp_s: float, reason: str) -> VelocityCommand:
        """A frame that cannot be used (undecodable, of the wrong size, stamped ahead).

        A zero FAULT command with ``reason``, through the planner, so that the next command
        ramps up from standstill; it counts as a frame's command for the watchdog.
        """
        cmd = self.pipeline.planner.fault(stamp_s, reason)
        self._kick()
        self._queue(cmd, None, None)
        return cmd

    # ---------------------------------------------------------------------------- commands
    def check(self) -> VelocityCommand:
        """Put due commands into effect and look at the watchdog; the command in force."""
        now = self._clock()
        due = self._due(now)
        for _, cmd, out, frame in due:
            self._send(cmd, out, frame)
        with self._lock:
            waiting = bool(self._pending)
        if self.watchdog is not None and not waiting and self.watchdog.expired(now):
            self._no_frame(now)
        return self.command

    def zero(self, reason: str, status: CommandStatus = CommandStatus.FAULT) -> None:
        """Send a zero command with ``reason`` now (an error in the front end's own loop)."""
        self._send(VelocityCommand.zero(self._stamp_now(), status, reason), None, None)

    def final_zero(self, reason: str, status: CommandStatus = CommandStatus.STOPPED) -> None:
        """Send the last command, a zero with ``reason``; nothing is sent after it.

        A frame's command going out meanwhile (on another thread) goes out first, not after.
        """
        with self._send_lock:
            try:
                if not self.stopping:
                    cmd = VelocityCommand.zero(self._stamp_now(), status, reason)
                    self.sink.send(cmd, None, None)
                    self.command = cmd
            finally:
                self.stopping = True  # even when the sink failed: nothing after this

    # ---------------------------------------------------------------------------- inside
    def _latest_stamp(self) -> float:
        return self._frame_time

    def _stamp_now(self) -> float:
        return self._stamp_clock()

    def _say(self, level: str, message: str) -> None:
        if self._log is not None:
            self._log(level, message)

    def _kick(self) -> None:
        if self.watchdog is not None:
            self.watchdog.kick(self._clock())

    def _queue(self, cmd: VelocityCommand, out: PipelineOutput | None, frame: Frame | None) -> None:
        if self.latency_s == 0:  # takes effect now (whatever the stamps: NaN in a bad replay)
            self._send(cmd, out, frame)
            return
        now = self._clock()
        with self._lock:
            self._pending.append((now + self.latency_s, cmd, out, frame))
        for _, due_cmd, due_out, due_frame in self._due(now):
            self._send(due_cmd, due_out, due_frame)

    def _due(
        self, now: float
    ) -> list[tuple[float, VelocityCommand, PipelineOutput | None, Frame | None]]:
        due = []
        with self._lock:
            while self._pending and self._pending[0][0] <= now + _EPS_S:
                due.append(self._pending.pop(0))
        return due

    def _send(self, cmd: VelocityCommand, out: PipelineOutput | None, frame: Frame | None) -> None:
        with self._send_lock:
            if self.stopping:
                return
            self.sink.send(cmd, out, frame)
            self.command = cmd

    def _no_frame(self, now: float) -> None:
        """The watchdog expired: a zero STOPPED command saying why (warned when that changes)."""
        timeout = self.no_frame_timeout_s
        old = self._last_old
        if old is not None and now - old[1] <= timeout:
            reason = (
                f"frames arrive on {self.where} but are stale: {old[0]:.2f} s old when picked "
                f"up, more than max_frame_age_s {self.max_frame_age_s:g} s, so they are "
                "dropped; are the camera's and this computer's clocks in step (NTP, chrony)?"
            )
        else:
            reason = f"no frame for {timeout:g} s on {self.where}"
        if self._stale is None or self._stale.split(":")[0] != reason.split(":")[0]:
            self._say("warn", f"{reason} -> zero velocity")
        self._stale = reason
        zero = VelocityCommand.zero(self._stamp_now(), CommandStatus.STOPPED, reason)
        self._send(zero, None, None)
