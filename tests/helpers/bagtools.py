"""Write small real ROS 1 / ROS 2 bags with rosbags for the tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS1_NOETIC)
Image = TS.types["sensor_msgs/msg/Image"]
CompressedImage = TS.types["sensor_msgs/msg/CompressedImage"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]


def image_msg(img_rgb: np.ndarray, stamp_s: float, encoding: str = "rgb8", seq: int = 0):
    data = img_rgb if encoding == "rgb8" else img_rgb[:, :, ::-1]
    h, w = img_rgb.shape[:2]
    sec = int(stamp_s)
    header = Header(
        seq=seq, stamp=Time(sec=sec, nanosec=int((stamp_s - sec) * 1e9)), frame_id="cam"
    )
    return Image(
        header=header,
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=w * 3,
        data=np.ascontiguousarray(data).reshape(-1),
    )


def compressed_msg(img_rgb: np.ndarray, stamp_s: float):
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img_rgb, cv2.COLOR_RGB2BGR))
    assert ok
    sec = int(stamp_s)
    header = Header(seq=0, stamp=Time(sec=sec, nanosec=int((stamp_s - sec) * 1e9)), frame_id="cam")
    return CompressedImage(header=header, format="png", data=buf.reshape(-1))


def write_ros1_bag(path: Path, topic: str, msgs: list, msgtype: str) -> Path:
    from rosbags.rosbag1 import Writer

    with Writer(path) as writer:
        conn = writer.add_connection(topic, msgtype, typestore=TS)
        other = writer.add_connection("/imu", "std_msgs/msg/String", typestore=TS)
        for i, m in enumerate(msgs):
            t_ns = int((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * 1e9) + 1
            writer.write(conn, t_ns, TS.serialize_ros1(m, msgtype))
            writer.write(
                other,
                t_ns,
                TS.serialize_ros1(
                    TS.types["std_msgs/msg/String"](data=str(i)), "std_msgs/msg/String"
                ),
            )
    return path


def write_ros2_bag(
    path: Path, topic: str, msgs: list, msgtype: str, storage: str = "sqlite3"
) -> Path:
    """A ROS 2 bag folder in ``sqlite3`` (``.db3``) or ``mcap`` storage."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts2 = get_typestore(Stores.ROS2_HUMBLE)
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(path, version=8, storage_plugin=plugin) as writer:
        conn = writer.add_connection(topic, msgtype, typestore=ts2)
        for m in msgs:
            t_ns = int((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * 1e9) + 1
            # ROS 2 headers have no seq: rebuild the message in the ROS 2 type system
            h2 = ts2.types["std_msgs/msg/Header"](
                stamp=ts2.types["builtin_interfaces/msg/Time"](
                    sec=m.header.stamp.sec, nanosec=m.header.stamp.nanosec
                ),
                frame_id="cam",
            )
            m2 = ts2.types[msgtype](
                header=h2,
                **{
                    k: getattr(m, k)
                    for k in ("height", "width", "encoding", "is_bigendian", "step", "data")
                },
            )
            writer.write(conn, t_ns, ts2.serialize_cdr(m2, msgtype))
    return path
