"""Configuration of the ROS node (no rospy import here, so it can be read anywhere)."""

from __future__ import annotations

from dataclasses import dataclass, field

from trailnav.config import NavigationConfig

__all__ = ["Node2Config", "NodeConfig"]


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
        watchdog_s: no frame for this long -> zero Twist, repeated until frames return.
        max_frame_age_s: frames older than this when processing starts are dropped.
        buff_size_bytes: receive buffer; must hold at least one frame or rospy drops data.
    """

    image_topic: str = "/camera/color/image_raw"
    compressed: bool | None = None
    cmd_topic: str = "/cmd_vel"
    overlay_topic: str = "~overlay"
    status_topic: str = "~status"
    model: str = ""
    providers: str = "cpu"
    watchdog_s: float = 0.5
    max_frame_age_s: float = 0.25
    watchdog_rate_hz: float = 20.0
    buff_size_bytes: int = 1 << 24
    navigation: NavigationConfig = field(default_factory=NavigationConfig)

    @property
    def subscribes_compressed(self) -> bool:
        """``compressed``, or (unset) whether the image topic ends in ``compressed``."""
        if self.compressed is not None:
            return self.compressed
        return self.image_topic.rstrip("/").endswith("compressed")


@dataclass(frozen=True)
class Node2Config(NodeConfig):
    """Topics, timing and the navigation configuration of ``trailnav ros2``.

    As :class:`NodeConfig`, with ROS 2 names for the node's own topics, and:

    Attributes:
        twist_stamped: publish geometry_msgs/TwistStamped (header: now, ``base_frame``).
        base_frame: the body frame named in TwistStamped headers.
    """

    overlay_topic: str = "~/overlay"
    status_topic: str = "~/status"
    twist_stamped: bool = False
    base_frame: str = "base_link"
