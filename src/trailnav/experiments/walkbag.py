"""A closed-loop run recorded as a real robot records a walk: a ROS 2 bag (MCAP or sqlite3).

The bag holds what a robot with a camera and leg odometry publishes, stamped with simulated
time (the first frame at 0 s):

- ``/camera/image_raw`` (sensor_msgs/Image, rgb8): every rendered camera frame, at the
  perception rate, ``frame_id`` :data:`OPTICAL_FRAME`;
- ``/camera/camera_info`` (sensor_msgs/CameraInfo): the rendered camera's intrinsics (K, P,
  image size, no distortion), one beside each image with the same stamp;
- ``/odom`` (nav_msgs/Odometry): at every simulation step, the body's pose in ``odom`` (the
  body's start pose: x forward, y left, z up, REP 105) and its body-frame twist in
  ``base_link``;
- ``/tf_static`` (tf2_msgs/TFMessage, transient local): ``base_link`` -> the optical frame,
  the camera's nominal mounting (height, pitch, roll, forward offset; REP 103 optical axes).

``base_link``'s origin is the simulator's body frame: on the ground below the body centre, so
the transform's z is the camera's height above the ground (``trailnav ros`` and ``ros2``
read it with their default ``base_height_m`` of 0). The pose is the body's true pose (the
simulator's odometry does not drift); the twist is the velocity its state estimator reports
(the command through the body's lag, without the slip noise), as the pipeline gets it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from trailnav.camera import Camera
from trailnav.experiments.grid import ExperimentConfig, cell_setup, model_segmenter
from trailnav.io.bags import BagWriter, bag_format_of
from trailnav.io.images import SinkError
from trailnav.sim.operator import WeaveConfig
from trailnav.sim.robot import RobotState
from trailnav.sim.world import FrameRecord, RunResult

__all__ = [
    "CAMERA_INFO_TOPIC",
    "IMAGE_TOPIC",
    "ODOM_TOPIC",
    "OPTICAL_FRAME",
    "RECORD_SUFFIXES",
    "record_walk",
]

IMAGE_TOPIC = "/camera/image_raw"
CAMERA_INFO_TOPIC = "/camera/camera_info"
ODOM_TOPIC = "/odom"
TF_STATIC_TOPIC = "/tf_static"
OPTICAL_FRAME = "camera_optical_frame"
ODOM_FRAME, BASE_FRAME = "odom", "base_link"
RECORD_SUFFIXES = (".mcap", ".db3")
WEAVE = WeaveConfig()  # how a person drives a walk to learn from
MIN_RECORD_SIZE_PX = (320, 240)  # the closed loop's frames for a person or a learner to use


def _relative(origin: RobotState, state: RobotState) -> tuple[float, float, float]:
    """``state``'s pose in the frame of ``origin``'s pose (x forward, y left, yaw)."""
    dx, dy = state.x - origin.x, state.y - origin.y
    c, s = math.cos(origin.yaw), math.sin(origin.yaw)
    yaw = math.atan2(math.sin(state.yaw - origin.yaw), math.cos(state.yaw - origin.yaw))
    return c * dx + s * dy, -s * dx + c * dy, yaw


def record_walk(cfg: ExperimentConfig, path: Path, weave: WeaveConfig | None = WEAVE) -> RunResult:
    """Run the first cell of experiment ``cfg`` and record it as a ROS 2 bag at ``path``.

    The first seed, speed, filter and perception mode of the grid run with the grid's scene
    (``--look``, ``--assets``), loop and robot configuration; a render narrower than 320 px
    (the oracle's 160x120, a small model's input size) is raised to 320x240, as for videos.

    Args:
        cfg: the grid.
        path: ``walk.mcap`` (one MCAP file) or ``walk.db3`` (one sqlite3 file); a new path.
        weave: the body is driven as a person drives a walk for ``trailnav adapt``, weaving
            across the trail (:mod:`trailnav.sim.operator`); None: the pipeline drives it.

    Returns:
        The run's :class:`~trailnav.sim.world.RunResult`.

    Raises:
        SinkError: another suffix, an existing path, or a write that fails (the partial bag
            is removed).
    """
    fmt = bag_format_of(path)
    if path.suffix not in RECORD_SUFFIXES:
        raise SinkError(
            f"{path}: a walk is recorded as a ROS 2 bag, {' or '.join(RECORD_SUFFIXES)}; for "
            "ROS 1, record walk.mcap and convert it (rosbags-convert --src walk.mcap --dst "
            "walk.bag)"
        )
    perception = cfg.perceptions[0]
    setup = cell_setup(cfg, perception, cfg.filters[0], cfg.speeds_m_s[0])
    loop = setup.loop
    if loop.render_width_px < MIN_RECORD_SIZE_PX[0]:
        loop = replace(
            loop, render_width_px=MIN_RECORD_SIZE_PX[0], render_height_px=MIN_RECORD_SIZE_PX[1]
        )
    segmenter = model_segmenter(cfg.model_path, None) if perception == "model" else None

    bag = BagWriter(path, fmt, single_file=True, compress=fmt == "mcap")
    image = bag.topic(IMAGE_TOPIC, "sensor_msgs/msg/Image")
    info = bag.topic(CAMERA_INFO_TOPIC, "sensor_msgs/msg/CameraInfo")
    odom = bag.topic(ODOM_TOPIC, "nav_msgs/msg/Odometry")
    tf_static = bag.topic(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage", latched=True)
    origin: list[RobotState] = []

    def frame(fr: FrameRecord) -> None:
        img = fr.rendered.image
        assert img is not None  # a recording renders RGB
        bag.write(image, fr.t_s, bag.image(fr.t_s, OPTICAL_FRAME, img))
        bag.write(info, fr.t_s, bag.camera_info(fr.t_s, OPTICAL_FRAME, fr.camera))

    def step(t_s: float, state: RobotState) -> None:
        if not origin:
            origin.append(replace(state))
        msg: Any = bag.odometry(
            t_s,
            _relative(origin[0], state),
            (state.vx, state.vy, state.yaw_rate),
            ODOM_FRAME,
            BASE_FRAME,
        )
        bag.write(odom, t_s, msg)

    try:
        # The mounting first, as a robot's static transforms are (the trot moves the camera
        # about it; the transform is the nominal one the planner measures with).
        mount = Camera.from_config(setup.navigation.camera)
        bag.write(tf_static, 0.0, bag.camera_mount(0.0, BASE_FRAME, OPTICAL_FRAME, mount))
        res = replace(setup, loop=loop).run(
            cfg.seed0, segmenter, record=frame, on_step=step, operator=weave
        )
        bag.close()
    except BaseException:
        bag.discard()
        raise
    return res
