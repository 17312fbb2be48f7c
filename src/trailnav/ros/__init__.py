"""The ROS 1 and ROS 2 nodes and their benchmarks: the only package that imports rospy or rclpy."""

__all__ = ["NodeConfig"]

from trailnav.ros.config import NodeConfig
