"""Outputs of a run: the commands as CSV and JSON, an annotated video, a bag with Twists.

The bag is ROS 1 (``out.bag``) or a ROS 2 bag in MCAP storage (``out_mcap/``).
Sinks write as they go and are closed in a ``finally`` by the runner, so a run that dies
midway keeps everything written so far.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import shutil
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.io.images import SinkError
from trailnav.io.overlay import open_video
from trailnav.types import VelocityCommand

__all__ = ["BAG_FORMATS", "BagSink", "CommandLog", "VideoSink"]

log = logging.getLogger(__name__)


class CommandLog:
    """Commands as CSV rows (written and flushed per frame) and a JSON list at close."""

    FIELDS = ("frame", "stamp_s", "vx_m_s", "vy_m_s", "yaw_rate_rad_s", "status", "reason")

    def __init__(self, csv_path: Path, json_path: Path | None = None) -> None:
        try:
            csv_path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = csv_path.open("w", newline="")
        except OSError as err:
            raise SinkError(f"{csv_path}: cannot write the command log ({err.strerror})") from err
        self._csv = csv.writer(self._fh)
        self._csv.writerow(self.FIELDS)
        self._json_path = json_path
        self.rows: list[dict[str, Any]] = []

    def write(self, frame_id: int, cmd: VelocityCommand) -> None:
        """Append one command."""
        row = {
            "frame": frame_id,
            "stamp_s": round(cmd.stamp, 6),
            "vx_m_s": round(cmd.vx, 6),
            "vy_m_s": round(cmd.vy, 6),
            "yaw_rate_rad_s": round(cmd.yaw_rate, 6),
            "status": cmd.status.value,
            "reason": cmd.reason,
        }
        self.rows.append(row)
        self._csv.writerow(row.values())
        self._fh.flush()

    def close(self) -> None:
        """Close the CSV and write the JSON list."""
        if not self._fh.closed:
            self._fh.close()
        if self._json_path is not None:
            self._json_path.write_text(json.dumps({"commands": self.rows}, indent=1))

    def __enter__(self) -> CommandLog:
        return self

    def __exit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class VideoSink:
    """An mp4 of annotated frames (RGB in), opened on the first frame's size.

    A frame of another size (a source whose frame size changes) is resized to the video's and
    counted in ``resized``, with a warning at the first: OpenCV's writer would drop it silently.

    Raises:
        SinkError: ``fps`` is not a positive finite rate of at most 1000 frames/s.
    """

    MAX_FPS = 1000.0

    def __init__(self, path: Path, fps: float) -> None:
        if not (math.isfinite(fps) and 0 < fps <= self.MAX_FPS):
            raise SinkError(
                f"{path}: video frame rate {fps!r}: expected above 0 and at most "
                f"{self.MAX_FPS:g} frames/s"
            )
        self.path = path
        self.fps = fps
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None  # (width, height)
        self.frames = 0
        self.resized = 0

    def write(self, image_rgb: npt.NDArray[np.uint8]) -> None:
        """Append one frame (resized to the video's size where it differs)."""
        h, w = image_rgb.shape[:2]
        if self._writer is None:
            self._writer = open_video(self.path, self.fps, (w, h))
            self._size = (w, h)
        elif (w, h) != self._size:
            assert self._size is not None
            if not self.resized:
                log.warning(
                    "%s: frame %d is %dx%d, the video is %dx%d; resizing such frames to fit "
                    "(the source changes frame size)",
                    self.path,
                    self.frames,
                    w,
                    h,
                    *self._size,
                )
            image_rgb = np.asarray(
                cv2.resize(image_rgb, self._size, interpolation=cv2.INTER_AREA), np.uint8
            )
            self.resized += 1
        self._writer.write(np.ascontiguousarray(image_rgb[:, :, ::-1]))
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None


BAG_FORMATS = ("ros1", "mcap")


class BagSink:
    """A bag with the input images and the geometry_msgs/Twist commands beside them.

    Args:
        path: ``out.bag`` for a ROS 1 bag; for ``mcap`` a ROS 2 bag folder (``metadata.yaml``
            and ``<folder name>.mcap``, the file Foxglove opens directly).
        fmt: ``ros1`` (rosbag v2.0) or ``mcap`` (ROS 2 bag, MCAP storage, CDR messages).
        image_topic, cmd_topic: where the images (rgb8) and the Twists go.
    """

    def __init__(
        self,
        path: Path,
        image_topic: str = "/camera/color/image_raw",
        cmd_topic: str = "/cmd_vel",
        fmt: str = "ros1",
    ) -> None:
        if fmt not in BAG_FORMATS:
            raise SinkError(f"bag format {fmt!r}: expected one of {BAG_FORMATS}")
        try:
            from rosbags.rosbag1 import Writer as Writer1
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2
            from rosbags.typesys import Stores, get_typestore
        except ImportError as err:  # pragma: no cover - depends on the install
            raise SinkError("writing bags needs rosbags: pip install 'trailnav[ros]'") from err
        self.path = path
        self.fmt = fmt
        self._ros1 = fmt == "ros1"
        self._ts = get_typestore(Stores.ROS1_NOETIC if self._ros1 else Stores.ROS2_JAZZY)
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
        path.parent.mkdir(parents=True, exist_ok=True)
        writer: Any
        try:
            if self._ros1:
                writer = Writer1(path)
            else:
                writer = Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
            writer.open()
        except Exception as err:
            raise SinkError(f"{path}: cannot write a bag here ({err})") from err
        self._writer = writer
        self._img = writer.add_connection(image_topic, "sensor_msgs/msg/Image", typestore=self._ts)
        self._cmd = writer.add_connection(cmd_topic, "geometry_msgs/msg/Twist", typestore=self._ts)
        self._seq = 0

    def _serialize(self, msg: Any) -> bytes:
        if self._ros1:
            return bytes(self._ts.serialize_ros1(msg, msg.__msgtype__))
        return bytes(self._ts.serialize_cdr(msg, msg.__msgtype__))

    def write(self, image_rgb: npt.NDArray[np.uint8], stamp_s: float, cmd: VelocityCommand) -> None:
        """Write one image (rgb8) and the Twist computed from it, at the image's stamp."""
        t = self._ts.types
        sec = int(stamp_s)
        stamp = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=int((stamp_s - sec) * 1e9))
        header_cls = t["std_msgs/msg/Header"]
        if self._ros1:
            header = header_cls(seq=self._seq, stamp=stamp, frame_id="camera")
        else:
            header = header_cls(stamp=stamp, frame_id="camera")
        h, w = image_rgb.shape[:2]
        img = t["sensor_msgs/msg/Image"](
            header=header,
            height=h,
            width=w,
            encoding="rgb8",
            is_bigendian=0,
            step=w * 3,
            data=np.ascontiguousarray(image_rgb).reshape(-1),
        )
        t_ns = max(int(stamp_s * 1e9), 1)
        self._writer.write(self._img, t_ns, self._serialize(img))
        self.write_command(stamp_s, cmd)
        self._seq += 1

    def write_command(self, stamp_s: float, cmd: VelocityCommand) -> None:
        """Write a Twist alone (the zero command that ends a run whose source failed)."""
        t = self._ts.types
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](
            linear=vec(x=cmd.vx, y=cmd.vy, z=0.0), angular=vec(x=0.0, y=0.0, z=cmd.yaw_rate)
        )
        t_ns = max(int(stamp_s * 1e9), 1)
        self._writer.write(self._cmd, t_ns, self._serialize(twist))

    def close(self) -> None:
        """Finish the bag (its index, or the ROS 2 bag's metadata, is written here)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
