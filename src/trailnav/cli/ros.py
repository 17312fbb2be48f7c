"""``trailnav ros``: the ROS 1 node (needs rospy, e.g. Debian's ros-core + python3-rospy)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import FieldFlag, FieldFlags

__all__ = [
    "NODE2_FLAGS",
    "NODE_FLAGS",
    "add_node_arguments",
    "add_parser",
    "checked_flags",
    "cmd_ros",
    "node_flags",
]


# The flags both nodes take, each setting the node setting (and parameter) of its field.
NODE_FLAGS = FieldFlags(
    "trailnav.ros.config:Node2Config",
    FieldFlag("--model", "model"),
    FieldFlag("--providers", "providers"),
    FieldFlag("--threads", "threads"),
    FieldFlag("--image-topic", "image_topic"),
    FieldFlag("--cmd-topic", "cmd_topic"),
    FieldFlag("--compressed", "compressed", nargs=0),
    FieldFlag("--no-frame-timeout", "no_frame_timeout_s"),
    FieldFlag("--segment-time-limit", "segment_time_limit_s"),
    FieldFlag("--max-frame-age", "max_frame_age_s"),
    FieldFlag("--camera-info-topic", "camera_info_topic"),
    FieldFlag("--odom-topic", "odom_topic"),
    FieldFlag("--branch", "navigation.fork.branch", metavar="INTENT"),
)
# The ROS 2 node's: those and its own.
NODE2_FLAGS = FieldFlags(
    "trailnav.ros.config:Node2Config",
    *NODE_FLAGS.flags,
    FieldFlag("--twist-stamped", "twist_stamped", nargs=0),
)

EPILOG = """\
examples:
  trailnav ros                                         # bundled model, realsense2_camera topic
  trailnav ros --image-topic /camera/color/image_raw/compressed --cmd-topic /robot/cmd_vel
  trailnav ros --config node.yaml                      # NodeConfig from YAML
  trailnav ros --odom-topic /odom                      # the filter moves with the odometry
  trailnav ros --branch route:left,right               # the intent at forks; changed on the
  rostopic pub -1 /trailnav/branch std_msgs/String right   # ~branch topic during a walk
  rosrun-style parameters also work: trailnav ros _no_frame_timeout_s:=0.3 _image_topic:=/cam/image
private parameters (~name; each checked against the range its config field declares):
  image_topic compressed cmd_topic model providers threads speed_m_s filter branch
  no_frame_timeout_s segment_time_limit_s watchdog_rate_hz max_frame_age_s max_clock_skew_s
  camera_info_topic odom_topic odom_timeout_s use_tf base_frame base_height_m camera_height_m
  camera_pitch_deg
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


def add_node_arguments(
    p: argparse.ArgumentParser, config_class: str, flags: FieldFlags = NODE_FLAGS
) -> None:
    """The flags of a ROS node: ``--config``, the node's ``flags`` and ``--name``."""
    p.add_argument("--config", type=Path, help=f"YAML filling {config_class}")
    flags.add_to(p)
    p.add_argument("--watchdog", type=float, help=argparse.SUPPRESS)  # renamed: an error
    p.add_argument("--name", default="trailnav", help="node name")


def node_flags(args: argparse.Namespace, flags: FieldFlags = NODE_FLAGS) -> dict[str, Any]:
    """The node settings given as ``flags`` (parameter name -> value), unset ones left out.

    Every flag of the nodes sets one of the node's own settings, whose parameter has the
    field's name.

    Raises:
        ConfigError: ``--watchdog``, the old name of ``--no-frame-timeout``.
    """
    if args.watchdog is not None:
        from trailnav.errors import ConfigError

        raise ConfigError("renamed to --no-frame-timeout", path="--watchdog")
    return flags.values(args)


def checked_flags(
    cfg: Any, flags: dict[str, Any], names: FieldFlags = NODE_FLAGS
) -> dict[str, Any]:
    """``flags``, once the configuration ``cfg`` with them passes its checks.

    Errors name the flag: ``--no-frame-timeout: expected a finite number in [0.05, 5] s, got
    1e+09``.
    """
    from trailnav.ros.config import with_settings

    with_settings(cfg, flags, names.labels())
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
