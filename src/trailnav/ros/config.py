"""Configuration of the ROS node (no rospy import here, so it can be read anywhere)."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from trailnav.camera import Camera
from trailnav.config import NavigationConfig, SegmenterConfig, check_params, load_yaml, param
from trailnav.config.checks import brief
from trailnav.config.params import FieldInfo, Param, field_info, with_values
from trailnav.errors import ConfigError

__all__ = [
    "DDS_PROFILE",
    "NODE_PARAMETERS",
    "RENAMED_PARAMETERS",
    "Node2Config",
    "NodeConfig",
    "NodeParameter",
    "camera_info_topic_for",
    "parameter_in_force",
    "parameter_value",
    "renamed_note",
    "unknown_parameters",
    "use_large_frame_profile",
    "with_settings",
]

# Fast DDS profile with a shared-memory segment that holds whole camera frames (see the file).
DDS_PROFILE = Path(__file__).resolve().parent / "data" / "fastdds_large_frames.xml"
_PROFILE_VARS = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")


@dataclass(frozen=True)
class NodeConfig(SegmenterConfig):
    """Topics, timing, the segmenter and the navigation configuration of ``trailnav ros``.

    Each field's help, unit and range are declared on it (they are the parameters' descriptions
    and ranges, and the flags' help). More on some of them:

    Attributes:
        image_topic: the default is what realsense2_camera publishes.
        no_frame_timeout_s: the watchdog's: the zero is repeated until frames return.
        segment_time_limit_s: a result that late would steer by a view that old.
        watchdog_rate_hz: at least two looks per ``no_frame_timeout_s``, so that the zero comes
            at most half a timer period late.
        max_clock_skew_s: such a frame is a clock fault: each is refused with a zero command
            that says how far ahead it is (the camera's and this computer's clocks disagree),
            never taken as fresh.
        buff_size_bytes: rospy drops data when a frame does not fit.
        camera_info_topic: empty: ``camera_info`` beside the image topic
            (``/camera/color/camera_info`` for ``/camera/color/image_raw``); ``none``: use
            ``navigation.camera`` only.
        use_tf: ``base_frame`` -> the image's ``frame_id`` (an optical frame, REP 103) gives the
            camera's height, pitch, roll and forward offset; until it is found,
            ``navigation.camera`` gives them.
        base_height_m: 0 for ``base_footprint``; the body's height when ``base_frame`` is
            ``base_link`` at the body centre.
    """

    image_topic: str = param(
        "/camera/color/image_raw",
        nonempty=True,
        help="camera topic (sensor_msgs/Image, or CompressedImage)",
    )
    compressed: bool | None = param(
        None,
        help="subscribe to sensor_msgs/CompressedImage (unset: when the topic ends in compressed)",
    )
    cmd_topic: str = param("/cmd_vel", nonempty=True, help="velocity command output topic")
    overlay_topic: str = param(
        "~overlay", help="sensor_msgs/Image rgb8 overlay (published only while subscribed)"
    )
    status_topic: str = param("~status", help="std_msgs/String with a JSON status per frame")
    branch_topic: str = param(
        "~branch", help="std_msgs/String: the intent at forks, changed during a walk (empty: off)"
    )
    no_frame_timeout_s: float = param(
        0.5, "s", (0.05, 5.0), help="no frame processed for this long: zero command"
    )
    segment_time_limit_s: float = param(
        0.5,
        "s",
        (0.0, 5.0),
        lo_open=True,
        help="a segmentation that takes longer: zero command",
    )
    max_frame_age_s: float = param(
        0.25, "s", (0.0, 5.0), lo_open=True, help="frames older than this are dropped"
    )
    max_clock_skew_s: float = param(
        0.1,
        "s",
        (0.0, 5.0),
        lo_open=True,
        help="frames stamped further ahead of the node's clock are refused",
    )
    watchdog_rate_hz: float = param(20.0, "Hz", (1.0, 100.0), help="how often the watchdog looks")
    buff_size_bytes: int = param(
        1 << 24, "bytes", (1, None), help="receive buffer; must hold at least one frame"
    )
    camera_info_topic: str = param(
        "", help="sensor_msgs/CameraInfo (empty: camera_info beside the image topic; none: off)"
    )
    odom_topic: str = param(
        "", help="nav_msgs/Odometry for the filter's motion (empty: the last command)"
    )
    odom_timeout_s: float = param(
        0.5, "s", (0.0, 5.0), lo_open=True, help="odometry older than this is not used"
    )
    use_tf: bool = param(
        True, help="camera mounting from TF base_frame -> image frame (needs tf2_ros)"
    )
    base_frame: str = param(
        "base_link", nonempty=True, help="body frame: TF lookups and TwistStamped headers"
    )
    base_height_m: float = param(0.0, "m", (-2.0, 5.0), help="base_frame's origin above the ground")
    navigation: NavigationConfig = field(default_factory=NavigationConfig)

    RENAMED_KEYS: ClassVar[dict[str, str]] = {"watchdog_s": "no_frame_timeout_s"}

    def __post_init__(self) -> None:
        check_params(self)
        timeout = self.no_frame_timeout_s
        if self.watchdog_rate_hz * timeout < 2.0:
            raise ConfigError(
                f"expected at least {2.0 / timeout:g} Hz, two looks per no_frame_timeout_s "
                f"({timeout:g} s), got {self.watchdog_rate_hz:g} Hz (the zero command "
                "would come up to a timer period late)",
                path="watchdog_rate_hz",
            )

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

    As :class:`NodeConfig`, with ROS 2 names for the node's own topics, and ``twist_stamped``.
    """

    overlay_topic: str = param(
        "~/overlay", help="sensor_msgs/Image rgb8 overlay (published only while subscribed)"
    )
    status_topic: str = param("~/status", help="std_msgs/String with a JSON status per frame")
    branch_topic: str = param(
        "~/branch", help="std_msgs/String: the intent at forks, changed during a walk (empty: off)"
    )
    twist_stamped: bool = param(
        False, help="publish geometry_msgs/TwistStamped (header: now, base_frame) instead of Twist"
    )


@dataclass(frozen=True)
class NodeParameter:
    """One parameter of the nodes (ROS 1 ``~name``, ROS 2 ``name``), made from its field.

    Attributes:
        path: the :class:`Node2Config` field it sets, dotted (``navigation.controller.
            speed_m_s``); "" for ``config``, which names a navigation YAML.
        type: ``str``, ``bool``, ``int`` or ``float`` (an integer is taken for a float).
        description: the field's help and unit (``ros2 param describe`` shows it).
        param: the field's declaration, whose range the config checks at load.
        ros1: the ROS 1 node reads it too (``config`` and ``twist_stamped`` are ROS 2's).
    """

    path: str
    type: type
    description: str
    param: Param | None = None
    ros1: bool = True

    @property
    def range(self) -> tuple[float, float] | None:
        """The closed range a ROS 2 descriptor publishes (None: none)."""
        if self.param is None or self.type not in (int, float):
            return None
        return self.param.closed_range(integer=self.type is int)


_TYPES = {bool: bool, int: int, float: float, str: str}


def _from_field(path: str, ros1: bool = True) -> NodeParameter:
    """The parameter that sets field ``path`` of Node2Config: its type, help and range."""
    info: FieldInfo = field_info(Node2Config, path)
    typ = str if info.choices is not None else _TYPES[info.kind]
    p = info.param
    assert p is not None, f"{path}: a node parameter's field is declared with param()"
    text = f"{p.help}, in {p.unit}" if p.unit else p.help
    return NodeParameter(path, typ, text, p, ros1)


# Every parameter of the nodes, by name -> the field it sets (the name is the field's own for
# the node's settings; speed_m_s, filter and camera_*: navigation's; config: a navigation YAML).
NODE_PARAMETERS: dict[str, NodeParameter] = {
    "image_topic": _from_field("image_topic"),
    "compressed": _from_field("compressed"),
    "cmd_topic": _from_field("cmd_topic"),
    "twist_stamped": _from_field("twist_stamped", ros1=False),
    "model": _from_field("model"),
    "providers": _from_field("providers"),
    "threads": _from_field("threads"),
    "config": NodeParameter(
        "", str, "navigation configuration YAML (NavigationConfig; empty: defaults)", ros1=False
    ),
    "speed_m_s": _from_field("navigation.controller.speed_m_s"),
    "filter": _from_field("navigation.filter.kind"),
    "branch": _from_field("navigation.fork.branch"),
    "no_frame_timeout_s": _from_field("no_frame_timeout_s"),
    "segment_time_limit_s": _from_field("segment_time_limit_s"),
    "watchdog_rate_hz": _from_field("watchdog_rate_hz"),
    "max_frame_age_s": _from_field("max_frame_age_s"),
    "max_clock_skew_s": _from_field("max_clock_skew_s"),
    "camera_info_topic": _from_field("camera_info_topic"),
    "odom_topic": _from_field("odom_topic"),
    "odom_timeout_s": _from_field("odom_timeout_s"),
    "use_tf": _from_field("use_tf"),
    "base_frame": _from_field("base_frame"),
    "base_height_m": _from_field("base_height_m"),
    "camera_height_m": _from_field("navigation.camera.height_m"),
    "camera_pitch_deg": _from_field("navigation.camera.pitch_deg"),
}
# old parameter name -> its name now (an old name is refused with an error naming the new one)
RENAMED_PARAMETERS = {"watchdog_s": "no_frame_timeout_s"}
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

    Every value goes through the config's own checks (each field's declared range); an error
    names the value's source as ``labels`` gives it (``--no-frame-timeout``, ``parameter
    no_frame_timeout_s``), or the setting's name.

    Example:
        >>> flag = {"no_frame_timeout_s": "--no-frame-timeout"}
        >>> with_settings(NodeConfig(), {"no_frame_timeout_s": 1e9}, flag)
        Traceback (most recent call last):
        ...
        trailnav.errors.ConfigError: --no-frame-timeout: expected a finite number in [0.05, 5] ...

    Raises:
        ConfigError: a value out of range or of the wrong type, a setting the node does not
            have, a bad navigation YAML.
        CameraError: a camera mounting that sees no ground.
    """
    labels = labels or {}
    unknown = sorted(k for k in values if k not in NODE_PARAMETERS)
    if unknown:
        raise ConfigError(
            f"not a setting of the node; its settings are {list(NODE_PARAMETERS)}",
            path=labels.get(unknown[0], unknown[0]),
        )
    if values.get("config"):
        nav = load_yaml(NavigationConfig, values["config"])  # its errors name the file
        cfg = replace(cfg, navigation=nav)
    settings = {NODE_PARAMETERS[k].path: v for k, v in values.items() if k != "config"}
    named = {NODE_PARAMETERS[k].path: labels.get(k, k) for k in values if k != "config"}
    out: C = with_values(cfg, settings, named)
    Camera.from_config(out.navigation.camera)  # a bad camera fails at start, not per frame
    return out


def parameter_in_force(cfg: NodeConfig, name: str, values: Mapping[str, Any]) -> Any:
    """The value of parameter ``name`` that ``cfg`` runs with (``values``: those given)."""
    if name == "config":
        return values.get("config", "")
    if name == "compressed":
        return cfg.subscribes_compressed
    value: Any = cfg
    for part in NODE_PARAMETERS[name].path.split("."):
        value = getattr(value, part)
    return value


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
