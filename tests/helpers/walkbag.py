"""A simulated walk down a garden trail written as a real bag, with the exact labels beside it.

Images (sensor_msgs/Image), CameraInfo, Odometry of the body and the camera's static transform,
as a robot records them. ``storage``: ``mcap`` or ``sqlite3`` (ROS 2 folders; ``mcap`` returns the
``.mcap`` file inside) or ``ros1`` (a ``.bag``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from trailnav.camera import Camera, quaternion_from_rotation, rotation_body_from_optical
from trailnav.config import CameraConfig
from trailnav.io.walk import TF_TYPE
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig
from trailnav.sim.renderer import Renderer
from trailnav.sim.scene import build_scene
from trailnav.sim.trail import Trail


@dataclass
class Walk:
    bag: Path
    labels: dict[int, np.ndarray]  # image stamp in ns -> exact labels
    camera: Camera


def _time(ts, t_s: float):
    ns = round(t_s * 1e9)
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ts, t_s: float, frame: str, ros1: bool):
    kw = {"seq": 0} if ros1 else {}
    return ts.types["std_msgs/msg/Header"](stamp=_time(ts, t_s), frame_id=frame, **kw)


def write_walk(
    out: Path,
    *,
    seed: int = 4,
    length_m: float = 10.0,
    speed_m_s: float = 0.6,
    image_hz: float = 2.0,
    odom_hz: float = 20.0,
    size: tuple[int, int] = (320, 240),
    storage: str = "mcap",
    topics: tuple[str, ...] = ("image", "info", "odom", "tf"),
    t0_s: float = 100.0,
    scene: SceneConfig | None = None,
) -> Walk:
    """Render the walk and write the bag; ``topics`` leaves out what a test wants missing.

    ``scene``: the garden's look (default: the procedural garden).
    """
    ros1 = storage == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:  # Noetic's store lacks tf2_msgs; the bag carries the definition for readers
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF_TYPE))
    w, h = size
    trail = Trail(TrailConfig(length_m=length_m + 20.0), seed)
    cam = Camera.from_config(CameraConfig()).scaled_to(w, h)
    renderer = Renderer(
        build_scene(trail, scene, seed, rgb=True), cam, RenderConfig(width_px=w, height_px=h)
    )
    start_m = 1.0
    duration = length_m / speed_m_s
    msgs: list[tuple[str, str, float, object]] = []
    labels: dict[int, np.ndarray] = {}
    for i in range(int(duration * image_hz) + 1):
        t = i / image_hz
        r = renderer.render(trail.pose_at(start_m + speed_m_s * t), t, speed_m_s, rgb=True)
        assert r.image is not None
        stamp = t0_s + t
        labels[round(stamp * 1e9)] = r.labels
        img = ts.types["sensor_msgs/msg/Image"](
            header=_header(ts, stamp, "camera_optical", ros1),
            height=h,
            width=w,
            encoding="rgb8",
            is_bigendian=0,
            step=w * 3,
            data=np.ascontiguousarray(r.image).reshape(-1),
        )
        msgs.append(("/camera/image_raw", "sensor_msgs/msg/Image", stamp, img))
        info_kw = {
            "header": _header(ts, stamp, "camera_optical", ros1),
            "height": h,
            "width": w,
            "distortion_model": "plumb_bob",
            "binning_x": 0,
            "binning_y": 0,
            "roi": ts.types["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        }
        k = [cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0]
        p = [cam.fx, 0.0, cam.cx, 0.0, 0.0, cam.fy, cam.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        names = ("D", "K", "R", "P") if ros1 else ("d", "k", "r", "p")
        info_kw.update(
            {
                names[0]: np.zeros(5),
                names[1]: np.array(k),
                names[2]: np.eye(3).ravel(),
                names[3]: np.array(p),
            }
        )
        info = ts.types["sensor_msgs/msg/CameraInfo"](**info_kw)
        msgs.append(("/camera/camera_info", "sensor_msgs/msg/CameraInfo", stamp, info))
    vec = ts.types["geometry_msgs/msg/Vector3"]
    quat = ts.types["geometry_msgs/msg/Quaternion"]
    for i in range(int(duration * odom_hz) + 1):
        t = i / odom_hz
        x, y, yaw = trail.pose_at(start_m + speed_m_s * t)
        pose = ts.types["geometry_msgs/msg/PoseWithCovariance"](
            pose=ts.types["geometry_msgs/msg/Pose"](
                position=ts.types["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                orientation=quat(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
            ),
            covariance=np.zeros(36),
        )
        twist = ts.types["geometry_msgs/msg/TwistWithCovariance"](
            twist=ts.types["geometry_msgs/msg/Twist"](
                linear=vec(x=speed_m_s, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)
            ),
            covariance=np.zeros(36),
        )
        odom = ts.types["nav_msgs/msg/Odometry"](
            header=_header(ts, t0_s + t, "odom", ros1),
            child_frame_id="base_link",
            pose=pose,
            twist=twist,
        )
        msgs.append(("/odom", "nav_msgs/msg/Odometry", t0_s + t, odom))
    # base_link -> camera_link (the mount's position) -> camera_optical (its rotation)
    qx, qy, qz, qw = quaternion_from_rotation(
        rotation_body_from_optical(cam.pitch_rad, cam.roll_rad)
    )
    tfs = []
    for parent, child, tr, q in (
        ("base_link", "camera_link", (cam.forward_offset_m, 0.0, cam.height_m), (0, 0, 0, 1)),
        ("camera_link", "camera_optical", (0.0, 0.0, 0.0), (qx, qy, qz, qw)),
    ):
        tfs.append(
            ts.types["geometry_msgs/msg/TransformStamped"](
                header=_header(ts, t0_s, parent, ros1),
                child_frame_id=child,
                transform=ts.types["geometry_msgs/msg/Transform"](
                    translation=vec(x=tr[0], y=tr[1], z=tr[2]),
                    rotation=quat(x=q[0], y=q[1], z=q[2], w=q[3]),
                ),
            )
        )
    tf_msg = ts.types["tf2_msgs/msg/TFMessage"](transforms=tfs)
    msgs.append(("/tf_static", "tf2_msgs/msg/TFMessage", t0_s, tf_msg))
    keep = {"image": "/camera/image_raw", "info": "/camera/camera_info", "odom": "/odom"}
    keep["tf"] = "/tf_static"
    wanted = {keep[k] for k in topics}
    msgs = sorted((m for m in msgs if m[0] in wanted), key=lambda m: m[2])
    bag = _write(out, storage, ts, msgs)
    return Walk(bag, labels, cam)


def _write(out: Path, storage: str, ts, msgs) -> Path:
    if storage == "ros1":
        from rosbags.rosbag1 import Writer as W1

        path = out.with_suffix(".bag")
        with W1(path) as writer:
            conns = {}
            for topic, typ, stamp, msg in msgs:
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, typ, typestore=ts)
                writer.write(conns[topic], int(stamp * 1e9), ts.serialize_ros1(msg, typ))
        return path
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(out, version=8, storage_plugin=plugin) as writer:
        conns = {}
        for topic, typ, stamp, msg in msgs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, typ, typestore=ts)
            writer.write(conns[topic], int(stamp * 1e9), ts.serialize_cdr(msg, typ))
    if storage == "mcap":
        return next(out.glob("*.mcap"))
    return out
