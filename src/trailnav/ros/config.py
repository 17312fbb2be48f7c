"""Configuration of the ROS node (no rospy import here, so it can be read anywhere)."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from trailnav.camera import Camera
from trailnav.config import (
    NavigationConfig,
    check_bool,
    check_fields,
    check_instance,
    check_int,
    check_number,
    check_str,
    load_yaml,
)
from trailnav.config.checks import brief
from trailnav.config.limits import LIMITS, Limit, check_limits
from trailnav.errors import ConfigError

__all__ = [
    "BASE_HEIGHT_RANGE_M",
    "DDS_PROFILE",
    "NODE_PARAMETERS",
    "RENAMED_PARAMETERS",
    "THREADS_RANGE",
    "Node2Config",
    "NodeConfig",
    "NodeParameter",
    "camera_info_topic_for",
    "parameter_value",
    "renamed_note",
    "unknown_parameters",
    "use_large_frame_profile",
    "with_settings",
]

# Fast DDS profile with a shared-memory segment that holds whole camera frames (see the file).
DDS_PROFILE = Path(__file__).resolve().parent / "data" / "fastdds_large_frames.xml"
_PROFILE_VARS = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")

# The ranges of the node's settings that do not bound motion or timing (those are in LIMITS);
# NodeConfig checks them and the ROS 2 parameter descriptors publish them.
THREADS_RANGE = (0, 256)
BASE_HEIGHT_RANGE_M = (-2.0, 5.0)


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
        no_frame_timeout_s: no frame processed for this long -> zero Twist, repeated until
            frames return (the watchdog).
        segment_time_limit_s: a segmentation that takes longer than this gives a zero FAULT
            Twist: its result would steer by a view that old.
        watchdog_rate_hz: how often the watchdog looks; at least two looks per
            ``no_frame_timeout_s``, so that the zero comes at most half a timer period late.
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
    no_frame_timeout_s: float = 0.5
    segment_time_limit_s: float = 0.5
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

    RENAMED_KEYS: ClassVar[dict[str, str]] = {"watchdog_s": "no_frame_timeout_s"}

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
        timeout = self.no_frame_timeout_s
        if self.watchdog_rate_hz * timeout < 2.0:
            raise ConfigError(
                f"expected at least {2.0 / timeout:g} Hz, two looks per no_frame_timeout_s "
                f"({timeout:g} s), got {self.watchdog_rate_hz:g} Hz (the zero command "
                "would come up to a timer period late)",
                path="watchdog_rate_hz",
            )
        check_int("buff_size_bytes", self.buff_size_bytes, lo=1)
        check_int("threads", self.threads, *THREADS_RANGE)
        check_bool("use_tf", self.use_tf)
        check_number("base_height_m", self.base_height_m, *BASE_HEIGHT_RANGE_M)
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


@dataclass(frozen=True)
class NodeParameter:
    """One parameter of the nodes (ROS 1 ``~name``, ROS 2 ``name``): its type and range.

    Attributes:
        type: ``str``, ``bool``, ``int`` or ``float`` (an integer is taken for a float).
        description: what it sets (``ros2 param describe`` shows it).
        limit: for a setting that bounds motion or timing, its entry of
            :data:`~trailnav.config.limits.LIMITS` (which the config checks at load).
        bounds: for another numeric setting, the closed range its config checks.
        ros1: the ROS 1 node reads it too (``config`` and ``twist_stamped`` are ROS 2's).
    """

    type: type
    description: str
    limit: Limit | None = None
    bounds: tuple[float, float] | None = None
    ros1: bool = True

    @property
    def range(self) -> tuple[float, float] | None:
        """The closed range a ROS 2 descriptor publishes (None: none)."""
        return self.limit.ros2_range() if self.limit is not None else self.bounds


def _timing(key: str, description: str) -> NodeParameter:
    """A float parameter of a setting that bounds motion or timing (its range: ``LIMITS``)."""
    return NodeParameter(float, description, LIMITS[key])


# Every parameter of the nodes; each names the config field it sets (camera_height_m and
# camera_pitch_deg: navigation.camera's height_m and pitch_deg, speed_m_s: the controller's,
# filter: the filter's kind, config: a navigation YAML).
NODE_PARAMETERS: dict[str, NodeParameter] = {
    "image_topic": NodeParameter(str, "camera topic (sensor_msgs/Image, or CompressedImage)"),
    "compressed": NodeParameter(bool, "subscribe to sensor_msgs/CompressedImage"),
    "cmd_topic": NodeParameter(str, "velocity command output topic"),
    "twist_stamped": NodeParameter(
        bool, "publish geometry_msgs/TwistStamped instead of Twist", ros1=False
    ),
    "model": NodeParameter(str, "ONNX model file (empty: the bundled int8 model)"),
    "providers": NodeParameter(str, "ONNX Runtime providers: cpu, auto, or a comma-separated list"),
    "threads": NodeParameter(
        int,
        "ONNX Runtime CPU threads (0: its default, one per physical core)",
        bounds=THREADS_RANGE,
    ),
    "config": NodeParameter(
        str, "navigation configuration YAML (NavigationConfig; empty: defaults)", ros1=False
    ),
    "speed_m_s": _timing("controller.speed_m_s", "forward speed asked for, m/s"),
    "filter": NodeParameter(str, "path filter: none (learning only), paper or improved"),
    "no_frame_timeout_s": _timing(
        "node.no_frame_timeout_s", "zero command after this long without a processed frame, s"
    ),
    "segment_time_limit_s": _timing(
        "node.segment_time_limit_s", "a segmentation that takes longer gives a zero command, s"
    ),
    "watchdog_rate_hz": _timing(
        "node.watchdog_rate_hz",
        "watchdog looks per second (at least two per no_frame_timeout_s), Hz",
    ),
    "max_frame_age_s": _timing(
        "node.max_frame_age_s", "frames older than this when picked up are dropped, s"
    ),
    "max_clock_skew_s": _timing(
        "node.max_clock_skew_s",
        "frames stamped further ahead of the node's clock are refused (a clock fault), s",
    ),
    "camera_info_topic": NodeParameter(
        str, "sensor_msgs/CameraInfo (empty: camera_info beside the image topic; none: not used)"
    ),
    "odom_topic": NodeParameter(
        str, "nav_msgs/Odometry for the filter's motion (empty: last command)"
    ),
    "odom_timeout_s": _timing("node.odom_timeout_s", "odometry older than this is not used, s"),
    "use_tf": NodeParameter(
        bool, "camera mounting from TF base_frame -> image frame (needs tf2_ros)"
    ),
    "base_frame": NodeParameter(str, "body frame: TF lookups and TwistStamped headers"),
    "base_height_m": NodeParameter(
        float, "base_frame's origin above the ground, m", bounds=BASE_HEIGHT_RANGE_M
    ),
    "camera_height_m": NodeParameter(float, "camera above the ground when TF has no mounting, m"),
    "camera_pitch_deg": NodeParameter(float, "camera pitch (down +) when TF has no mounting, deg"),
}
# old parameter name -> its name now (an old name is refused with an error naming the new one)
RENAMED_PARAMETERS = {"watchdog_s": "no_frame_timeout_s"}
# parameter -> (navigation section, field): the settings that go into cfg.navigation
_NAVIGATION_SETTINGS = {
    "speed_m_s": ("controller", "speed_m_s"),
    "filter": ("filter", "kind"),
    "camera_height_m": ("camera", "height_m"),
    "camera_pitch_deg": ("camera", "pitch_deg"),
}
_INT = re.compile(r"[+-]?\d+")
_EXPECTED = {str: "a string", bool: "true or false", int: "an integer", float: "a number"}


def parameter_value(label: str, param: NodeParameter, raw: object) -> Any:
    """``raw`` as ``param``'s type; :class:`ConfigError` at ``label`` when it is not one.

    An integer is taken for a float, and a number written as a string (ROS 1 reads
    ``_no_frame_timeout_s:=1e-1`` as YAML 1.1, where ``1e-1`` is a string) for a number; a string is
    never taken for true or false. The range is the config's to check.

    >>> parameter_value("parameter threads", NODE_PARAMETERS["threads"], "abc")
    Traceback (most recent call last):
    ...
    trailnav.errors.ConfigError: parameter threads: expected an integer, got 'abc' (str)
    """
    typ = param.type
    if (typ is str and isinstance(raw, str)) or (typ is bool and isinstance(raw, bool)):
        return raw
    if typ in (int, float) and not isinstance(raw, bool):
        if isinstance(raw, int) or (typ is float and isinstance(raw, float)):
            return typ(raw)
        if isinstance(raw, str) and (typ is float or _INT.fullmatch(raw.strip())):
            try:
                return typ(raw.strip())
            except ValueError:
                pass
    raise ConfigError(
        f"expected {_EXPECTED[typ]}, got {brief(raw)} ({type(raw).__name__})", path=label
    )


def unknown_parameters(names: list[str], ros1: bool) -> list[str]:
    """The ``names`` that are not parameters of the node (ROS 1's with ``ros1``), sorted."""
    known = {k for k, p in NODE_PARAMETERS.items() if p.ros1 or not ros1}
    return sorted(n for n in names if n not in known)


def renamed_note(unknown: list[str]) -> str:
    """For the unknown-parameter error: what each renamed one of ``unknown`` is called now.

    >>> renamed_note(["watchdog_s", "foo"])
    ' (watchdog_s is now no_frame_timeout_s)'
    """
    now = [f"{n} is now {RENAMED_PARAMETERS[n]}" for n in unknown if n in RENAMED_PARAMETERS]
    return f" ({'; '.join(now)})" if now else ""


C = TypeVar("C", bound=NodeConfig)


def with_settings(cfg: C, values: Mapping[str, Any], labels: Mapping[str, str] | None = None) -> C:
    """``cfg`` with the settings ``values`` (parameter name -> value, as :data:`NODE_PARAMETERS`).

    Every value goes through the config's own checks (the ranges of
    :data:`~trailnav.config.limits.LIMITS`); an error names the value's source as ``labels``
    gives it (``--no-frame-timeout``, ``parameter no_frame_timeout_s``), or the setting's name.

    Example:
        >>> flag = {"no_frame_timeout_s": "--no-frame-timeout"}
        >>> with_settings(NodeConfig(), {"no_frame_timeout_s": 1e9}, flag)
        Traceback (most recent call last):
        ...
        trailnav.errors.ConfigError: --no-frame-timeout: expected a finite number in [0.05, 5] ...

    Raises:
        ConfigError: a value out of range or of the wrong type, a bad navigation YAML.
        CameraError: a camera mounting that sees no ground.
    """
    labels = labels or {}

    def named(err: ConfigError, key: str) -> ConfigError:
        return ConfigError(err.reason, path=labels.get(key, key), file=err.file)

    nav = cfg.navigation
    if values.get("config"):
        nav = load_yaml(NavigationConfig, values["config"])  # its errors name the file
    for key, (section, name) in _NAVIGATION_SETTINGS.items():
        if key in values:
            try:
                part = replace(getattr(nav, section), **{name: values[key]})
                nav = replace(nav, **{section: part})
            except ConfigError as err:
                raise named(err, key) from err
    own = {k: v for k, v in values.items() if k != "config" and k not in _NAVIGATION_SETTINGS}
    try:
        out = replace(cfg, navigation=nav, **own)
    except ConfigError as err:
        raise named(err, err.path) from err
    Camera.from_config(out.navigation.camera)  # a bad camera fails at start, not per frame
    return out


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
