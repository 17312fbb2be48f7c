"""Writing ROS bags with ``rosbags`` (no ROS installation needed).

:class:`BagWriter` opens one bag, ROS 1 (``rosbag`` v2.0) or ROS 2 (CDR messages in MCAP or
sqlite3 storage), builds the messages a robot publishes (images, CameraInfo, odometry, static
transforms) in that bag's type system, and checks every write: a failed one (a full disk)
raises :class:`SinkError` naming the file and the cause and marks the writer ``failed``.

A ROS 2 bag is a folder (``metadata.yaml`` beside ``<folder name>.mcap`` or ``.db3``), as
``ros2 bag record`` writes it, or one storage file (``walk.mcap``, ``walk.db3``): the file alone
holds the topics, their types and message definitions, and rosbags, Foxglove and ``trailnav
run --source`` read it as it is. A file bag is written in a hidden folder beside it and moved
into place when it is closed, so no file under the final name is ever half-written.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera, transform_of_mount
from trailnav.io.images import SinkError

__all__ = ["BAG_FORMATS", "BAG_SUFFIXES", "BagWriter", "bag_format_of"]

BAG_FORMATS = ("ros1", "mcap", "sqlite3")
BAG_SUFFIXES = {".bag": "ros1", ".mcap": "mcap", ".db3": "sqlite3"}
_STORAGE_SUFFIX = {"mcap": ".mcap", "sqlite3": ".db3"}


def bag_format_of(path: Path) -> str:
    """The bag format a file name asks for: ``.bag`` ROS 1, ``.mcap`` or ``.db3`` ROS 2.

    Raises:
        SinkError: any other suffix.
    """
    fmt = BAG_SUFFIXES.get(path.suffix)
    if fmt is None:
        raise SinkError(
            f"{path}: a bag's name ends in one of {', '.join(BAG_SUFFIXES)} "
            "(ROS 1, ROS 2 MCAP, ROS 2 sqlite3)"
        )
    return fmt


def _os_error(path: Path, what: str, err: OSError) -> SinkError:
    return SinkError(f"{path}: cannot {what} ({err.strerror or err})")


def split_stamp(stamp_s: float) -> tuple[int, int]:
    """(sec, nanosec) of a stamp in seconds, to the nearest nanosecond (never negative).

    >>> split_stamp(12.25)
    (12, 250000000)
    """
    ns = max(round(stamp_s * 1e9), 0)
    return ns // 1_000_000_000, ns % 1_000_000_000


class BagWriter:
    """One bag being written: topics, messages in its type system, checked writes.

    Args:
        path: a new path (an existing one is refused, never replaced): the ROS 1 file, the
            ROS 2 bag folder, or with ``single_file`` the ROS 2 storage file.
        fmt: ``ros1``, ``mcap`` or ``sqlite3``.
        single_file: ROS 2 only: write the storage file alone at ``path`` (no folder, no
            ``metadata.yaml``).
        compress: MCAP only: zstd-compress the file's chunks (MCAP's own compression, which
            every MCAP reader undoes; the messages stay plain CDR).

    Raises:
        SinkError: rosbags is missing, the path exists, or the bag cannot be opened there.
    """

    def __init__(
        self, path: Path, fmt: str, single_file: bool = False, compress: bool = False
    ) -> None:
        if fmt not in BAG_FORMATS:
            raise SinkError(f"bag format {fmt!r}: expected one of {BAG_FORMATS}")
        if single_file and fmt == "ros1":
            raise SinkError(f"{path}: a ROS 1 bag is always one file; single_file is ROS 2's")
        try:
            from rosbags.rosbag1 import Writer as Writer1
            from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2
            from rosbags.typesys import Stores, get_typestore
        except ImportError as err:  # pragma: no cover - depends on the install
            raise SinkError("writing bags needs rosbags: pip install 'trailnav[ros]'") from err
        self.path = path
        self.fmt = fmt
        self.ros1 = fmt == "ros1"
        self._ts = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_JAZZY)
        if path.exists():  # never a bag over a file that might be the input
            raise SinkError(f"{path}: exists; a bag is written to a new path only")
        # A single-file bag is written as a folder beside it and moved into place at close.
        self._folder = path.parent / f".{path.name}.partial" if single_file else None
        writer: Any
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if self._folder is not None and self._folder.exists():
                shutil.rmtree(self._folder)  # left by a run that was killed
            if self.ros1:
                writer = Writer1(path)
            else:
                plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
                writer = Writer2(self._folder or path, version=9, storage_plugin=plugin)
                if compress and fmt == "mcap":
                    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            writer.open()
        except Exception as err:
            raise SinkError(f"{path}: cannot write a bag here ({err})") from err
        self._writer: Any = writer
        self._qos: Any = None
        self.failed = False
        self._seq = 0

    @property
    def types(self) -> Any:
        """The message classes of this bag's type system, by name (``sensor_msgs/msg/Image``)."""
        return self._ts.types

    def topic(self, name: str, msgtype: str, latched: bool = False) -> Any:
        """Add a topic and return its connection.

        ``latched``: a transient-local (ROS 1: latching) publisher's, as ``/tf_static``'s, so a
        player sends its messages to late subscribers too.
        """
        if self.ros1:
            return self._writer.add_connection(
                name, msgtype, typestore=self._ts, latching=1 if latched else None
            )
        qos: Sequence[Any] = ()
        if latched:
            from rosbags.interfaces import (
                Qos,
                QosDurability,
                QosHistory,
                QosLiveliness,
                QosReliability,
                QosTime,
            )

            never = QosTime(0x7FFFFFFF, 0xFFFFFFFF)
            qos = [
                Qos(
                    QosHistory.KEEP_LAST,
                    1,
                    QosReliability.RELIABLE,
                    QosDurability.TRANSIENT_LOCAL,
                    never,
                    never,
                    QosLiveliness.AUTOMATIC,
                    never,
                    False,
                )
            ]
        return self._writer.add_connection(
            name, msgtype, typestore=self._ts, offered_qos_profiles=qos
        )

    # ------------------------------------------------------------------------------ messages
    def header(self, stamp_s: float, frame_id: str) -> Any:
        """A std_msgs/Header (ROS 1: with a running ``seq``)."""
        t = self._ts.types
        sec, nanosec = split_stamp(stamp_s)
        stamp = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        if self.ros1:
            self._seq += 1
            return t["std_msgs/msg/Header"](seq=self._seq - 1, stamp=stamp, frame_id=frame_id)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def image(self, stamp_s: float, frame_id: str, image_rgb: npt.NDArray[np.uint8]) -> Any:
        """A sensor_msgs/Image, rgb8, of an (H, W, 3) uint8 RGB array."""
        if image_rgb.ndim != 3 or image_rgb.shape[2] != 3 or image_rgb.dtype != np.uint8:
            raise SinkError(
                f"{self.path}: an rgb8 image is (H, W, 3) uint8, got {image_rgb.shape} "
                f"{image_rgb.dtype}"
            )
        h, w = image_rgb.shape[:2]
        return self._ts.types["sensor_msgs/msg/Image"](
            header=self.header(stamp_s, frame_id),
            height=h,
            width=w,
            encoding="rgb8",
            is_bigendian=0,
            step=w * 3,
            data=np.ascontiguousarray(image_rgb).reshape(-1),
        )

    def camera_info(self, stamp_s: float, frame_id: str, camera: Camera) -> Any:
        """A sensor_msgs/CameraInfo of a pinhole camera without distortion (plumb_bob, D = 0).

        K and P use the camera's intrinsics (pixel centres at integer coordinates, as both
        trailnav and ROS count them); R is the identity.
        """
        t = self._ts.types
        k = camera.K.reshape(-1)
        p = np.concatenate([camera.K, np.zeros((3, 1))], axis=1).reshape(-1)
        fields = {
            "d": np.zeros(5),
            "k": k,
            "r": np.eye(3).reshape(-1),
            "p": p,
        }
        if self.ros1:
            fields = {name.upper(): v for name, v in fields.items()}
        return t["sensor_msgs/msg/CameraInfo"](
            header=self.header(stamp_s, frame_id),
            height=camera.height,
            width=camera.width,
            distortion_model="plumb_bob",
            binning_x=0,
            binning_y=0,
            roi=t["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
            **fields,
        )

    def _pose(self, xyz: Sequence[float], xyzw: Sequence[float]) -> Any:
        t = self._ts.types
        return t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=xyz[0], y=xyz[1], z=xyz[2]),
            orientation=t["geometry_msgs/msg/Quaternion"](
                x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3]
            ),
        )

    def odometry(
        self,
        stamp_s: float,
        pose_xy_yaw: tuple[float, float, float],
        twist_vx_vy_wz: tuple[float, float, float],
        frame_id: str = "odom",
        child_frame_id: str = "base_link",
    ) -> Any:
        """A nav_msgs/Odometry of a planar body: pose in ``frame_id``, twist in the body frame.

        The covariances are zero (not estimated).
        """
        t = self._ts.types
        x, y, yaw = pose_xy_yaw
        vx, vy, wz = twist_vx_vy_wz
        vec = t["geometry_msgs/msg/Vector3"]
        q = (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))
        return t["nav_msgs/msg/Odometry"](
            header=self.header(stamp_s, frame_id),
            child_frame_id=child_frame_id,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=self._pose((x, y, 0.0), q), covariance=np.zeros(36)
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](
                    linear=vec(x=vx, y=vy, z=0.0), angular=vec(x=0.0, y=0.0, z=wz)
                ),
                covariance=np.zeros(36),
            ),
        )

    def camera_mount(self, stamp_s: float, parent: str, child: str, camera: Camera) -> Any:
        """A tf2_msgs/TFMessage with the one transform ``parent`` -> ``child``.

        The transform is the camera's optical frame on the body
        (:func:`~trailnav.camera.transform_of_mount`).
        """
        t = self._ts.types
        if "tf2_msgs/msg/TFMessage" not in t:
            raise SinkError(f"{self.path}: this bag's type system has no tf2_msgs/TFMessage")
        xyz, q = transform_of_mount(camera)
        tf = t["geometry_msgs/msg/TransformStamped"](
            header=self.header(stamp_s, parent),
            child_frame_id=child,
            transform=t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                rotation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )
        return t["tf2_msgs/msg/TFMessage"](transforms=[tf])

    # ------------------------------------------------------------------------------- writing
    def write(self, connection: Any, stamp_s: float, msg: Any) -> None:
        """Serialize ``msg`` and write it on ``connection`` at ``stamp_s`` (the log time).

        Raises:
            SinkError: the bag is closed or the write failed (a full disk).
        """
        if self._writer is None:
            raise SinkError(f"{self.path}: the bag is closed")
        if self.ros1:
            data = bytes(self._ts.serialize_ros1(msg, msg.__msgtype__))
        else:
            data = bytes(self._ts.serialize_cdr(msg, msg.__msgtype__))
        t_ns = max(round(stamp_s * 1e9), 1)
        try:
            self._writer.write(connection, t_ns, data)
        except OSError as err:
            self.failed = True
            raise _os_error(self.path, "write to the bag", err) from err

    def close(self) -> None:
        """Finish the bag and, for a single-file bag, move the file into place.

        The index (ROS 1, MCAP) or the ROS 2 bag's metadata is written here.

        Raises:
            SinkError: the index or the metadata cannot be written (a full disk).
        """
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        try:
            writer.close()
            if self._folder is not None:
                storage = self._folder / f"{self._folder.name}{_STORAGE_SUFFIX[self.fmt]}"
                os.replace(storage, self.path)
                shutil.rmtree(self._folder)
        except OSError as err:
            self.failed = True
            raise _os_error(self.path, "finish the bag", err) from err

    def discard(self) -> None:
        """Remove the bag without finishing it (after a failed write).

        Its files are emptied first: an open file that is only unlinked keeps its space.
        """
        for root in (self.path, self._folder):
            if root is None:
                continue
            files = sorted(root.rglob("*")) if root.is_dir() else [root]
            for f in files:
                with contextlib.suppress(OSError):
                    if f.is_file():
                        os.truncate(f, 0)
            if root.is_dir():
                shutil.rmtree(root, ignore_errors=True)
            else:
                root.unlink(missing_ok=True)
        # Not the writer's close: it would write its buffered chunk and index again. Its file
        # handles close with it.
        self._writer = None
