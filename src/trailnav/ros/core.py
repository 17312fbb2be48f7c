"""The logic both ROS nodes share, with no ROS import: newest-frame slot, worker, the driver.

A node (``trailnav ros`` over rospy, ``trailnav ros2`` over rclpy) is a transport: it hands
every received image message to :meth:`NodeCore.offer` and publishes what the core gives it
through :class:`Transport`. The core is the frame source and the command sink of the
:class:`~trailnav.navigation.driver.Driver` that ``trailnav run`` and the closed-loop simulator
step too: the driver admits frames (those stamped further ahead of the node's clock than
``max_clock_skew_s`` are a clock fault, refused with a zero command that says how far ahead;
those older than ``max_frame_age_s`` when the worker picks them up are dropped), runs the
:class:`~trailnav.navigation.pipeline.NavigationPipeline` and, through its watchdog (called by
the transport's timer), publishes a zero command whenever no frame has been processed for
``no_frame_timeout_s``, saying whether no frame arrived or frames arrive but are stale (and by
how much: usually the camera's and the computer's clocks disagree).

The core keeps only the newest message (frames that arrive while one is processed replace each
other, never queue) and decodes it (``sensor_msgs/Image`` rgb8 / bgr8 / mono8, or
``CompressedImage``: the field names are the same in ROS 1 and ROS 2); a message that cannot be
decoded gives a zero command with the reason, and the node stays up. The watchdog never fails
silently: an error of its own (or, in the ROS 1 node, a timer that stops looking) publishes a
zero command with the reason, logs it and stops the node with :data:`EXIT_FAULT`
(:meth:`NodeCore.fail`). CameraInfo, the camera's TF mounting and odometry refine the configured
model (:class:`~trailnav.ros.inputs.NodeInputs`).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from trailnav.config import parse_intent
from trailnav.errors import ConfigError, TrailnavError
from trailnav.io.images import decode_compressed, decode_ros_image
from trailnav.navigation.driver import Driver
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.ros.config import NodeConfig
from trailnav.ros.inputs import NodeInputs
from trailnav.ros.status import Transport, as_array, status_dict
from trailnav.segmentation.backends import load_segmenter
from trailnav.types import BodyMotion, CommandStatus, Frame, VelocityCommand

__all__ = [
    "EXIT_FAULT",
    "NodeCore",
    "Transport",
    "node_core",
    "node_pipeline",
    "node_topics",
    "started_line",
    "status_dict",
]

# The exit status of a node stopped by a fault it cannot run on with (its watchdog failed).
EXIT_FAULT = 4
# A watchdog that has not looked for this long beyond no_frame_timeout_s is taken as stopped.
WATCHDOG_STALL_S = 2.0


def node_pipeline(cfg: NodeConfig) -> tuple[NavigationPipeline, str]:
    """The pipeline ``cfg`` asks for (its model loaded) and a line saying what runs it.

    Raises:
        TrailnavError: the model or a provider cannot be loaded, or the navigation config is bad.
    """
    n = cfg.inference_threads
    segmenter = load_segmenter(cfg.model, cfg.providers, n)
    pipeline = NavigationPipeline(
        segmenter, cfg.navigation, segment_time_limit_s=cfg.segment_time_limit_s
    )
    threads = "ONNX Runtime's default threads" if n is None else f"{n} thread{'s' * (n != 1)}"
    line = f"trailnav: {segmenter.path.name} on {', '.join(segmenter.providers)}, {threads}"
    return pipeline, line


def node_topics(cfg: NodeConfig) -> dict[str, str]:
    """The topic names of ``cfg`` by setting (camera_info and odometry: "" when not used)."""
    return {
        "image_topic": cfg.image_topic,
        "cmd_topic": cfg.cmd_topic,
        "overlay_topic": cfg.overlay_topic,
        "status_topic": cfg.status_topic,
        "branch_topic": cfg.branch_topic,
        "camera_info_topic": cfg.resolved_camera_info_topic or "",
        "odom_topic": cfg.odom_topic,
    }


def started_line(cfg: NodeConfig, command_type: str) -> str:
    """The line a node logs once it runs: its topics, message types and timing."""
    image_type = "CompressedImage" if cfg.subscribes_compressed else "Image"
    return (
        f"trailnav: {cfg.image_topic} ({image_type}) -> {cfg.cmd_topic} ({command_type}); "
        f"no frame timeout {cfg.no_frame_timeout_s:.2f} s, segmentation time limit "
        f"{cfg.segment_time_limit_s:.2f} s, max frame age {cfg.max_frame_age_s:.2f} s"
    )


def node_core(
    pipeline: NavigationPipeline,
    transport: Transport,
    cfg: NodeConfig,
    on_fail: Callable[[str], None] | None = None,
) -> NodeCore:
    """The core of a node configured by ``cfg`` (either node's configuration)."""
    return NodeCore(
        pipeline,
        transport,
        image_topic=cfg.image_topic,
        compressed=cfg.subscribes_compressed,
        no_frame_timeout_s=cfg.no_frame_timeout_s,
        max_frame_age_s=cfg.max_frame_age_s,
        max_clock_skew_s=cfg.max_clock_skew_s,
        camera_info_topic=cfg.resolved_camera_info_topic,
        odom_topic=cfg.odom_topic or None,
        odom_timeout_s=cfg.odom_timeout_s,
        base_height_m=cfg.base_height_m,
        branch_topic=cfg.branch_topic,
        on_fail=on_fail,
    )


class NodeCore(NodeInputs):
    """Newest-frame slot and worker thread between a transport and the driver.

    Args:
        pipeline: the navigation pipeline (model loaded).
        transport: the node's clock, logger and publishers.
        image_topic: for messages and logs.
        compressed: messages are ``CompressedImage``.
        no_frame_timeout_s: no frame processed for this long -> zero command, repeated.
        max_frame_age_s: frames older than this when processing starts are dropped.
        max_clock_skew_s: frames stamped further ahead of the node's clock are refused.
        camera_info_topic: where CameraInfo comes from (None: not subscribed, no warning).
        odom_topic: where odometry comes from (None: the last command is the motion).
        odom_timeout_s: odometry older than this is not used.
        base_height_m: height of the TF base frame's origin above the ground.
        branch_topic: where the intent at forks comes from (for messages and logs).
        on_fail: called with the reason when the node cannot go on (:meth:`fail`); it stops
            the node (a zero command, then a non-zero exit). None: :meth:`fail` publishes the
            final zero itself.
    """

    def __init__(
        self,
        pipeline: NavigationPipeline,
        transport: Transport,
        *,
        image_topic: str,
        compressed: bool,
        no_frame_timeout_s: float,
        max_frame_age_s: float,
        max_clock_skew_s: float = 0.1,
        camera_info_topic: str | None = None,
        odom_topic: str | None = None,
        odom_timeout_s: float = 0.5,
        base_height_m: float = 0.0,
        branch_topic: str = "",
        on_fail: Callable[[str], None] | None = None,
    ) -> None:
        super().__init__(
            transport,
            pipeline.camera,
            camera_info_topic=camera_info_topic,
            odom_topic=odom_topic,
            odom_timeout_s=odom_timeout_s,
            base_height_m=base_height_m,
        )
        self.pipeline = pipeline
        self.branch_topic = branch_topic
        self._branch: str | None = None  # an intent received, applied before the next frame
        self.image_topic = image_topic
        self.compressed = compressed
        self.no_frame_timeout_s = no_frame_timeout_s
        self.on_fail = on_fail
        self.failure: str | None = None  # why the node cannot go on (set once, by fail())
        self.last_look = time.monotonic()  # when the watchdog last looked
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._newest: tuple[Any, float, float] | None = None
        self._received_mono = 0.0  # when the frame being processed arrived (monotonic)
        self._motion_source = "command"
        self.replaced = 0  # frames a newer one replaced before the worker picked them up
        self.received = 0  # frames offered by the transport
        self.lost: int | None = None  # lost on the way (None: the transport cannot tell)
        self.driver = Driver(
            pipeline,
            self,
            source=self,
            clock=time.monotonic,
            stamp_clock=self._now,
            no_frame_timeout_s=no_frame_timeout_s,
            max_frame_age_s=max_frame_age_s,
            max_clock_skew_s=max_clock_skew_s,
            where=image_topic,
            log=lambda level, message: self.transport.log(level, f"trailnav: {message}"),
        )
        self._worker = threading.Thread(target=self._loop, name="trailnav-worker", daemon=True)
        self._worker.start()

    @property
    def stopping(self) -> bool:
        """True once the final zero went out (or is going): nothing is published after it."""
        return self.driver.stopping

    @stopping.setter
    def stopping(self, value: bool) -> None:
        self.driver.stopping = value

    @property
    def processed(self) -> int:
        """Frames run through the pipeline."""
        return self.driver.processed

    @property
    def dropped_old(self) -> int:
        """Frames dropped as older than ``max_frame_age_s``."""
        return self.driver.dropped_old

    # ------------------------------------------------------------------------ input
    def offer(self, msg: Any, stamp_s: float) -> None:
        """A received message with its header stamp (0: none): the newest replaces the rest."""
        self.image_frame = str(getattr(getattr(msg, "header", None), "frame_id", "") or "")
        with self._lock:
            self.received += 1
            if self._newest is not None:
                self.replaced += 1
            self._newest = (msg, stamp_s, time.monotonic())
        self._wake.set()

    def branch_message(self, msg: Any) -> None:
        """A ``std_msgs/String`` on the branch topic: the intent at forks from the next frame.

        An intent that does not parse is logged (naming the topic and what was expected) and
        the one in force is kept.
        """
        text = str(getattr(msg, "data", msg))
        try:
            parse_intent(text, self.branch_topic or "branch")
        except ConfigError as err:
            kept = self.pipeline.planner.forks.intent.text
            self.transport.log("warn", f"trailnav: {err}; the intent stays {kept!r}")
            return
        with self._lock:
            self._branch = text
        self.transport.log("info", f"trailnav: intent at forks {text!r} from the next frame")

    # ------------------------------------------------------------------------ frame source
    def poll(self) -> Frame | None:
        """The newest message as a frame (waits up to 0.1 s); None when none came or refused."""
        if not self._wake.wait(timeout=0.1):
            return None
        with self._lock:
            item, self._newest = self._newest, None
            branch, self._branch = self._branch, None
            self._wake.clear()
        if branch is not None:  # set here, in the worker, between two frames
            self.pipeline.planner.set_branch(branch, self.branch_topic or "branch")
        if item is None:
            return None
        msg, stamp, received_mono = item
        if not stamp > 0.0:
            stamp = self.transport.now() - (time.monotonic() - received_mono)
        if not self.driver.admit(stamp):
            return None
        where = self.image_topic
        try:
            data = as_array(msg.data)
            if self.compressed:
                img = decode_compressed(data, where)
            else:
                img = decode_ros_image(msg.encoding, msg.height, msg.width, msg.step, data, where)
        except TrailnavError as err:
            self.transport.log("warn", f"trailnav: {err} -> zero velocity")
            self.driver.refuse(stamp, str(err))
            return None
        self.apply_camera(self.pipeline)
        reason = self.size_fault(img, where)
        if reason is not None:
            self.warn_once(f"size-{img.shape[:2]}", f"trailnav: {reason} -> zero velocity")
            self.driver.refuse(stamp, reason)  # ramps up again after
            return None
        self._received_mono = received_mono
        return Frame(img, stamp, self.processed)

    def motion(self) -> BodyMotion | None:
        """Odometry's motion for the filter (None: the last command)."""
        motion, self._motion_source = self.body_motion()
        return motion

    # ------------------------------------------------------------------------ command sink
    def send(
        self, command: VelocityCommand, output: PipelineOutput | None, frame: Frame | None
    ) -> None:
        """Publish ``command`` with its status (and, for a frame's, the overlay's inputs)."""
        sources = None
        if output is not None:
            # the node's own share of the latency: the frame's arrival to this publication
            node_ms = round(1e3 * (time.monotonic() - self._received_mono), 2)
            sources = {"node_ms": node_ms, **self.sources(self._motion_source)}
        status = status_dict(
            command,
            self.processed,
            self.dropped_old,
            output,
            sources,
            self.replaced,
            self.received,
            self.lost,
        )
        detail = (frame.image, output) if output is not None and frame is not None else None
        self.transport.publish(command, status, detail)

    # ------------------------------------------------------------------------ watchdog, stop
    def watchdog(self) -> None:
        """The transport's timer: zero command when no frame was processed for the timeout.

        Never raises: an error of its own is a fault the node cannot run with (:meth:`fail`).
        """
        self.last_look = time.monotonic()
        try:
            self.driver.check()
        except Exception as err:  # fail safe: no node without its watchdog
            self.fail(f"the watchdog failed: {err!r}")

    def watchdog_stalled(self, now_s: float | None = None) -> str | None:
        """Why the watchdog has stopped looking (None: it looks), for a node's own check."""
        now = time.monotonic() if now_s is None else now_s
        idle = now - self.last_look
        if idle > self.no_frame_timeout_s + WATCHDOG_STALL_S:
            return f"the watchdog has not looked for {idle:.1f} s"
        return None

    def fail(self, reason: str) -> None:
        """The node cannot go on (``reason``): log it, zero command, stop the node.

        ``on_fail`` stops the node (which publishes the final zero and exits with
        :data:`EXIT_FAULT`); without it the final zero is published here. Only the first call
        counts; nothing is published after the zero.
        """
        with self._lock:
            if self.failure is not None:
                return
            self.failure = reason
        try:
            self.transport.log("fatal", f"trailnav: {reason} -> zero velocity, shutting down")
        except Exception as err:  # the log must not keep the zero from going out
            print(f"trailnav: {reason}; logging failed: {err!r}", file=sys.stderr, flush=True)
        try:
            if self.on_fail is not None:
                self.on_fail(reason)
            else:
                self.final_zero(reason, CommandStatus.FAULT)
        except Exception as err:
            print(f"trailnav: {reason}; then {err!r}", file=sys.stderr, flush=True)
            self.final_zero(reason, CommandStatus.FAULT)  # at least the zero, if not yet sent

    def final_zero(self, reason: str, status: CommandStatus = CommandStatus.STOPPED) -> None:
        """Publish the last command, a zero with ``reason``; nothing is published after it.

        A frame's command being published on the worker meanwhile goes out first, not after.
        """
        self.driver.final_zero(reason, status)

    def _now(self) -> float:
        """The node's clock; the computer's where the transport's fails (a zero must go out)."""
        try:
            return self.transport.now()
        except Exception:
            return time.time()

    # ------------------------------------------------------------------------ worker
    def _loop(self) -> None:
        while self.transport.ok() and not self.stopping:
            try:
                self.driver.poll()
            except Exception as err:  # fail safe: never leave the last command running
                reason = f"internal error: {err!r}"
                try:
                    self.driver.zero(reason)
                    self.transport.log(
                        "error", f"trailnav: unexpected error on a frame: {err!r} -> zero velocity"
                    )
                except Exception as again:  # the worker must survive its own error path
                    print(f"trailnav: {reason}; then {again!r}", file=sys.stderr, flush=True)
