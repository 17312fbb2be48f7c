"""``trailnav ros2``: the ROS 2 node (rclpy), camera topic in, ``/cmd_vel`` out.

The frame handling is the shared :class:`~trailnav.ros.core.NodeCore` (the same newest-frame
slot and worker as the ROS 1 node, over the same :class:`~trailnav.navigation.driver.Driver`:
stale-frame rule, watchdog, fail-safe zero); this module is its rclpy transport. QoS: the image
subscription is best effort, keep last 5 (ROS 2's sensor-data profile: it matches reliable and
best-effort cameras); the command is reliable, keep last 1. The status counts every frame:
received (then answered, replaced by a newer one or dropped as stale) or lost on the way, as
Fast DDS reports when a frame never arrives whole. The node also listens to the camera's
``sensor_msgs/CameraInfo`` and, when ``odom_topic`` is set, ``nav_msgs/Odometry`` (both best
effort, which matches reliable and best-effort publishers), and looks the camera's mounting up
in TF once a second where the environment has ``tf2_ros`` (a sourced ``/opt/ros/jazzy``; the
pip wheels have none: the mounting then comes from the ``camera_height_m`` /
``camera_pitch_deg`` parameters).

Parameters (:data:`PARAMETERS`) are declared read-only (they are read at the start) with
descriptions and, where numeric, the ranges the configuration checks (each made from the field
it sets: its help, unit and declared range), so ``ros2 param
list / describe / get`` show them and the values in force; they override ``--config`` and are
overridden by the command-line flags. A parameter given for this node that it does not have
(``-p watchdog:=0.3``; a renamed one, ``watchdog_s``, is refused naming its new name), of the
wrong type or out of range refuses the start with a one-line error naming it (exit status 1),
as an invalid topic name does.

rclpy comes from the environment: a sourced ``/opt/ros/jazzy`` (Ubuntu's apt packages) or the
``ros-jazzy-*`` wheels of ``pip install 'trailnav[ros2]'``. With the wheels, the middleware
library is loaded by name at run time from the environment's ``lib/``; it is preloaded here so
that no ``LD_LIBRARY_PATH`` is needed.

On SIGINT or SIGTERM the node publishes a zero command, waits (at most a second each) until the
subscribers have acknowledged it and its status, and exits 0. When its watchdog or another
callback fails, it publishes a zero command, logs why and exits with status 4
(:data:`~trailnav.ros.core.EXIT_FAULT`).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import signal
import sys
import threading
from collections.abc import Callable, Mapping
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
from rclpy.exceptions import NameValidationException, ParameterException  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.expand_topic_name import expand_topic_name  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import (  # noqa: E402
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rclpy.validate_full_topic_name import validate_full_topic_name  # noqa: E402
from rclpy.validate_node_name import validate_node_name  # noqa: E402
from rclpy.validate_topic_name import validate_topic_name  # noqa: E402
from sensor_msgs.msg import CameraInfo, CompressedImage, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from trailnav.errors import ConfigError, TrailnavError  # noqa: E402
from trailnav.io.overlay import annotate  # noqa: E402
from trailnav.navigation.pipeline import NavigationPipeline  # noqa: E402
from trailnav.ros.config import (  # noqa: E402
    NODE_PARAMETERS,
    Node2Config,
    parameter_in_force,
    parameter_value,
    renamed_note,
    unknown_parameters,
    with_settings,
)
from trailnav.ros.core import (  # noqa: E402
    EXIT_FAULT,
    node_core,
    node_pipeline,
    node_topics,
    started_line,
)
from trailnav.types import CommandStatus, VelocityCommand  # noqa: E402

__all__ = [
    "IMAGE_QOS",
    "PARAMETERS",
    "SENSOR_QOS",
    "TrailnavNode2",
    "check_topic_names",
    "declare_parameters",
    "run_node2",
]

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

# The node's parameters: the table both nodes share, its ranges those the configuration checks.
PARAMETERS = NODE_PARAMETERS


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


def declare_parameters(
    node: Node, cfg: Node2Config, flags: Mapping[str, Any] | None = None
) -> Node2Config:
    """``cfg`` with the parameters given to ``node`` and then ``flags``; declare them all.

    The parameters given (``-p name:=value``, a params file) are checked by name, type and
    range before anything is declared; every parameter of :data:`PARAMETERS` is then declared
    read-only with the value in force, its description and its range.

    Raises:
        ConfigError: a parameter the node does not have, of the wrong type or out of range
            (naming it, the value and what it must be), or a bad flag or navigation YAML.
    """
    given = getattr(node, "_parameter_overrides", {})  # rclpy's: -p and params files
    overrides = {name: p.value for name, p in given.items()}
    unknown = [n for n in unknown_parameters(list(overrides), False) if not node.has_parameter(n)]
    if unknown:
        raise ConfigError(
            f"unknown parameter{'s' * (len(unknown) > 1)} {', '.join(unknown)}"
            f"{renamed_note(unknown)} for node {node.get_fully_qualified_name()}; its "
            f"parameters are {', '.join(PARAMETERS)}"
        )
    labels = {name: f"parameter {name}" for name in overrides}
    values = {
        name: parameter_value(labels[name], PARAMETERS[name], raw)
        for name, raw in overrides.items()
        if name in PARAMETERS
    }
    cfg = with_settings(with_settings(cfg, values, labels), flags or {})
    for name, param in PARAMETERS.items():
        desc = ParameterDescriptor(description=param.description, read_only=True)
        bounds = param.range
        if bounds is not None and param.type is int:
            desc.integer_range = [
                IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=1)
            ]
        elif bounds is not None:
            desc.floating_point_range = [
                FloatingPointRange(from_value=bounds[0], to_value=bounds[1], step=0.0)
            ]
        value = param.type(parameter_in_force(cfg, name, values))
        try:
            node.declare_parameter(name, value, desc, ignore_override=True)
        except ParameterException as err:  # the config's checks passed: not expected
            raise ConfigError(f"{err}", path=labels.get(name, f"parameter {name}")) from err
    return cfg


def check_topic_names(node: Node, cfg: Node2Config) -> None:
    """Raise :class:`ConfigError` naming the setting of a topic name ROS 2 does not allow."""
    for key, topic in node_topics(cfg).items():
        if not topic and key in ("camera_info_topic", "odom_topic"):
            continue  # not subscribed
        try:
            validate_topic_name(topic)
            validate_full_topic_name(
                expand_topic_name(topic, node.get_name(), node.get_namespace())
            )
        except NameValidationException as err:
            why = str(err).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
            raise ConfigError(
                f"{topic!r} is not a legal ROS 2 topic name ({why})", path=key
            ) from err


class TrailnavNode2:
    """The ROS 2 node: the shared :class:`~trailnav.ros.core.NodeCore` over rclpy.

    Args:
        node: the rclpy node (parameters declared).
        cfg: its configuration (topic names checked with :func:`check_topic_names`).
        pipeline: the navigation pipeline (model loaded).
        on_stop: called once the node has stopped itself (a failed watchdog), to end the
            spin loop.
    """

    def __init__(
        self,
        node: Node,
        cfg: Node2Config,
        pipeline: NavigationPipeline,
        on_stop: Callable[[], None] | None = None,
    ) -> None:
        self.node = node
        self.cfg = cfg
        compressed = cfg.subscribes_compressed
        self._on_stop = on_stop
        self.transport = _Rclpy(node, cfg, pipeline)
        self.core = node_core(pipeline, self.transport, cfg, on_fail=self._fail)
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
                node.create_subscription(
                    Odometry, cfg.odom_topic, self.core.odometry_message, SENSOR_QOS
                )
            )
        if cfg.branch_topic:  # reliable, volatile: as ``ros2 topic pub`` publishes
            sub = node.create_subscription(String, cfg.branch_topic, self.core.branch_message, 10)
            self.core.branch_topic = sub.topic_name  # in messages: the topic's full name
            self.extra_subs.append(sub)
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
        node.get_logger().info(started_line(cfg, "TwistStamped" if cfg.twist_stamped else "Twist"))

    def _fail(self, reason: str) -> None:
        """The core cannot go on: a FAULT zero, then the spin loop ends (:data:`EXIT_FAULT`)."""
        self.stop(reason, CommandStatus.FAULT)
        if self._on_stop is not None:
            self._on_stop()

    def _on_image(self, msg: Any) -> None:
        self.core.offer(msg, _stamp(msg.header.stamp))

    def _on_lost(self, info: Any) -> None:
        """The middleware saw frames that never arrived whole (a gap in its sequence numbers)."""
        self.core.lost = int(info.total_count)

    def _on_camera_info(self, msg: Any) -> None:
        self.core.camera_info(msg.width, msg.height, msg.k, msg.header.frame_id, msg.d)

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

    def stop(self, reason: str, status: CommandStatus = CommandStatus.STOPPED) -> None:
        """Publish a zero command with ``reason``; wait (<= 1 s each) for it and its status."""
        if self.core.stopping:
            return
        self.core.final_zero(reason, status)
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
    """Start the node, load the model (before any command is sent), spin; the exit code.

    A refused start (a bad parameter, model or topic name) logs why and returns 1; a failed
    watchdog or callback returns :data:`~trailnav.ros.core.EXIT_FAULT` after a zero command.
    """
    stop = threading.Event()
    signals: list[str] = []

    def on_signal(sig: int, _frame: Any) -> None:
        signals.append(signal.Signals(sig).name)
        stop.set()

    try:
        validate_node_name(name)
    except NameValidationException as err:
        why = str(err).splitlines()[0].rstrip(":")
        raise ConfigError(f"{name!r}: {why}", path="--name") from err
    # Signals are handled here, not by rclpy: the zero command must go out before shutdown.
    try:
        rclpy.init(args=["trailnav", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as err:  # rcl's RCLError: arguments after --ros-args it cannot read
        why = str(err).split(", at /")[0]
        raise ConfigError(f"{why} (in: {' '.join(ros_args)})", path="--ros-args") from err
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    node = rclpy.create_node(name)
    try:
        try:
            cfg = declare_parameters(node, cfg, flags)
            check_topic_names(node, cfg)
            pipeline, runs_on = node_pipeline(cfg)
        except TrailnavError as err:
            node.get_logger().fatal(f"trailnav: {err}")
            return 1
        node.get_logger().info(runs_on)
        trail = TrailnavNode2(node, cfg, pipeline, on_stop=stop.set)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while not stop.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        except Exception as err:  # a callback that raised: fail safe, never a silent node
            trail.core.fail(f"internal error in a callback: {err!r}")
        if trail.core.failure is not None:
            return EXIT_FAULT
        reason = f"shutdown ({signals[0]})" if signals else "shutdown"
        if signals:
            node.get_logger().info(f"trailnav: {signals[0]} -> zero velocity, shutting down")
        trail.stop(reason)
        return 0
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
