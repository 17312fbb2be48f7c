"""Frame sources (image folders, videos, ROS bags, cameras) and sinks (videos, commands, bags)."""

from trailnav.io.images import SourceError, decode_ros_image
from trailnav.io.sources import (
    BagSource,
    FrameSource,
    ImageFolderSource,
    VideoSource,
    open_source,
    register_source,
)

__all__ = [
    "BagSource",
    "FrameSource",
    "ImageFolderSource",
    "SourceError",
    "VideoSource",
    "decode_ros_image",
    "open_source",
    "register_source",
]
