"""The logic both ROS nodes share, with no ROS import: newest-frame slot, worker, watchdog.

A node (``trailnav ros`` over rospy, ``trailnav ros2`` over rclpy) is a transport: it hands
every received image message to :meth:`NodeCore.offer` and publishes what the core gives it
through :class:`Transport`. The core keeps only the newest message (frames that arrive while one
is processed replace each other, never queue), drops frames older than ``max_frame_age_s`` when
the worker picks them up, decodes them (``sensor_msgs/Image`` rgb8 / bgr8 / mono8, or
``CompressedImage``: the field names are the same in ROS 1 and ROS 2), runs the
:class:`~trailnav.navigation.pipeline.NavigationPipeline` and publishes its command. Its
watchdog, called by the transport's timer, publishes a zero command whenever no frame has been
processed for ``watchdog_s``, saying whether no frame arrived or frames arrive but are stale (and
by how much: usually the camera's and the computer's clocks disagree). A message that cannot be
decoded gives a zero command with the reason; the node stays up.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, Protocol

from trailnav.errors import TrailnavError
from trailnav.io.images import decode_compressed, decode_ros_image
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.types import CommandStatus, Frame, VelocityCommand

__all__ = ["NodeCore", "Transport", "status_dict"]


class Transport(Protocol):
    """What a ROS client library gives the core."""

    def now(self) -> float:
        """The node's clock (ROS time), seconds."""
        ...

    def ok(self) -> bool:
        """False once the node is shutting down."""
        ...

    def log(self, level: str, message: str) -> None:
        """Log at ``debug``, ``info``, ``warn``, ``error`` or ``fatal``."""
        ...

    def publish(
        self, cmd: VelocityCommand, status: dict[str, Any], detail: tuple[Any, Any] | None
    ) -> None:
        """Publish the command, the status and (``detail``: image, pipeline output) overlay."""
        ...


def status_dict(
    cmd: VelocityCommand, processed: int, dropped_old: int, out: PipelineOutput | None
) -> dict[str, Any]:
    """The JSON status published beside every command."""
    status: dict[str, Any] = {
        "stamp": cmd.stamp,
        "status": cmd.status.value,
        "reason": cmd.reason,
        "vx": cmd.vx,
        "vy": cmd.vy,
        "yaw_rate": cmd.yaw_rate,
        "processed": processed,
        "dropped_old": dropped_old,
    }
    if out is not None:
        status["segment_ms"] = round(out.segment_ms, 2)
        status["plan_ms"] = round(out.plan_ms, 3)
    return status


class NodeCore:
    """Newest-frame slot, worker thread and watchdog between a transport and the pipeline.

    Args:
        pipeline: the navigation pipeline (model loaded).
        transport: the node's clock, logger and publishers.
        image_topic: for messages and logs.
        compressed: messages are ``CompressedImage``.
        watchdog_s: no frame processed for this long -> zero command, repeated.
        max_frame_age_s: frames older than this when processing starts are dropped.
    """

    def __init__(
        self,
        pipeline: NavigationPipeline,
        transport: Transport,
        *,
        image_topic: str,
        compressed: bool,
        watchdog_s: float,
        max_frame_age_s: float,
    ) -> None:
        self.pipeline = pipeline
        self.transport = transport
        self.image_topic = image_topic
        self.compressed = compressed
        self.watchdog_s = watchdog_s
        self.max_frame_age_s = max_frame_age_s
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._newest: tuple[Any, float, float] | None = None
        self._last_processed = time.monotonic()
        self._stale: str | None = None  # the watchdog's reason while it is zeroing
        self._last_old: tuple[float, float] | None = None  # (age s, monotonic) of a dropped frame
        self.stopping = False
        self.processed = 0
        self.dropped_old = 0
        self._worker = threading.Thread(target=self._loop, name="trailnav-worker", daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------------ input
    def offer(self, msg: Any, stamp_s: float) -> None:
        """A received message with its header stamp (0: none): the newest replaces the rest."""
        with self._lock:
            self._newest = (msg, stamp_s, time.monotonic())
        self._wake.set()

    def watchdog(self) -> None:
        """Zero command when no frame was processed for ``watchdog_s`` (the transport's timer)."""
        now = time.monotonic()
        if now - self._last_processed <= self.watchdog_s:
            return
        old = self._last_old
        if old is not None and now - old[1] <= self.watchdog_s:
            reason = (
                f"frames arrive on {self.image_topic} but are stale: {old[0]:.2f} s old when "
                f"picked up, more than max_frame_age_s {self.max_frame_age_s:g} s, so they are "
                "dropped; are the camera's and this computer's clocks in step (NTP, chrony)?"
            )
        else:
            reason = f"no frame for {self.watchdog_s} s on {self.image_topic}"
        if self._stale is None or self._stale.split(":")[0] != reason.split(":")[0]:
            self.transport.log("warn", f"trailnav: {reason} -> zero velocity")
        self._stale = reason
        self.publish(VelocityCommand.zero(self.transport.now(), CommandStatus.STOPPED, reason))

    def publish(
        self, cmd: VelocityCommand, out: PipelineOutput | None = None, img: Any = None
    ) -> None:
        """Publish ``cmd`` with its status (nothing once :meth:`stop_publishing` was called)."""
        if self.stopping:
            return
        status = status_dict(cmd, self.processed, self.dropped_old, out)
        self.transport.publish(cmd, status, (img, out) if out is not None else None)

    def final_zero(self, reason: str) -> None:
        """Publish the last command, a zero with ``reason``; nothing is published after it."""
        self.publish(VelocityCommand.zero(self.transport.now(), CommandStatus.STOPPED, reason))
        self.stopping = True

    # ------------------------------------------------------------------------ worker
    def _loop(self) -> None:
        while self.transport.ok() and not self.stopping:
            if not self._wake.wait(timeout=0.1):
                continue
            with self._lock:
                item, self._newest = self._newest, None
                self._wake.clear()
            if item is None:
                continue
            try:
                self._process(*item)
            except Exception as err:  # fail safe: never leave the last command running
                reason = f"internal error: {err!r}"
                try:
                    now = self.transport.now()
                    self.publish(VelocityCommand.zero(now, CommandStatus.FAULT, reason))
                    self.transport.log(
                        "error", f"trailnav: unexpected error on a frame: {err!r} -> zero velocity"
                    )
                except Exception as again:  # the worker must survive its own error path
                    print(f"trailnav: {reason}; then {again!r}", file=sys.stderr, flush=True)

    def _process(self, msg: Any, stamp: float, received_mono: float) -> None:
        now = self.transport.now()
        if not stamp > 0.0:
            stamp = now - (time.monotonic() - received_mono)
        age = now - stamp
        if age > self.max_frame_age_s:
            self.dropped_old += 1
            self._last_old = (age, time.monotonic())
            self.transport.log("debug", f"trailnav: dropped a frame {age:.3f} s old")
            return
        where = self.image_topic
        try:
            if self.compressed:
                img = decode_compressed(bytes(msg.data), where)
            else:
                img = decode_ros_image(
                    msg.encoding, msg.height, msg.width, msg.step, bytes(msg.data), where
                )
        except TrailnavError as err:
            self.transport.log("warn", f"trailnav: {err} -> zero velocity")
            self._last_processed = time.monotonic()
            self.publish(VelocityCommand.zero(stamp, CommandStatus.FAULT, str(err)))
            return
        out = self.pipeline.step(Frame(img, stamp, self.processed))
        self.processed += 1
        self._last_processed = time.monotonic()
        if self._stale is not None:
            self.transport.log("info", "trailnav: frames are back")
            self._stale = None
        self.publish(out.command, out, img)
