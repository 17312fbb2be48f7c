"""Configuration of the ROS node (no rospy import here, so it can be read anywhere)."""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from dataclasses import dataclass, field
from pathlib import Path

from trailnav.config import (
    NavigationConfig,
    check_bool,
    check_fields,
    check_instance,
    check_int,
    check_number,
    check_str,
)
from trailnav.config.limits import check_limits
from trailnav.errors import ConfigError

__all__ = [
    "DDS_PROFILE",
    "Node2Config",
    "NodeConfig",
    "camera_info_topic_for",
    "use_large_frame_profile",
]

# Fast DDS profile with a shared-memory segment that holds whole camera frames (see the file).
DDS_PROFILE = Path(__file__).resolve().parent / "data" / "fastdds_large_frames.xml"
_PROFILE_VARS = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")


@dataclass(frozen=True)
class NodeConfig:
    """Topics, timing and the navigation configuration of ``trailnav ros``.

    Attributes:
        image_topic: sensor_msgs/Image (or CompressedImage when ``compressed``); the default is
            what realsense2_camera publishes.
        compressed: subscribe to sensor_msgs/CompressedImage (default: when the topic ends in
            ``/compressed``).
        cmd_topic: geometry_msgs/Twist output.
        overlay_topic: sensor_msgs/Image rgb8 overlay (published only while subscribed).
        status_topic: std_msgs/String with a JSON status per frame.
        model: ONNX model file; empty for the bundled model.
        providers: ONNX Runtime execution providers: ``cpu``, ``auto`` (TensorRT, CUDA, CPU:
            those installed) or a comma-separated list of provider names.
        threads: ONNX Runtime intra-op threads on the CPU (0: ONNX Runtime's default, one
            per physical core); fewer leave cores to the camera driver and the locomotion
            controller on the same computer.
        watchdog_s: no frame for this long -> zero Twist, repeated until frames return.
        watchdog_rate_hz: how often the watchdog looks; at least two looks per ``watchdog_s``,
            so that the zero comes at most half a watchdog period late.
        max_frame_age_s: frames older than this when processing starts are dropped.
        max_clock_skew_s: frames stamped further ahead of the node's clock than this are a
            clock fault: each is refused with a zero command that says how far ahead it is
            (the camera's and this computer's clocks disagree), never taken as fresh.
        buff_size_bytes: receive buffer; must hold at least one frame or rospy drops data.
        camera_info_topic: sensor_msgs/CameraInfo with the camera's intrinsics and image size;
            empty: ``camera_info`` beside the image topic (``/camera/color/camera_info`` for
            ``/camera/color/image_raw``); ``none``: use ``navigation.camera`` only.
        odom_topic: nav_msgs/Odometry whose twist (body frame) moves the path filter between
            frames; empty: the last command stands for the motion.
        odom_timeout_s: odometry older than this is not used (the last command is, with a
            warning).
        use_tf: look up the camera's mounting (height, pitch, roll, forward offset) from TF,
            ``base_frame`` -> the image's ``frame_id`` (an optical frame, REP 103); until it is
            found, ``navigation.camera`` gives it.
        base_frame: the body frame of the TF lookup (and of TwistStamped headers in ROS 2).
        base_height_m: height of ``base_frame``'s origin above the ground (0 for
            ``base_footprint``; the body's height when ``base_frame`` is ``base_link`` at the
            body centre).
    """

    image_topic: str = "/camera/color/image_raw"
    compressed: bool | None = None
    cmd_topic: str = "/cmd_vel"
    overlay_topic: str = "~overlay"
    status_topic: str = "~status"
    model: str = ""
    providers: str = "cpu"
    threads: int = 0
    watchdog_s: float = 0.5
    max_frame_age_s: float = 0.25
    max_clock_skew_s: float = 0.1
    watchdog_rate_hz: float = 20.0
    buff_size_bytes: int = 1 << 24
    camera_info_topic: str = ""
    odom_topic: str = ""
    odom_timeout_s: float = 0.5
    use_tf: bool = True
    base_frame: str = "base_link"
    base_height_m: float = 0.0
    navigation: NavigationConfig = field(default_factory=NavigationConfig)

    def __post_init__(self) -> None:
        for name in ("image_topic", "cmd_topic", "base_frame"):
            check_str(name, getattr(self, name), nonempty=True)
        check_fields(
            self,
            check_str,
            "overlay_topic",
            "status_topic",
            "model",
            "providers",
            "camera_info_topic",
            "odom_topic",
        )
        if self.compressed is not None:
            check_bool("compressed", self.compressed)
        check_limits(self, "node")
        if self.watchdog_rate_hz * self.watchdog_s < 2.0:
            raise ConfigError(
                f"expected at least {2.0 / self.watchdog_s:g} Hz, two looks per watchdog_s "
                f"({self.watchdog_s:g} s), got {self.watchdog_rate_hz:g} Hz (the zero command "
                "would come up to a timer period late)",
                path="watchdog_rate_hz",
            )
        check_int("buff_size_bytes", self.buff_size_bytes, lo=1)
        check_int("threads", self.threads, lo=0, hi=256)
        check_bool("use_tf", self.use_tf)
        check_number("base_height_m", self.base_height_m, -2.0, 5.0)
        check_instance("navigation", self.navigation, NavigationConfig)

    @property
    def inference_threads(self) -> int | None:
        """``threads`` for ONNX Runtime; None (``threads`` 0) for its default."""
        return self.threads or None

    @property
    def subscribes_compressed(self) -> bool:
        """``compressed``, or (unset) whether the image topic ends in ``compressed``."""
        if self.compressed is not None:
            return self.compressed
        return self.image_topic.rstrip("/").endswith("compressed")

    @property
    def resolved_camera_info_topic(self) -> str | None:
        """The CameraInfo topic subscribed to; None when ``camera_info_topic`` is ``none``."""
        if self.camera_info_topic.strip().lower() == "none":
            return None
        if self.camera_info_topic:
            return self.camera_info_topic
        return camera_info_topic_for(self.image_topic)


def camera_info_topic_for(image_topic: str) -> str:
    """``camera_info`` beside an image topic (and beside the raw topic of a compressed one)."""
    parts = image_topic.rstrip("/").split("/")
    if parts and parts[-1] in ("compressed", "theora", "compressedDepth"):
        parts = parts[:-1]
    return "/".join([*parts[:-1], "camera_info"]) if len(parts) > 1 else "camera_info"


@dataclass(frozen=True)
class Node2Config(NodeConfig):
    """Topics, timing and the navigation configuration of ``trailnav ros2``.

    As :class:`NodeConfig`, with ROS 2 names for the node's own topics, and:

    Attributes:
        twist_stamped: publish geometry_msgs/TwistStamped (header: now, ``base_frame``).
    """

    overlay_topic: str = "~/overlay"
    status_topic: str = "~/status"
    twist_stamped: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        check_bool("twist_stamped", self.twist_stamped)


def use_large_frame_profile(env: MutableMapping[str, str] | None = None) -> str | None:
    """Point Fast DDS at :data:`DDS_PROFILE` unless the user chose a profile or another RMW.

    Fast DDS 2 (ROS 2 Jazzy) reads ``FASTRTPS_DEFAULT_PROFILES_FILE`` only, Fast DDS 3 (Kilted
    and later) ``FASTDDS_DEFAULT_PROFILES_FILE``: both are set, to the user's profile where one
    of them names it (so that it is in force whichever Fast DDS runs), else to trailnav's.
    Call before ``rclpy.init``; the processes it starts inherit it. Returns the profile now in
    force through these variables (the user's, trailnav's) or None (another middleware).

    Example:
        >>> env = {"FASTDDS_DEFAULT_PROFILES_FILE": "/robot/dds.xml"}
        >>> use_large_frame_profile(env)
        '/robot/dds.xml'
        >>> env["FASTRTPS_DEFAULT_PROFILES_FILE"]
        '/robot/dds.xml'
    """
    env = os.environ if env is None else env
    chosen = next((env[var] for var in _PROFILE_VARS if env.get(var)), None)
    if chosen is None:
        if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
            return None
        chosen = str(DDS_PROFILE)
    for var in _PROFILE_VARS:
        if not env.get(var):
            env[var] = chosen
    return chosen
