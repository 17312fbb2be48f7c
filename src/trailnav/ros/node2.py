"""``trailnav ros2``: the ROS 2 node (rclpy), camera topic in, ``/cmd_vel`` out.

The frame handling is the shared :class:`~trailnav.ros.core.NodeCore` (the same newest-frame
slot, worker, stale-frame rule and watchdog as the ROS 1 node); this module is its rclpy
transport. QoS: the image subscription is best effort, keep last 5 (ROS 2's sensor-data
profile: it matches reliable and best-effort cameras); the command is reliable, keep last 1.
The status counts every frame: received (then answered, replaced by a newer one or dropped as
stale) or lost on the way, as Fast DDS reports when a frame never arrives whole. The node
also listens to the camera's ``sensor_msgs/CameraInfo`` and, when ``odom_topic`` is set,
``nav_msgs/Odometry`` (both best effort, which matches reliable and best-effort publishers),
and looks the camera's mounting up in TF once a second where the
environment has ``tf2_ros`` (a sourced ``/opt/ros/jazzy``; the pip wheels have none: the
mounting then comes from the ``camera_height_m`` / ``camera_pitch_deg`` parameters).

Parameters are declared with descriptions and ranges, so ``ros2 param list / describe / get``
show them; they override ``--config`` and are overridden by the command-line flags.

rclpy comes from the environment: a sourced ``/opt/ros/jazzy`` (Ubuntu's apt packages) or the
``ros-jazzy-*`` wheels of ``pip install 'trailnav[ros2]'``. With the wheels, the middleware
library is loaded by name at run time from the environment's ``lib/``; it is preloaded here so
that no ``LD_LIBRARY_PATH`` is needed.

On SIGINT or SIGTERM the node publishes a zero command, waits (at most a second each) until the
subscribers have acknowledged it and its status, and exits 0.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import signal
import sys
import threading
from dataclasses import replace
from pathlib import Path
from typing import Any


def _preload_middleware() -> None:
    """Load the pip wheels' middleware library globally before rclpy looks for it by name."""
    lib = Path(sys.prefix) / "lib"
    for name in ("librmw_fastrtps_cpp.so",):
        path = lib / name
        if path.is_file():
            with contextlib.suppress(OSError):  # a broken install: rclpy's error says more
                ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)


_preload_middleware()

import rclpy  # noqa: E402  (optional by design, after the preload)
from geometry_msgs.msg import Twist, TwistStamped  # noqa: E402
from rcl_interfaces.msg import (  # noqa: E402
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.event_handler import SubscriptionEventCallbacks  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import (  # noqa: E402
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from sensor_msgs.msg import CameraInfo, CompressedImage, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from trailnav.camera import Camera  # noqa: E402
from trailnav.config import FILTERS, NavigationConfig, load_yaml  # noqa: E402
from trailnav.errors import ConfigError, TrailnavError  # noqa: E402
from trailnav.io.overlay import annotate  # noqa: E402
from trailnav.navigation.pipeline import NavigationPipeline  # noqa: E402
from trailnav.ros.config import Node2Config  # noqa: E402
from trailnav.ros.core import node_core, node_pipeline  # noqa: E402
from trailnav.types import VelocityCommand  # noqa: E402

__all__ = ["IMAGE_QOS", "PARAMETERS", "SENSOR_QOS", "TrailnavNode2", "run_node2"]

SENSOR_QOS = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
)
# The image: best effort (matches reliable and best-effort cameras), keep last 5 as ROS 2's
# sensor-data profile, so that frames arriving while the executor is busy are taken (and
# counted as replaced by the core) rather than overwritten unseen in the middleware's history.
IMAGE_QOS = QoSProfile(
    depth=5, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT
)
COMMAND_QOS = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)

# name -> (type, description, range); speed_m_s, filter and config set the navigation config
PARAMETERS: dict[str, tuple[type, str, tuple[float, float] | None]] = {
    "image_topic": (str, "camera topic (sensor_msgs/Image, or CompressedImage)", None),
    "compressed": (bool, "subscribe to sensor_msgs/CompressedImage", None),
    "cmd_topic": (str, "velocity command output topic", None),
    "twist_stamped": (bool, "publish geometry_msgs/TwistStamped instead of Twist", None),
    "model": (str, "ONNX model file (empty: the bundled int8 model)", None),
    "providers": (str, "ONNX Runtime providers: cpu, auto, or a comma-separated list", None),
    "threads": (int, "ONNX Runtime CPU threads (0: its default, one per physical core)", (0, 256)),
    "config": (str, "navigation configuration YAML (NavigationConfig; empty: defaults)", None),
    "speed_m_s": (float, "forward speed asked for, m/s", (0.05, 2.0)),
    "filter": (str, "path filter: none (learning only), paper or improved", None),
    "watchdog_s": (float, "zero command after this long without a processed frame, s", (0.05, 5.0)),
    "max_frame_age_s": (float, "frames older than this when picked up are dropped, s", (0.01, 5.0)),
    "camera_info_topic": (
        str,
        "sensor_msgs/CameraInfo (empty: camera_info beside the image topic; none: not used)",
        None,
    ),
    "odom_topic": (str, "nav_msgs/Odometry for the filter's motion (empty: last command)", None),
    "odom_timeout_s": (float, "odometry older than this is not used, s", (0.01, 5.0)),
    "use_tf": (bool, "camera mounting from TF base_frame -> image frame (needs tf2_ros)", None),
    "base_frame": (str, "body frame: TF lookups and TwistStamped headers", None),
    "base_height_m": (float, "base_frame's origin above the ground, m", (-2.0, 5.0)),
    "camera_height_m": (float, "camera above the ground when TF has no mounting, m", (0.02, 5.0)),
    "camera_pitch_deg": (
        float,
        "camera pitch (down +) when TF has no mounting, deg",
        (-89.0, 89.0),
    ),
}
_NAVIGATION_PARAMS = ("speed_m_s", "filter", "config", "camera_height_m", "camera_pitch_deg")


def _twist(cmd: VelocityCommand) -> Twist:
    t = Twist()
    t.linear.x, t.linear.y, t.angular.z = float(cmd.vx), float(cmd.vy), float(cmd.yaw_rate)
    return t


def _stamp(msg_stamp: Any) -> float:
    return float(msg_stamp.sec) + 1e-9 * float(msg_stamp.nanosec)


class _Rclpy:
    """The :class:`~trailnav.ros.core.Transport` over rclpy."""

    def __init__(self, node: Node, cfg: Node2Config, pipeline: NavigationPipeline) -> None:
        self.node = node
        self.cfg = cfg
        self.pipeline = pipeline
        msg_type = TwistStamped if cfg.twist_stamped else Twist
        self.cmd_pub = node.create_publisher(msg_type, cfg.cmd_topic, COMMAND_QOS)
        self.overlay_pub = node.create_publisher(Image, cfg.overlay_topic, SENSOR_QOS)
        self.status_pub = node.create_publisher(String, cfg.status_topic, COMMAND_QOS)

    def now(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def ok(self) -> bool:
        return bool(rclpy.ok(context=self.node.context))

    def log(self, level: str, message: str) -> None:
        # rclpy ties a severity to each call site: one line per level
        logger = self.node.get_logger()
        if level == "debug":
            logger.debug(message)
        elif level == "info":
            logger.info(message)
        elif level == "warn":
            logger.warning(message)
        elif level == "error":
            logger.error(message)
        else:
            logger.fatal(message)

    def publish(
        self, cmd: VelocityCommand, status: dict[str, Any], detail: tuple[Any, Any] | None
    ) -> None:
        twist = _twist(cmd)  # NodeCore serialises the worker's and the watchdog's publishes
        if self.cfg.twist_stamped:
            msg = TwistStamped()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.header.frame_id = self.cfg.base_frame
            msg.twist = twist
            self.cmd_pub.publish(msg)
        else:
            self.cmd_pub.publish(twist)
        self.status_pub.publish(String(data=json.dumps(status)))
        if detail is not None and self.overlay_pub.get_subscription_count() > 0:
            img, out = detail
            vis = annotate(img, out, self.pipeline.planner.camera)
            m = Image()
            m.header.stamp = self.node.get_clock().now().to_msg()
            m.height, m.width = int(vis.shape[0]), int(vis.shape[1])
            m.encoding, m.step = "rgb8", int(vis.shape[1] * 3)
            m.data = vis.tobytes()
            self.overlay_pub.publish(m)


def declare_parameters(node: Node, cfg: Node2Config) -> Node2Config:
    """Declare every parameter of :data:`PARAMETERS` (default: ``cfg``); the values set."""
    values: dict[str, Any] = {}
    for name, (typ, description, bounds) in PARAMETERS.items():
        default = _default(cfg, name)
        desc = ParameterDescriptor(description=description)
        if bounds is not None and typ is int:
            desc.integer_range = [
                IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=1)
            ]
        elif bounds is not None:
            desc.floating_point_range = [
                FloatingPointRange(from_value=bounds[0], to_value=bounds[1], step=0.0)
            ]
        value = node.declare_parameter(name, default, desc).value
        if not isinstance(value, typ) and not (typ is float and isinstance(value, int)):
            raise ConfigError(
                f"parameter {name}: expected {typ.__name__}, got {value!r} ({description})"
            )
        values[name] = typ(value)
    return _apply(cfg, values)


def _default(cfg: Node2Config, name: str) -> Any:
    if name == "speed_m_s":
        return float(cfg.navigation.controller.speed_m_s)
    if name == "filter":
        return str(cfg.navigation.filter.kind)
    if name == "config":
        return ""
    if name == "compressed":
        return bool(cfg.compressed) if cfg.compressed is not None else False
    if name == "camera_height_m":
        return float(cfg.navigation.camera.height_m)
    if name == "camera_pitch_deg":
        return float(cfg.navigation.camera.pitch_deg)
    return getattr(cfg, name)


def _apply(cfg: Node2Config, values: dict[str, Any]) -> Node2Config:
    """``cfg`` with parameter / flag ``values`` (navigation ones into its navigation config)."""
    nav = cfg.navigation
    if values.get("config"):
        nav = load_yaml(NavigationConfig, values["config"])
    if "speed_m_s" in values:
        nav = replace(nav, controller=replace(nav.controller, speed_m_s=values["speed_m_s"]))
    if "filter" in values:
        kind = values["filter"]
        if kind not in FILTERS:
            raise ConfigError(f"parameter filter: expected one of {list(FILTERS)}, got {kind!r}")
        nav = replace(nav, filter=replace(nav.filter, kind=kind))
    if "camera_height_m" in values:
        nav = replace(nav, camera=replace(nav.camera, height_m=values["camera_height_m"]))
    if "camera_pitch_deg" in values:
        nav = replace(nav, camera=replace(nav.camera, pitch_deg=values["camera_pitch_deg"]))
    own = {k: v for k, v in values.items() if k not in _NAVIGATION_PARAMS}
    if "compressed" in own and not own["compressed"]:
        own["compressed"] = cfg.compressed if cfg.compressed is not None else None
    out = replace(cfg, navigation=nav, **own)
    Camera.from_config(out.navigation.camera)  # a bad camera fails at start, not per frame
    return out


class TrailnavNode2:
    """The ROS 2 node: the shared :class:`~trailnav.ros.core.NodeCore` over rclpy."""

    def __init__(self, node: Node, cfg: Node2Config, pipeline: NavigationPipeline) -> None:
        self.node = node
        self.cfg = cfg
        compressed = cfg.subscribes_compressed
        self.transport = _Rclpy(node, cfg, pipeline)
        self.core = node_core(pipeline, self.transport, cfg)
        self.core.lost = 0
        self.sub = node.create_subscription(
            CompressedImage if compressed else Image,
            cfg.image_topic,
            self._on_image,
            IMAGE_QOS,
            event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_lost),
        )
        self.extra_subs: list[Any] = []
        info_topic = cfg.resolved_camera_info_topic
        if info_topic is not None:
            self.extra_subs.append(
                node.create_subscription(CameraInfo, info_topic, self._on_camera_info, SENSOR_QOS)
            )
        if cfg.odom_topic:
            from nav_msgs.msg import Odometry  # ros-jazzy-nav-msgs (the ros2 extra has it)

            self.extra_subs.append(
                node.create_subscription(Odometry, cfg.odom_topic, self._on_odom, SENSOR_QOS)
            )
        self.timer = node.create_timer(1.0 / cfg.watchdog_rate_hz, self.core.watchdog)
        self._tf: Any = None
        self._tf_listener: Any = None
        if cfg.use_tf:
            try:
                import tf2_ros
            except ImportError:
                node.get_logger().info(
                    "trailnav: tf2_ros is not installed: the camera's mounting comes from the "
                    "camera_height_m / camera_pitch_deg parameters"
                )
            else:
                self._tf = tf2_ros.Buffer()
                self._tf_listener = tf2_ros.TransformListener(self._tf, node)
                self.tf_timer = node.create_timer(1.0, self._lookup_mount)
        node.get_logger().info(
            f"trailnav: {cfg.image_topic} ({'CompressedImage' if compressed else 'Image'}) -> "
            f"{cfg.cmd_topic} ({'TwistStamped' if cfg.twist_stamped else 'Twist'}); watchdog "
            f"{cfg.watchdog_s:.2f} s, max frame age {cfg.max_frame_age_s:.2f} s"
        )

    def _on_image(self, msg: Any) -> None:
        self.core.offer(msg, _stamp(msg.header.stamp))

    def _on_lost(self, info: Any) -> None:
        """The middleware saw frames that never arrived whole (a gap in its sequence numbers)."""
        self.core.lost = int(info.total_count)

    def _on_camera_info(self, msg: Any) -> None:
        self.core.camera_info(msg.width, msg.height, msg.k, msg.header.frame_id, msg.d)

    def _on_odom(self, msg: Any) -> None:
        t = msg.twist.twist
        self.core.odometry(t.linear.x, t.linear.y, t.angular.z)

    def _lookup_mount(self) -> None:
        """The camera's mounting from TF, ``base_frame`` -> the image's frame."""
        tf = self._tf
        if tf is not None:
            self.core.mount_from_tf(
                lambda target, source: (
                    tf.lookup_transform(target, source, rclpy.time.Time()).transform
                ),
                self.cfg.base_frame,
            )

    def stop(self, reason: str) -> None:
        """Publish a zero command with ``reason``; wait (<= 1 s each) for it and its status."""
        if self.core.stopping:
            return
        self.core.final_zero(reason)
        acked = True
        for pub in (self.transport.cmd_pub, self.transport.status_pub):
            with contextlib.suppress(Exception):  # older rclpy: the publish is all there is
                acked = bool(pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))) and acked
        log, topic = self.node.get_logger(), self.cfg.cmd_topic
        if acked:
            log.info(f"trailnav: zero velocity published on {topic}")
        else:
            log.warning(f"trailnav: zero velocity published on {topic}, not acknowledged in 1 s")


def run_node2(
    cfg: Node2Config, flags: dict[str, Any], ros_args: list[str], name: str = "trailnav"
) -> int:
    """Start the node, load the model (before any command is sent), spin; the exit code."""
    stop = threading.Event()
    signals: list[str] = []

    def on_signal(sig: int, _frame: Any) -> None:
        signals.append(signal.Signals(sig).name)
        stop.set()

    # Signals are handled here, not by rclpy: the zero command must go out before shutdown.
    rclpy.init(args=["trailnav", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    node = rclpy.create_node(name)
    try:
        try:
            cfg = declare_parameters(node, cfg)
            cfg = _apply(cfg, flags)
            pipeline, runs_on = node_pipeline(cfg)
        except TrailnavError as err:
            node.get_logger().fatal(f"trailnav: {err}")
            return 1
        node.get_logger().info(runs_on)
        trail = TrailnavNode2(node, cfg, pipeline)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while not stop.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        reason = f"shutdown ({signals[0]})" if signals else "shutdown"
        if signals:
            node.get_logger().info(f"trailnav: {signals[0]} -> zero velocity, shutting down")
        trail.stop(reason)
        return 0
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
