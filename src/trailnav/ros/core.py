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
decoded gives a zero command with the reason; the node stays up. A frame stamped further ahead
of the node's clock than ``max_clock_skew_s`` is a clock fault, not a fresh frame: it is refused
with a zero command that says how far ahead it is. The watchdog never fails silently: an error
of its own (or, in the ROS 1 node, a timer that stops looking) publishes a zero command with the
reason, logs it and stops the node with :data:`EXIT_FAULT` (:meth:`NodeCore.fail`).

What the robot already publishes refines the configured model: :meth:`NodeCore.camera_info`
(``sensor_msgs/CameraInfo``) sets the intrinsics and the image size every frame must have (a
frame of another size gets a zero command that says so; a calibration that is no real camera's,
:func:`~trailnav.camera.check_intrinsics`, is refused once with a warning naming the value, the
status says so and the camera in use is kept), :meth:`NodeCore.camera_mount` (TF)
the camera's height, pitch and roll, and :meth:`NodeCore.odometry` (``nav_msgs/Odometry``) the
body's motion for the path filter. Until they arrive, the configured camera and the last
command stand in, with a warning. The worker applies a new camera between frames, never during
one.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from trailnav.camera import Camera, MountPose, check_intrinsics, mount_from_transform
from trailnav.errors import TrailnavError
from trailnav.io.images import decode_compressed, decode_ros_image
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.navigation.watchdog import Watchdog
from trailnav.ros.config import NodeConfig
from trailnav.ros.status import Transport, as_array, same_mount, status_dict
from trailnav.segmentation.backends import load_segmenter
from trailnav.types import BodyMotion, CommandStatus, Frame, VelocityCommand

__all__ = ["EXIT_FAULT", "NodeCore", "Transport", "node_core", "node_pipeline", "status_dict"]

# The exit status of a node stopped by a fault it cannot run on with (its watchdog failed).
EXIT_FAULT = 4
# A watchdog that has not looked for this long beyond watchdog_s is taken as stopped.
WATCHDOG_STALL_S = 2.0


def node_pipeline(cfg: NodeConfig) -> tuple[NavigationPipeline, str]:
    """The pipeline ``cfg`` asks for (its model loaded) and a line saying what runs it.

    Raises:
        TrailnavError: the model or a provider cannot be loaded, or the navigation config is bad.
    """
    n = cfg.inference_threads
    segmenter = load_segmenter(cfg.model, cfg.providers, n)
    pipeline = NavigationPipeline(segmenter, cfg.navigation, watchdog_s=cfg.watchdog_s)
    threads = "ONNX Runtime's default threads" if n is None else f"{n} thread{'s' * (n != 1)}"
    line = f"trailnav: {segmenter.path.name} on {', '.join(segmenter.providers)}, {threads}"
    return pipeline, line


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
        watchdog_s=cfg.watchdog_s,
        max_frame_age_s=cfg.max_frame_age_s,
        max_clock_skew_s=cfg.max_clock_skew_s,
        camera_info_topic=cfg.resolved_camera_info_topic,
        odom_topic=cfg.odom_topic or None,
        odom_timeout_s=cfg.odom_timeout_s,
        base_height_m=cfg.base_height_m,
        on_fail=on_fail,
    )


class NodeCore:
    """Newest-frame slot, worker thread and watchdog between a transport and the pipeline.

    Args:
        pipeline: the navigation pipeline (model loaded).
        transport: the node's clock, logger and publishers.
        image_topic: for messages and logs.
        compressed: messages are ``CompressedImage``.
        watchdog_s: no frame processed for this long -> zero command, repeated.
        max_frame_age_s: frames older than this when processing starts are dropped.
        max_clock_skew_s: frames stamped further ahead of the node's clock are refused.
        camera_info_topic: where CameraInfo comes from (None: not subscribed, no warning).
        odom_topic: where odometry comes from (None: the last command is the motion).
        odom_timeout_s: odometry older than this is not used.
        base_height_m: height of the TF base frame's origin above the ground.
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
        watchdog_s: float,
        max_frame_age_s: float,
        max_clock_skew_s: float = 0.1,
        camera_info_topic: str | None = None,
        odom_topic: str | None = None,
        odom_timeout_s: float = 0.5,
        base_height_m: float = 0.0,
        on_fail: Callable[[str], None] | None = None,
    ) -> None:
        self.pipeline = pipeline
        self.transport = transport
        self.image_topic = image_topic
        self.compressed = compressed
        self.watchdog_s = watchdog_s
        self._watchdog = Watchdog(watchdog_s, now_s=time.monotonic())
        self.max_frame_age_s = max_frame_age_s
        self.max_clock_skew_s = max_clock_skew_s
        self.on_fail = on_fail
        self.failure: str | None = None  # why the node cannot go on (set once, by fail())
        self.last_look = time.monotonic()  # when the watchdog last looked
        self._ahead: str | None = None  # the clock fault's reason while frames are ahead
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._newest: tuple[Any, float, float] | None = None
        self._stale: str | None = None  # the watchdog's reason while it is zeroing
        self._last_old: tuple[float, float] | None = None  # (age s, monotonic) of a dropped frame
        self.camera_info_topic = camera_info_topic
        self.odom_topic = odom_topic
        self.odom_timeout_s = odom_timeout_s
        self.base_height_m = base_height_m
        self._configured = pipeline.camera
        # (width, height, fx, fy, cx, cy) from CameraInfo; the mounting from TF; what they built
        self._intrinsics: tuple[int, int, float, float, float, float] | None = None
        self._info_refused: tuple[tuple[float, ...], str] | None = None  # (values, why)
        self._mount: MountPose | None = None
        self._camera_changed = False
        # what the pipeline measures with now (set by the worker, between frames)
        self._applied: tuple[tuple[int, int, float, float, float, float] | None, MountPose | None]
        self._applied = (None, None)
        self._warned: set[str] = set()
        self._odom: tuple[BodyMotion, float] | None = None  # (motion, monotonic receive time)
        self._odom_lost = False
        self.image_frame = ""  # the frame_id of the latest image: TF looks the camera up by it
        self.stopping = False
        # Held while a command goes out: the worker's command cannot follow the final zero.
        self._publish_lock = threading.Lock()
        self.processed = 0
        self.dropped_old = 0
        self.replaced = 0  # frames a newer one replaced before the worker picked them up
        self.received = 0  # frames offered by the transport
        self.lost: int | None = None  # lost on the way (None: the transport cannot tell)
        self._worker = threading.Thread(target=self._loop, name="trailnav-worker", daemon=True)
        self._worker.start()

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

    def camera_info(
        self, width: int, height: int, k: Any, frame_id: str = "", distortion: Any = ()
    ) -> None:
        """A CameraInfo: its image size and intrinsics (row-major 3x3 ``k``) from now on.

        An uncalibrated camera (``k`` all zero), a malformed message or a calibration that is
        no real camera's (:func:`~trailnav.camera.check_intrinsics`: field of view, aspect,
        principal point, image size; or a camera that, mounted as it is, sees no ground) is
        refused with one warning per kind of fault, before anything is taken; the camera in
        use is kept and each status says ``camera_info_refused`` (why) until a good one comes.
        """
        where = self.camera_info_topic or "camera_info"
        try:
            kk = [float(v) for v in k]
            fx, cx, fy, cy = kk[0], kk[2], kk[4], kk[5]
            w, h = int(width), int(height)
        except (TypeError, ValueError, IndexError, OverflowError) as err:
            self._refuse_info((), "info-bad", f"{where}: unreadable CameraInfo ({err})")
            return
        intr = (w, h, fx, fy, cx, cy)
        if intr == self._intrinsics or (
            self._info_refused is not None and self._info_refused[0] == intr
        ):
            return
        if not any(kk):
            self._refuse_info(
                intr,
                "info-uncal",
                f"{where}: CameraInfo {w}x{h} with K all zero: the camera is not calibrated",
            )
            return
        try:
            check_intrinsics(w, h, fx, fy, cx, cy)
            self._camera(intr, self._mount)  # e.g. a mounting that then sees no ground
        except TrailnavError as err:
            field = str(err).split(":")[0]
            self._refuse_info(intr, f"info-{field}", f"{where}: CameraInfo {w}x{h} refused: {err}")
            return
        if any(abs(float(d)) > 0.05 for d in distortion):
            coeffs = [round(float(d), 3) for d in distortion]
            self.warn_once(
                "info-dist",
                f"trailnav: {where}: the lens distortion {coeffs} is not corrected; use the "
                "rectified image (image_rect) where there is one",
            )
        with self._lock:
            self._intrinsics = intr
            self._info_refused = None
            self._camera_changed = True
        self.transport.log(
            "info",
            f"trailnav: camera from {where}{f' ({frame_id})' if frame_id else ''}: {w}x{h}, "
            f"fx {fx:.1f}, fy {fy:.1f}, cx {cx:.1f}, cy {cy:.1f}",
        )

    def _refuse_info(self, values: tuple[float, ...], key: str, reason: str) -> None:
        """A CameraInfo refused for ``reason``: warn once per ``key``, keep the camera in use."""
        with self._lock:
            self._info_refused = (values, reason)
        keeps = "the CameraInfo's before" if self._intrinsics is not None else "the configured"
        self.warn_once(key, f"trailnav: {reason}; measuring with {keeps} camera")

    def camera_mount(self, pose: MountPose, source: str) -> None:
        """The camera's mounting (from TF): height, pitch and roll from now on."""
        old = self._mount
        if old is not None and same_mount(old, pose):
            return
        if abs(pose.yaw_rad) > 0.05 or abs(pose.left_m) > 0.05:
            self.warn_once(
                "mount-yaw",
                f"trailnav: {source}: the camera is turned {pose.yaw_rad:.2f} rad and "
                f"{pose.left_m:.2f} m to the left of the body axis; trailnav assumes it looks "
                "straight ahead",
            )
        with self._lock:
            self._mount = pose
            self._camera_changed = True
        self.transport.log(
            "info",
            f"trailnav: camera mounting from {source}: {pose.height_m + self.base_height_m:.3f} m "
            f"above the ground, pitch {pose.pitch_rad:.3f} rad, roll {pose.roll_rad:.3f} rad, "
            f"{pose.forward_m:.3f} m ahead",
        )

    def mount_from_tf(self, lookup: Callable[[str, str], Any], base_frame: str) -> None:
        """The camera's mounting from TF, ``base_frame`` -> the latest image's frame.

        ``lookup(target, source)`` is the client library's latest transform (with
        ``translation`` and ``rotation``); until it has one, the configured mounting stays.
        """
        frame = self.image_frame
        if not frame:
            return
        try:
            tr = lookup(base_frame, frame)
        except Exception as err:  # tf2's lookup, connectivity and extrapolation errors
            self.warn_once(
                "tf",
                f"trailnav: no TF {base_frame} -> {frame} yet ({type(err).__name__}): the "
                "camera's mounting comes from the configuration until there is",
            )
            return
        t, q = tr.translation, tr.rotation
        try:
            pose = mount_from_transform([t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
        except TrailnavError as err:
            self.warn_once("tf-bad", f"trailnav: TF {base_frame} -> {frame}: {err}")
            return
        self.camera_mount(pose, f"TF {base_frame} -> {frame}")

    def odometry(self, vx_m_s: float, vy_m_s: float, yaw_rate_rad_s: float) -> None:
        """The body's velocity (body frame) from odometry; the filter's motion from now on."""
        vals = (float(vx_m_s), float(vy_m_s), float(yaw_rate_rad_s))
        if not all(v == v and abs(v) < 1e6 for v in vals):  # NaN or absurd: not a motion
            self.warn_once("odom-bad", f"trailnav: {self.odom_topic}: non-finite twist {vals}")
            return
        self._odom = (BodyMotion(*vals), time.monotonic())

    def warn_once(self, key: str, message: str) -> None:
        """Log ``message`` as a warning the first time ``key`` comes up."""
        if key not in self._warned:
            self._warned.add(key)
            self.transport.log("warn", message)

    def _camera(
        self, intr: tuple[int, int, float, float, float, float] | None, m: MountPose | None
    ) -> Camera:
        """The configured camera with CameraInfo's intrinsics and TF's mounting, where known."""
        cam = self._configured
        if intr is not None:
            cam = cam.with_intrinsics(*intr)
        if m is not None:
            cam = replace(
                cam.with_pose(m.height_m + self.base_height_m, m.pitch_rad, m.roll_rad),
                forward_offset_m=m.forward_m,
            )
        return cam

    def _motion(self) -> tuple[BodyMotion | None, str]:
        if self.odom_topic is None:
            return None, "command"
        odom = self._odom
        age = time.monotonic() - odom[1] if odom is not None else math.inf
        if age <= self.odom_timeout_s:
            if self._odom_lost:
                self.transport.log("info", f"trailnav: odometry on {self.odom_topic} is back")
                self._odom_lost = False
            return odom[0] if odom is not None else None, "odometry"
        if not self._odom_lost:
            what = "no odometry yet" if odom is None else f"odometry {age:.2f} s old"
            self.transport.log(
                "warn",
                f"trailnav: {what} on {self.odom_topic} (timeout {self.odom_timeout_s:g} s); "
                "the filter uses the last command as the motion",
            )
            self._odom_lost = True
        return None, "command"

    def _sources(self, motion: str) -> dict[str, Any]:
        sources = {
            "camera": "camera_info" if self._applied[0] is not None else "config",
            "mount": "tf" if self._applied[1] is not None else "config",
            "motion": motion,
        }
        refused = self._info_refused
        if refused is not None:
            sources["camera_info_refused"] = refused[1]
        return sources

    def watchdog(self) -> None:
        """Zero command when no frame was processed for ``watchdog_s`` (the transport's timer).

        Never raises: an error of its own is a fault the node cannot run with (:meth:`fail`).
        """
        self.last_look = time.monotonic()
        try:
            self._look()
        except Exception as err:  # fail safe: no node without its watchdog
            self.fail(f"the watchdog failed: {err!r}")

    def watchdog_stalled(self, now_s: float | None = None) -> str | None:
        """Why the watchdog has stopped looking (None: it looks), for a node's own check."""
        now = time.monotonic() if now_s is None else now_s
        idle = now - self.last_look
        if idle > self.watchdog_s + WATCHDOG_STALL_S:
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

    def _look(self) -> None:
        now = time.monotonic()
        if not self._watchdog.expired(now):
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
        self,
        cmd: VelocityCommand,
        out: PipelineOutput | None = None,
        img: Any = None,
        sources: dict[str, Any] | None = None,
    ) -> None:
        """Publish ``cmd`` with its status (nothing once :meth:`final_zero` was called)."""
        with self._publish_lock:
            self._publish(cmd, out, img, sources)

    def _publish(
        self,
        cmd: VelocityCommand,
        out: PipelineOutput | None,
        img: Any,
        sources: dict[str, Any] | None,
    ) -> None:
        if self.stopping:
            return
        status = status_dict(
            cmd,
            self.processed,
            self.dropped_old,
            out,
            sources,
            self.replaced,
            self.received,
            self.lost,
        )
        self.transport.publish(cmd, status, (img, out) if out is not None else None)

    def final_zero(self, reason: str, status: CommandStatus = CommandStatus.STOPPED) -> None:
        """Publish the last command, a zero with ``reason``; nothing is published after it.

        A frame's command being published on the worker meanwhile goes out first, not after.
        """
        with self._publish_lock:
            try:
                self._publish(VelocityCommand.zero(self._now(), status, reason), None, None, None)
            finally:
                self.stopping = True  # even when the transport failed: nothing after this

    def _now(self) -> float:
        """The node's clock; the computer's where the transport's fails (a zero must go out)."""
        try:
            return self.transport.now()
        except Exception:
            return time.time()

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

    def _refuse_ahead(self, ahead_s: float, stamp: float, now: float) -> None:
        """A frame stamped ``ahead_s`` ahead of the node's clock: a clock fault, a zero."""
        reason = (
            f"clock fault: a frame on {self.image_topic} is stamped {ahead_s:.2f} s ahead of "
            f"this computer's clock (more than max_clock_skew_s {self.max_clock_skew_s:g} s), "
            "so it is refused; are the camera's and this computer's clocks in step (NTP, "
            "chrony)?"
        )
        if self._ahead is None:
            self.transport.log("warn", f"trailnav: {reason} -> zero velocity")
        self._ahead = reason
        self._watchdog.kick(time.monotonic())
        self.publish(self.pipeline.planner.fault(now, reason))  # ramps up again after

    def _process(self, msg: Any, stamp: float, received_mono: float) -> None:
        now = self.transport.now()
        if not stamp > 0.0:
            stamp = now - (time.monotonic() - received_mono)
        age = now - stamp
        if -age > self.max_clock_skew_s:
            self._refuse_ahead(-age, stamp, now)
            return
        if self._ahead is not None:
            self.transport.log("info", "trailnav: frame stamps are in step with this clock again")
            self._ahead = None
        if age > self.max_frame_age_s:
            self.dropped_old += 1
            self._last_old = (age, time.monotonic())
            self.transport.log("debug", f"trailnav: dropped a frame {age:.3f} s old")
            return
        where = self.image_topic
        try:
            data = as_array(msg.data)
            if self.compressed:
                img = decode_compressed(data, where)
            else:
                img = decode_ros_image(msg.encoding, msg.height, msg.width, msg.step, data, where)
        except TrailnavError as err:
            self.transport.log("warn", f"trailnav: {err} -> zero velocity")
            self._watchdog.kick(time.monotonic())
            self.publish(VelocityCommand.zero(stamp, CommandStatus.FAULT, str(err)))
            return
        with self._lock:
            changed, self._camera_changed = self._camera_changed, False
            wanted = (self._intrinsics, self._mount)
        if changed:
            try:
                self.pipeline.set_camera(self._camera(*wanted))
                self._applied = wanted
            except TrailnavError as err:  # e.g. a mounting that looks above the horizon
                self.transport.log("error", f"trailnav: {err}; keeping the camera in use")
        elif (
            self.camera_info_topic is not None
            and self._applied[0] is None
            and self._info_refused is None  # a refused one has said why
        ):
            self.warn_once(
                "info-none",
                f"trailnav: no CameraInfo on {self.camera_info_topic} yet: measuring with the "
                "configured camera (navigation.camera) until one arrives",
            )
        intr = self._applied[0]
        if intr is not None and (img.shape[1], img.shape[0]) != intr[:2]:
            reason = (
                f"{where}: image {img.shape[1]}x{img.shape[0]}, but "
                f"{self.camera_info_topic or 'camera_info'} says {intr[0]}x{intr[1]}: the "
                "intrinsics do not fit this image"
            )
            self.warn_once(f"size-{img.shape[:2]}", f"trailnav: {reason} -> zero velocity")
            self._watchdog.kick(time.monotonic())
            self.publish(self.pipeline.planner.fault(stamp, reason))  # ramps up again after
            return
        motion, motion_src = self._motion()
        out = self.pipeline.step(Frame(img, stamp, self.processed), motion)
        self.processed += 1
        self._watchdog.kick(time.monotonic())
        if self._stale is not None:
            self.transport.log("info", "trailnav: frames are back")
            self._stale = None
        # the node's own share of the latency: the frame's arrival to its command's publication
        node_ms = round(1e3 * (time.monotonic() - received_mono), 2)
        self.publish(out.command, out, img, {"node_ms": node_ms, **self._sources(motion_src)})
