"""A recorded walk: the camera's images, its calibration and mounting, and the body's odometry.

Read from one ROS 1 bag, ROS 2 sqlite3 bag or MCAP file with ``rosbags`` (no ROS installation):

- images: ``sensor_msgs/Image`` or ``CompressedImage`` (read by :class:`~trailnav.io.BagSource`);
- calibration: the first ``sensor_msgs/CameraInfo`` (optional);
- odometry: ``nav_msgs/Odometry``, the body's pose in the odometry frame (required);
- mounting: ``/tf_static``, the chain of transforms from the base frame to the image's frame
  (optional: the caller falls back to a configured camera).

Problems are raised as :class:`SourceError` naming the bag and the topic.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.camera import MountPose, mount_from_transform, quaternion_from_rotation
from trailnav.errors import CameraError
from trailnav.io.images import SourceError
from trailnav.io.sources import IMAGE_TYPES, BagSource
from trailnav.types import Frame

__all__ = ["Odometry", "WalkBag", "read_walk"]

F64 = npt.NDArray[np.float64]
ODOM_TYPE = "nav_msgs/msg/Odometry"
INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TYPE = "tf2_msgs/msg/TFMessage"


def _yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _rotation(q: tuple[float, float, float, float]) -> F64:
    x, y, z, w = np.asarray(q, dtype=np.float64) / max(float(np.linalg.norm(q)), 1e-12)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class Odometry:
    """The body's planar pose in the odometry frame over time.

    Attributes:
        t_s: (N,) stamps, increasing.
        x_m, y_m: (N,) position.
        yaw_rad: (N,) heading, unwrapped (continuous).
    """

    t_s: F64
    x_m: F64
    y_m: F64
    yaw_rad: F64

    def pose_at(self, t_s: float) -> tuple[float, float, float] | None:
        """The pose (x, y, yaw) at ``t_s``, interpolated; None outside the recorded span."""
        if not self.t_s[0] <= t_s <= self.t_s[-1]:
            return None
        return (
            float(np.interp(t_s, self.t_s, self.x_m)),
            float(np.interp(t_s, self.t_s, self.y_m)),
            float(np.interp(t_s, self.t_s, self.yaw_rad)),
        )

    def arc_length_m(self) -> F64:
        """(N,) distance walked from the first pose."""
        step = np.hypot(np.diff(self.x_m), np.diff(self.y_m))
        return np.concatenate([[0.0], np.cumsum(step)])


@dataclass(frozen=True)
class WalkBag:
    """What :func:`read_walk` found in a bag.

    Attributes:
        path: the bag.
        image_topic: the image topic; ``images`` reads it.
        image_frame: the images' ``header.frame_id``.
        n_images: image messages on the topic.
        odometry: the body's poses.
        intrinsics: (width, height, fx, fy, cx, cy) of the first CameraInfo, or None.
        mount: the camera's mounting from ``/tf_static``, or None.
        mount_source: where ``mount`` came from, or why there is none, in words.
    """

    path: Path
    image_topic: str
    image_frame: str
    n_images: int
    odometry: Odometry
    intrinsics: tuple[int, int, float, float, float, float] | None
    mount: MountPose | None
    mount_source: str

    def images(self, period_s: float = 0.0) -> Iterator[Frame]:
        """The image frames, at most one per ``period_s`` of stamp time (0: all)."""
        last = -math.inf
        for frame in BagSource(self.path, self.image_topic):
            if frame.stamp_s - last >= period_s - 1e-6:
                last = frame.stamp_s
                yield frame


def _stamp(msg: Any, t_ns: int) -> float:
    st = msg.header.stamp
    stamp = st.sec + st.nanosec * 1e-9
    return float(stamp) if stamp > 0 else t_ns * 1e-9


def _topics(reader: Any, msgtype: str) -> list[str]:
    return sorted({c.topic for c in reader.connections if c.msgtype == msgtype})


def _connections(reader: Any, path: Path, topic: str, types: tuple[str, ...], what: str) -> Any:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = sorted({c.topic for c in reader.connections if c.msgtype in types})
        raise SourceError(
            f"{path}: no {what} topic {topic!r}; {what} topics in this bag: {have or 'none'} "
            f"(pass the right one with its flag)"
        )
    bad = [c.msgtype for c in conns if c.msgtype not in types]
    if bad:
        raise SourceError(f"{path}: topic {topic!r} carries {bad[0]}, expected {types[0]}")
    return conns


def _read_odometry(reader: Any, path: Path, topic: str) -> Odometry:
    conns = _connections(reader, path, topic, (ODOM_TYPE,), "odometry")
    rows = []
    for conn, t_ns, raw in reader.messages(connections=conns):
        msg: Any = reader.deserialize(raw, conn.msgtype)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        rows.append((_stamp(msg, t_ns), p.x, p.y, _yaw(q.x, q.y, q.z, q.w)))
    arr = np.array(sorted(rows), dtype=np.float64).reshape(-1, 4)
    arr = arr[np.isfinite(arr).all(axis=1)]
    if len(arr) >= 2:
        keep = np.concatenate([[True], np.diff(arr[:, 0]) > 0])  # one pose per stamp
        arr = arr[keep]
    if len(arr) < 2:
        raise SourceError(
            f"{path}: odometry topic {topic!r} holds {len(arr)} usable pose(s); a walk needs the "
            "body's pose over time (nav_msgs/Odometry)"
        )
    return Odometry(arr[:, 0], arr[:, 1], arr[:, 2], np.unwrap(arr[:, 3]))


def _first_intrinsics(
    reader: Any, path: Path, topic: str
) -> tuple[int, int, float, float, float, float] | None:
    conns = [c for c in reader.connections if c.topic == topic and c.msgtype == INFO_TYPE]
    for conn, _t, raw in reader.messages(connections=conns):
        msg: Any = reader.deserialize(raw, conn.msgtype)
        k = [float(v) for v in (msg.k if hasattr(msg, "k") else msg.K)]  # ROS 2 / ROS 1
        if k[0] > 0 and k[4] > 0:
            return (int(msg.width), int(msg.height), k[0], k[4], k[2], k[5])
    return None


def _image_frame(reader: Any, conns: Any) -> str:
    for conn, _t, raw in reader.messages(connections=conns):
        msg: Any = reader.deserialize(raw, conn.msgtype)
        return str(msg.header.frame_id)
    return ""


def _mount_from_tf(
    reader: Any, topic: str, base_frame: str, child: str
) -> tuple[MountPose | None, str]:
    """The mounting base_frame -> child from the static transforms' chain, or (None, why)."""
    conns = [c for c in reader.connections if c.topic == topic and c.msgtype == TF_TYPE]
    if not conns:
        return None, f"no {topic} in the bag"
    parent_of: dict[str, tuple[str, F64, F64]] = {}
    for conn, _t, raw in reader.messages(connections=conns):
        msg: Any = reader.deserialize(raw, conn.msgtype)
        for tf in msg.transforms:
            t, q = tf.transform.translation, tf.transform.rotation
            rot = _rotation((q.x, q.y, q.z, q.w))
            parent_of[tf.child_frame_id.lstrip("/")] = (
                tf.header.frame_id.lstrip("/"),
                rot,
                np.array([t.x, t.y, t.z]),
            )
    frame, rot, trans = child.lstrip("/"), np.eye(3), np.zeros(3)
    base = base_frame.lstrip("/")
    for _ in range(len(parent_of) + 1):
        if frame == base:
            try:
                return mount_from_transform(
                    trans, quaternion_from_rotation(rot)
                ), f"{topic} {base} -> {child}"
            except CameraError as err:
                return None, f"{topic} {base} -> {child}: {err}"
        if frame not in parent_of:
            break
        parent, r, t = parent_of[frame]
        rot, trans = r @ rot, r @ trans + t  # parent <- frame <- child
        frame = parent
    return None, f"no chain of transforms {base} -> {child!r} in {topic}"


def read_walk(
    path: str | Path,
    *,
    image_topic: str = "/camera/image_raw",
    info_topic: str = "/camera/camera_info",
    odom_topic: str = "/odom",
    tf_topic: str = "/tf_static",
    base_frame: str = "base_link",
) -> WalkBag:
    """Read a walk's odometry, calibration and mounting (the images are read later, lazily).

    Raises:
        SourceError: no such bag, a bag rosbags cannot read, or no image or odometry topic
            (the message names the topic and lists the bag's topics of that type).
    """
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as err:  # pragma: no cover - depends on the install
        raise SourceError("reading bags needs rosbags: pip install 'trailnav[ros]'") from err
    bag = Path(path)
    if not bag.exists():
        raise SourceError(f"{bag}: no such bag")
    try:
        with AnyReader([bag]) as reader:
            images = _connections(reader, bag, image_topic, IMAGE_TYPES, "image")
            n_images = sum(c.msgcount for c in images)
            if n_images == 0:
                raise SourceError(f"{bag}: image topic {image_topic!r} holds no message")
            odometry = _read_odometry(reader, bag, odom_topic)
            intrinsics = _first_intrinsics(reader, bag, info_topic)
            frame = _image_frame(reader, images)
            mount, source = _mount_from_tf(reader, tf_topic, base_frame, frame)
    except SourceError:
        raise
    except Exception as err:  # rosbags raises its own hierarchy per format
        raise SourceError(f"{bag}: cannot read this bag ({err})") from err
    return WalkBag(bag, image_topic, frame, n_images, odometry, intrinsics, mount, source)
