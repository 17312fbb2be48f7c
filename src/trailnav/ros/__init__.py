"""The ROS 1 node: the only place in trailnav that imports rospy."""

__all__ = ["NodeConfig"]

from trailnav.ros.config import NodeConfig
