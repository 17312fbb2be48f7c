"""``trailnav ros2``: the ROS 2 node (rclpy from /opt/ros/jazzy or ``trailnav[ros2]``)."""

from __future__ import annotations

import argparse
from typing import Any

from trailnav.cli.ros import NODE2_FLAGS, add_node_arguments, checked_flags, node_flags

__all__ = ["add_parser", "cmd_ros2"]

EPILOG = """\
examples:
  trailnav ros2                                        # bundled model, realsense2_camera topic
  trailnav ros2 --image-topic /camera/image_raw/compressed --cmd-topic /robot/cmd_vel
  trailnav ros2 --ros-args -p speed_m_s:=0.4 -p filter:=improved -p twist_stamped:=true
  trailnav ros2 --config node.yaml                     # Node2Config from YAML
  trailnav ros2 --odom-topic /odom                     # the filter moves with the odometry
  trailnav ros2 --branch left                          # the intent at forks; changed on the
  ros2 topic pub -1 /trailnav/branch std_msgs/String "{data: right}"   # ~/branch topic
parameters (ros2 param list /trailnav; read-only, each with its config field's description
and, where numeric, the range the field declares, which the configuration checks):
  image_topic compressed cmd_topic twist_stamped model providers threads config speed_m_s filter
  branch no_frame_timeout_s segment_time_limit_s watchdog_rate_hz max_frame_age_s max_clock_skew_s
  camera_info_topic odom_topic odom_timeout_s use_tf base_frame base_height_m camera_height_m
  camera_pitch_deg
A parameter given for the node that it does not have, of the wrong type or out of range, a bad
flag or an invalid topic name refuses the start (exit status 1) with a one-line error naming it.
Exit status 4: the watchdog or another callback failed (after a zero command).
QoS: image best effort, keep last 5 (ROS 2's sensor-data profile); camera_info and odometry
best effort, keep last 1; command and status reliable, keep last 1; branch reliable, keep last
10.
"""


def add_parser(sub: Any) -> None:
    """Register ``ros2``."""
    p = sub.add_parser(
        "ros2",
        help="ROS 2 node: sensor_msgs/Image in, geometry_msgs/Twist on /cmd_vel out",
        description="Subscribe to a camera topic (newest frame only), publish Twist (or "
        "TwistStamped) commands, an overlay image (~/overlay) and a JSON status (~/status). "
        "Settings come from, in increasing priority: defaults, --config YAML (Node2Config), "
        "ROS 2 parameters (after --ros-args), flags. On SIGINT / SIGTERM a zero command goes "
        "out before the node stops (exit status 0). The camera's intrinsics come from its "
        "CameraInfo (refused with a warning when they are no real camera's), its mounting from "
        "TF where tf2_ros is installed (else the parameters) and the filter's motion from "
        "odometry when a topic is given. Frames stamped more than max_clock_skew_s (0.1 s) "
        "ahead of this computer's clock get a zero command (a clock fault). Arguments after "
        "--ros-args are rclpy's.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_node_arguments(p, "Node2Config", NODE2_FLAGS)
    p.add_argument(
        "--dds-profile-path",
        action="store_true",
        help="print the path of trailnav's Fast DDS profile for camera frames (export it as "
        "FASTRTPS_DEFAULT_PROFILES_FILE (Jazzy; FASTDDS_DEFAULT_PROFILES_FILE from Kilted on) "
        "for the camera driver too) and exit",
    )
    p.set_defaults(func=cmd_ros2, ros_args=[])


def cmd_ros2(args: argparse.Namespace) -> int:
    """Build the node's configuration, then start the node (which loads the model) and spin."""
    from trailnav.config import load_yaml
    from trailnav.errors import ConfigError
    from trailnav.ros.config import DDS_PROFILE, Node2Config, use_large_frame_profile

    if args.dds_profile_path:
        print(DDS_PROFILE)
        return 0
    cfg = load_yaml(Node2Config, args.config) if args.config else Node2Config()
    flags = checked_flags(cfg, node_flags(args, NODE2_FLAGS), NODE2_FLAGS)  # before rclpy starts
    # Before rclpy starts: frames larger than Fast DDS's default shared-memory segment
    # (0.5 MB; 640x480 rgb8 is 0.9 MB) would go over UDP, where best-effort frames get lost.
    use_large_frame_profile()
    try:
        from trailnav.ros.node2 import run_node2
    except ImportError as err:
        raise ConfigError(
            f"trailnav ros2 needs rclpy ({err}): source /opt/ros/jazzy/setup.bash (Ubuntu's "
            "ros-jazzy-* apt packages), or pip install 'trailnav[ros2]'"
        ) from err
    return run_node2(cfg, flags, list(args.ros_args), args.name)
