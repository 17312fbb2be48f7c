"""``trailnav ros``: the ROS 1 node (needs rospy, e.g. Debian's ros-core + python3-rospy)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["FLAG_NAMES", "add_parser", "checked_flags", "cmd_ros"]

# config field -> the flag that sets it (errors name the flag)
FLAG_NAMES = {
    "model": "--model",
    "providers": "--providers",
    "threads": "--threads",
    "image_topic": "--image-topic",
    "cmd_topic": "--cmd-topic",
    "compressed": "--compressed",
    "no_frame_timeout_s": "--no-frame-timeout",
    "segment_time_limit_s": "--segment-time-limit",
    "max_frame_age_s": "--max-frame-age",
    "camera_info_topic": "--camera-info-topic",
    "odom_topic": "--odom-topic",
    "twist_stamped": "--twist-stamped",
}

EPILOG = """\
examples:
  trailnav ros                                         # bundled model, realsense2_camera topic
  trailnav ros --image-topic /camera/color/image_raw/compressed --cmd-topic /robot/cmd_vel
  trailnav ros --config node.yaml                      # NodeConfig from YAML
  trailnav ros --odom-topic /odom                      # the filter moves with the odometry
  rosrun-style parameters also work: trailnav ros _no_frame_timeout_s:=0.3 _image_topic:=/cam/image
private parameters (~name; those that bound motion or timing in the ranges of config.limits):
  image_topic compressed cmd_topic model providers threads speed_m_s filter no_frame_timeout_s
  segment_time_limit_s watchdog_rate_hz max_frame_age_s max_clock_skew_s camera_info_topic
  odom_topic odom_timeout_s use_tf base_frame base_height_m camera_height_m camera_pitch_deg
A parameter in the node's namespace that is not one of these, of the wrong type or out of
range, a bad flag or an invalid topic name refuses the start (exit status 1) with a one-line
error naming it; a refused start removes the private parameters its own command line set
(_name:=value) from the parameter server. Exit status 3: the ROS master restarted; 4: the
watchdog failed (after a zero Twist).
"""


def add_parser(sub: Any) -> None:
    """Register ``ros``."""
    p = sub.add_parser(
        "ros",
        help="ROS 1 node: sensor_msgs/Image in, geometry_msgs/Twist on /cmd_vel out",
        description="Subscribe to a camera topic (newest frame only), publish Twist commands, "
        "an overlay image (~overlay) and a JSON status (~status). Settings come from, in "
        "increasing priority: defaults, --config YAML (NodeConfig), private parameters (below), "
        "flags. The camera's intrinsics come from its CameraInfo (refused with a warning when "
        "they are no real camera's), its mounting from TF (base_frame -> the image's frame) "
        "and the filter's motion from odometry when those are published. Frames stamped more "
        "than max_clock_skew_s (0.1 s) ahead of this computer's clock get a zero Twist (a clock "
        "fault). On SIGINT / SIGTERM a zero Twist goes out before the node stops (exit status "
        "0); when the ROS master restarts, the node publishes a zero Twist, logs why and exits "
        "with status 3 so that a supervisor (roslaunch respawn, systemd) restarts it.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_node_arguments(p, "NodeConfig")
    p.set_defaults(func=cmd_ros)


def add_node_arguments(p: argparse.ArgumentParser, config_class: str) -> None:
    """The flags both ROS nodes take."""
    p.add_argument("--config", type=Path, help=f"YAML filling {config_class}")
    p.add_argument("--model", help="ONNX model (default: the bundled int8 model)")
    p.add_argument(
        "--providers", help="ONNX Runtime execution providers: cpu (default), auto, or a list"
    )
    p.add_argument(
        "--threads",
        type=int,
        help="ONNX Runtime CPU threads (default 0: ONNX Runtime's, one per physical core)",
    )
    p.add_argument("--image-topic", help="camera topic")
    p.add_argument("--cmd-topic", help="velocity command output topic")
    p.add_argument("--compressed", action="store_true", default=None, help="CompressedImage")
    p.add_argument(
        "--no-frame-timeout", type=float, help="zero command after this long without frames, s"
    )
    p.add_argument(
        "--segment-time-limit",
        type=float,
        help="a segmentation that takes longer gives a zero command, s",
    )
    p.add_argument("--watchdog", type=float, help=argparse.SUPPRESS)  # renamed: an error
    p.add_argument("--max-frame-age", type=float, help="drop frames older than this, s")
    p.add_argument(
        "--camera-info-topic",
        help="sensor_msgs/CameraInfo (default: camera_info beside the image topic; none: off)",
    )
    p.add_argument("--odom-topic", help="nav_msgs/Odometry for the filter (default: none)")
    p.add_argument("--name", default="trailnav", help="node name")


def node_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The node settings given as flags (config field -> value), unset ones left out.

    Raises:
        ConfigError: ``--watchdog``, the old name of ``--no-frame-timeout``.
    """
    if args.watchdog is not None:
        from trailnav.errors import ConfigError

        raise ConfigError("renamed to --no-frame-timeout", path="--watchdog")
    flags = {
        "model": args.model,
        "providers": args.providers,
        "threads": args.threads,
        "image_topic": args.image_topic,
        "cmd_topic": args.cmd_topic,
        "compressed": args.compressed,
        "no_frame_timeout_s": args.no_frame_timeout,
        "segment_time_limit_s": args.segment_time_limit,
        "max_frame_age_s": args.max_frame_age,
        "camera_info_topic": args.camera_info_topic,
        "odom_topic": args.odom_topic,
    }
    return {k: v for k, v in flags.items() if v is not None}


def checked_flags(cfg: Any, flags: dict[str, Any]) -> dict[str, Any]:
    """``flags``, once the configuration ``cfg`` with them passes its checks.

    Errors name the flag: ``--no-frame-timeout: expected a finite number in [0.05, 5] s, got
    1e+09``.
    """
    from trailnav.ros.config import with_settings

    with_settings(cfg, flags, FLAG_NAMES)
    return flags


def cmd_ros(args: argparse.Namespace) -> int:
    """Build the node's configuration, then start the node (which loads the model) and spin."""
    from trailnav.config import load_yaml
    from trailnav.ros.config import NodeConfig

    cfg = load_yaml(NodeConfig, args.config) if args.config else NodeConfig()
    flags = checked_flags(cfg, node_flags(args))  # before ROS: no master needed to refuse
    try:
        from trailnav.ros.node import run_node
    except ImportError as err:
        from trailnav.errors import ConfigError

        raise ConfigError(
            f"trailnav ros needs rospy ({err}); on Debian/Ubuntu: apt-get install ros-core "
            "python3-rospy python3-sensor-msgs python3-geometry-msgs"
        ) from err
    return run_node(cfg, flags, args.name)
