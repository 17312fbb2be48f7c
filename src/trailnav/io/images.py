"""Decoding camera messages into RGB frames (shared by the bag reader and the ROS node)."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import TrailnavError

__all__ = [
    "ENCODINGS",
    "SinkError",
    "SourceError",
    "bgr_to_rgb",
    "decode_compressed",
    "decode_ros_image",
]

# sensor_msgs/Image encodings we turn into RGB, with their channel count.
ENCODINGS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}


class SourceError(TrailnavError):
    """A frame source is missing, unreadable, or delivers data we cannot decode."""


class SinkError(TrailnavError):
    """An output (video, command log, bag) cannot be written."""


def decode_ros_image(
    encoding: str,
    height: int,
    width: int,
    step: int,
    data: bytes | npt.NDArray[np.uint8],
    where: str,
) -> npt.NDArray[np.uint8]:
    """RGB uint8 (H, W, 3) from the fields of a sensor_msgs/Image.

    Args:
        where: the topic or file, named in errors.

    Raises:
        SourceError: unknown encoding, empty data, or a size that does not match the header.
    """
    if encoding not in ENCODINGS:
        raise SourceError(
            f"{where}: image encoding {encoding!r} is not handled; expected one of "
            f"{sorted(ENCODINGS)} (set the camera driver to rgb8 or bgr8)"
        )
    if height <= 0 or width <= 0:
        raise SourceError(f"{where}: image size {width}x{height} is empty")
    ch = ENCODINGS[encoding]
    buf = np.frombuffer(data, dtype=np.uint8) if isinstance(data, bytes | bytearray) else data
    buf = np.asarray(buf, dtype=np.uint8).ravel()
    if step < width * ch:
        raise SourceError(f"{where}: step {step} is smaller than width x channels {width * ch}")
    if buf.size != step * height:
        raise SourceError(
            f"{where}: {buf.size} bytes of data for a {width}x{height} {encoding} image "
            f"with step {step} (expected {step * height})"
        )
    img = buf.reshape(height, step)[:, : width * ch].reshape(height, width, ch)  # (H, W, C)
    if encoding == "rgb8":
        return np.ascontiguousarray(img)
    if encoding == "bgr8":
        return np.ascontiguousarray(img[:, :, ::-1])
    if encoding == "rgba8":
        return np.ascontiguousarray(img[:, :, :3])
    if encoding == "bgra8":
        return np.ascontiguousarray(img[:, :, 2::-1])
    return np.ascontiguousarray(np.repeat(img, 3, axis=2))  # mono8


def decode_compressed(data: bytes | npt.NDArray[np.uint8], where: str) -> npt.NDArray[np.uint8]:
    """RGB uint8 (H, W, 3) from a sensor_msgs/CompressedImage payload (JPEG or PNG)."""
    buf = np.frombuffer(data, dtype=np.uint8) if isinstance(data, bytes | bytearray) else data
    buf = np.asarray(buf, dtype=np.uint8).ravel()
    if buf.size == 0:
        raise SourceError(f"{where}: compressed image with no data")
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if img is None:
        raise SourceError(f"{where}: compressed image data is not a JPEG or PNG OpenCV can decode")
    return bgr_to_rgb(img)


def bgr_to_rgb(img: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    """OpenCV's BGR (H, W, 3) as an RGB uint8 array."""
    return np.ascontiguousarray(np.asarray(img, dtype=np.uint8)[:, :, ::-1])
