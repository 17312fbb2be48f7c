"""The ROS 1 and ROS 2 nodes: the only package that imports rospy or rclpy at module level."""

__all__ = ["NodeConfig"]

from trailnav.ros.config import NodeConfig
