"""What the robot publishes beside the images, for both ROS nodes (no ROS import).

:class:`NodeInputs` refines the configured model with what the robot already publishes:
:meth:`~NodeInputs.camera_info` (``sensor_msgs/CameraInfo``) sets the intrinsics and the image
size every frame must have (a frame of another size gets a zero command that says so; a
calibration that is no real camera's, :func:`~trailnav.camera.check_intrinsics`, is refused once
with a warning naming the value, the status says so and the camera in use is kept),
:meth:`~NodeInputs.camera_mount` (TF) the camera's height, pitch and roll, and
:meth:`~NodeInputs.odometry` (``nav_msgs/Odometry``) the body's motion for the path filter. Until
they arrive, the configured camera and the last command stand in, with a warning. The worker
applies a new camera between frames (:meth:`~NodeInputs.apply_camera`), never during one.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera, MountPose, check_intrinsics, mount_from_transform
from trailnav.errors import TrailnavError
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.ros.status import Transport, same_mount
from trailnav.types import BodyMotion

__all__ = ["NodeInputs"]

Intrinsics = tuple[int, int, float, float, float, float]  # width, height, fx, fy, cx, cy


class NodeInputs:
    """CameraInfo, the camera's TF mounting and odometry, as the node's worker uses them.

    Args:
        transport: the node's logger.
        configured: the camera of the configuration (``navigation.camera``).
        camera_info_topic: where CameraInfo comes from (None: not subscribed, no warning).
        odom_topic: where odometry comes from (None: the last command is the motion).
        odom_timeout_s: odometry older than this is not used.
        base_height_m: height of the TF base frame's origin above the ground.
    """

    def __init__(
        self,
        transport: Transport,
        configured: Camera,
        *,
        camera_info_topic: str | None = None,
        odom_topic: str | None = None,
        odom_timeout_s: float = 0.5,
        base_height_m: float = 0.0,
    ) -> None:
        self.transport = transport
        self.camera_info_topic = camera_info_topic
        self.odom_topic = odom_topic
        self.odom_timeout_s = odom_timeout_s
        self.base_height_m = base_height_m
        self._configured = configured
        self._inputs_lock = threading.Lock()
        # from CameraInfo; the mounting from TF; whether they changed since the worker looked
        self._intrinsics: Intrinsics | None = None
        self._info_refused: tuple[tuple[float, ...], str] | None = None  # (values, why)
        self._mount: MountPose | None = None
        self._camera_changed = False
        # what the pipeline measures with now (set by the worker, between frames)
        self._applied: tuple[Intrinsics | None, MountPose | None] = (None, None)
        self._warned: set[str] = set()
        self._odom: tuple[BodyMotion, float] | None = None  # (motion, monotonic receive time)
        self._odom_lost = False
        self.image_frame = ""  # the frame_id of the latest image: TF looks the camera up by it

    def warn_once(self, key: str, message: str) -> None:
        """Log ``message`` as a warning the first time ``key`` comes up."""
        if key not in self._warned:
            self._warned.add(key)
            self.transport.log("warn", message)

    # ------------------------------------------------------------------------ CameraInfo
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
        with self._inputs_lock:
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
        with self._inputs_lock:
            self._info_refused = (values, reason)
        keeps = "the CameraInfo's before" if self._intrinsics is not None else "the configured"
        self.warn_once(key, f"trailnav: {reason}; measuring with {keeps} camera")

    # ------------------------------------------------------------------------ TF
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
        with self._inputs_lock:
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

    # ------------------------------------------------------------------------ the worker's
    def _camera(self, intr: Intrinsics | None, m: MountPose | None) -> Camera:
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

    def apply_camera(self, pipeline: NavigationPipeline) -> None:
        """Measure with the camera CameraInfo and TF give, when it changed (between frames)."""
        with self._inputs_lock:
            changed, self._camera_changed = self._camera_changed, False
            wanted = (self._intrinsics, self._mount)
        if changed:
            try:
                pipeline.set_camera(self._camera(*wanted))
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

    def size_fault(self, img: npt.NDArray[np.uint8], where: str) -> str | None:
        """Why ``img`` does not fit the camera in use (its CameraInfo's size); None when it does."""
        intr = self._applied[0]
        if intr is None or (img.shape[1], img.shape[0]) == intr[:2]:
            return None
        return (
            f"{where}: image {img.shape[1]}x{img.shape[0]}, but "
            f"{self.camera_info_topic or 'camera_info'} says {intr[0]}x{intr[1]}: the "
            "intrinsics do not fit this image"
        )

    # ------------------------------------------------------------------------ odometry
    def odometry(self, vx_m_s: float, vy_m_s: float, yaw_rate_rad_s: float) -> None:
        """The body's velocity (body frame) from odometry; the filter's motion from now on."""
        vals = (float(vx_m_s), float(vy_m_s), float(yaw_rate_rad_s))
        if not all(v == v and abs(v) < 1e6 for v in vals):  # NaN or absurd: not a motion
            self.warn_once("odom-bad", f"trailnav: {self.odom_topic}: non-finite twist {vals}")
            return
        self._odom = (BodyMotion(*vals), time.monotonic())

    def odometry_message(self, msg: Any) -> None:
        """A ``nav_msgs/Odometry`` message (ROS 1 and ROS 2 name its fields alike)."""
        t = msg.twist.twist
        self.odometry(t.linear.x, t.linear.y, t.angular.z)

    def body_motion(self) -> tuple[BodyMotion | None, str]:
        """The motion for the filter and where it comes from (``odometry`` or ``command``)."""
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

    def sources(self, motion: str) -> dict[str, Any]:
        """Where the camera model, its mounting and the motion come from, for the status."""
        sources = {
            "camera": "camera_info" if self._applied[0] is not None else "config",
            "mount": "tf" if self._applied[1] is not None else "config",
            "motion": motion,
        }
        refused = self._info_refused
        if refused is not None:
            sources["camera_info_refused"] = refused[1]
        return sources
