"""Outputs of a run: the commands as CSV and JSON, an annotated video, a bag with Twists.

The bag is ROS 1 (``out.bag``) or a ROS 2 bag in MCAP storage (``out_mcap/``).
Sinks write as they go and are closed in a ``finally`` by the runner, so a run that dies
midway keeps everything written so far. Every write is checked: one that fails (a full disk,
OpenCV's video writer refusing a frame) raises :class:`SinkError` naming the file and the
cause, and marks the sink ``failed``; :meth:`discard` then removes what it wrote. JSON is
strict (:func:`write_json`): NaN and infinities are written as null.
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import math
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.io.bags import BagWriter
from trailnav.io.images import SinkError
from trailnav.io.overlay import open_video
from trailnav.types import VelocityCommand

__all__ = ["BAG_FORMATS", "BagSink", "CommandLog", "VideoSink", "json_safe", "write_json"]

log = logging.getLogger(__name__)


def json_safe(value: Any) -> Any:
    """``value`` with every NaN or infinite float (numpy's included) replaced by None.

    >>> json_safe({"iou": float("nan"), "n": [1, float("inf"), 0.5]})
    {'iou': None, 'n': [1, None, 0.5]}
    """
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def write_json(path: Path, value: Any, indent: int | None = 2) -> None:
    """Write ``value`` as strict JSON (non-finite numbers as null), flushed to the disk.

    Raises:
        SinkError: the file cannot be written (naming it and the cause: a full disk, ...).
    """
    text = json.dumps(json_safe(value), indent=indent, allow_nan=False)
    try:
        with path.open("w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as err:
        raise SinkError(f"{path}: cannot write ({err.strerror or err})") from err


def _os_error(path: Path, what: str, err: OSError) -> SinkError:
    return SinkError(f"{path}: cannot {what} ({err.strerror or err})")


class CommandLog:
    """Commands as CSV rows (written and flushed per frame) and a JSON list at close."""

    FIELDS = ("frame", "stamp_s", "vx_m_s", "vy_m_s", "yaw_rate_rad_s", "status", "reason")

    def __init__(self, csv_path: Path, json_path: Path | None = None) -> None:
        self.path = csv_path
        try:
            csv_path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = csv_path.open("w", newline="")
        except OSError as err:
            raise SinkError(f"{csv_path}: cannot write the command log ({err.strerror})") from err
        self._csv = csv.writer(self._fh)
        self._json_path = json_path
        self.rows: list[dict[str, Any]] = []
        self.failed = False
        self._flushed(lambda: self._csv.writerow(self.FIELDS))

    def _flushed(self, write: Any) -> None:
        try:
            write()
            self._fh.flush()
        except OSError as err:
            self.failed = True
            raise _os_error(self.path, "write the command log", err) from err

    def write(self, frame_id: int, cmd: VelocityCommand) -> None:
        """Append one command (the CSV row is flushed at once).

        Raises:
            SinkError: the row cannot be written (a full disk, ...).
        """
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
        self._flushed(lambda: self._csv.writerow(row.values()))

    def close(self) -> None:
        """Close the CSV (synced to the disk) and write the JSON list.

        After a failed write the CSV is written again from the rows kept in memory, so a
        log whose disk filled up and then had room again (the failed video removed) is
        complete, its final zero row included.

        Raises:
            SinkError: either file cannot be finished.
        """
        if not self._fh.closed:
            try:
                self._fh.flush()
                os.fsync(self._fh.fileno())
            except OSError:
                self.failed = True
            finally:
                try:
                    self._fh.close()
                except OSError:  # what it held is rewritten below
                    self.failed = True
        if self.failed:
            try:
                with self.path.open("w", newline="") as fh:
                    writer = csv.writer(fh)
                    writer.writerow(self.FIELDS)
                    writer.writerows(row.values() for row in self.rows)
                    fh.flush()
                    os.fsync(fh.fileno())
            except OSError as err:
                raise _os_error(self.path, "write the command log", err) from err
            self.failed = False
        if self._json_path is not None:
            write_json(self._json_path, {"commands": self.rows}, indent=1)

    def discard(self) -> None:
        """Close without finishing and remove both files (after a failed write)."""
        if not self._fh.closed:
            with contextlib.suppress(OSError):  # the data is being thrown away
                self._fh.close()
        for path in (self.path, self._json_path):
            if path is not None:
                path.unlink(missing_ok=True)

    def __enter__(self) -> CommandLog:
        return self

    def __exit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _space(path: Path) -> str:
    """What the disk holding ``path`` has left, for an error message."""
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        return "the free space of its disk is unknown"
    if free < 1 << 20:
        return f"no space left on the device: {free} bytes free"
    return f"{free / 1e6:.0f} MB free on its disk"


class VideoSink:
    """An mp4 of annotated frames (RGB in), opened on the first frame's size.

    A frame of another size (a source whose frame size changes) is resized to the video's and
    counted in ``resized``, with a warning at the first: OpenCV's writer would drop it silently.
    Every frame's write is checked (OpenCV's writer only warns), and :meth:`close` reads the
    finished file's frame count back, so a video cut short by a full disk is an error.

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
        self.failed = False

    def _fail(self, message: str) -> SinkError:
        self.failed = True
        return SinkError(f"{self.path}: {message} ({_space(self.path)})")

    def write(self, image_rgb: npt.NDArray[np.uint8]) -> None:
        """Append one frame (resized to the video's size where it differs).

        Raises:
            SinkError: the writer cannot be opened or did not take the frame (a full disk).
        """
        h, w = image_rgb.shape[:2]
        if self._writer is None:
            try:
                self._writer = open_video(self.path, self.fps, (w, h))
            except SinkError as err:
                self.failed = True
                raise SinkError(f"{err} ({_space(self.path)})") from err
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
        ok: Any = self._writer.write(np.ascontiguousarray(image_rgb[:, :, ::-1]))
        # OpenCV 5 returns whether the frame went out; OpenCV 4 returns None, and a full disk
        # is all that can be seen from here (the frame count is checked at close either way).
        if ok is False or (ok is None and shutil.disk_usage(self.path.parent).free == 0):
            raise self._fail(f"OpenCV could not write frame {self.frames} of the video")
        self.frames += 1

    def close(self) -> None:
        """Finish the file and check that it holds every frame written.

        Raises:
            SinkError: the finished file is not a video of every frame (a full disk).
        """
        if self._writer is None:
            return
        self._writer.release()
        self._writer = None
        cap = cv2.VideoCapture(str(self.path))
        found = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
        cap.release()
        if found < self.frames:
            raise self._fail(
                f"the finished video holds {found} of the {self.frames} frames written, "
                "OpenCV could not finish it"
            )

    def discard(self) -> None:
        """Close without finishing and remove the file (after a failed write)."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self.path.unlink(missing_ok=True)


BAG_FORMATS = ("ros1", "mcap")


class BagSink:
    """A bag with the input images and the geometry_msgs/Twist commands beside them.

    Every write is checked: a failed one (a full disk) raises :class:`SinkError` and marks
    the sink ``failed``.

    Args:
        path: a new path (an existing one is refused, never replaced): ``out.bag`` for a ROS 1
            bag; for ``mcap`` a ROS 2 bag folder (``metadata.yaml``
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
        self.path = path
        self.fmt = fmt
        self._bag = BagWriter(path, fmt)
        self._img = self._bag.topic(image_topic, "sensor_msgs/msg/Image")
        self._cmd = self._bag.topic(cmd_topic, "geometry_msgs/msg/Twist")

    @property
    def failed(self) -> bool:
        """Whether a write failed."""
        return self._bag.failed

    def write(self, image_rgb: npt.NDArray[np.uint8], stamp_s: float, cmd: VelocityCommand) -> None:
        """Write one image (rgb8) and the Twist computed from it, at the image's stamp."""
        self._bag.write(self._img, stamp_s, self._bag.image(stamp_s, "camera", image_rgb))
        self.write_command(stamp_s, cmd)

    def write_command(self, stamp_s: float, cmd: VelocityCommand) -> None:
        """Write a Twist alone (the zero command that ends a run whose source failed)."""
        t = self._bag.types
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](
            linear=vec(x=cmd.vx, y=cmd.vy, z=0.0), angular=vec(x=0.0, y=0.0, z=cmd.yaw_rate)
        )
        self._bag.write(self._cmd, stamp_s, twist)

    def close(self) -> None:
        """Finish the bag (its index, or the ROS 2 bag's metadata, is written here).

        Raises:
            SinkError: the index or the metadata cannot be written (a full disk).
        """
        self._bag.close()

    def discard(self) -> None:
        """Remove the bag without finishing it (after a failed write)."""
        self._bag.discard()
