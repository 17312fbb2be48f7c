"""``trailnav ros``: the ROS 1 node, camera topic in, ``/cmd_vel`` out.

The frame handling (newest-frame slot, worker, bad messages) is the shared
:class:`~trailnav.ros.core.NodeCore`, over the :class:`~trailnav.navigation.driver.Driver`
(stale frames, watchdog, fail-safe zero) that ``trailnav run`` and the simulator step too; this
module is its rospy transport. The subscriber
has a queue of one and a receive buffer big enough for a whole frame. The node also listens to
the camera's ``sensor_msgs/CameraInfo``, looks the camera's mounting up in TF once a second
(``tf2_ros``, when installed) and, when ``odom_topic`` is set, reads ``nav_msgs/Odometry``.

On SIGINT or SIGTERM the node publishes a zero Twist (and waits, at most 2 s, until it has
gone out on every connection) before it shuts down. It watches the ROS master: when the master
restarts (a new process answers at the same address), this node's registrations are gone and no
new subscriber could reach it, so it publishes a zero Twist, logs why and exits with status 3
for a supervisor (roslaunch ``respawn``, systemd) to restart it. When its watchdog fails (an
error, or a timer that stops looking), it publishes a zero Twist, logs why and exits with status
4 (:data:`~trailnav.ros.core.EXIT_FAULT`).

Its private parameters are :data:`~trailnav.ros.config.NODE_PARAMETERS` (those for ROS 1),
checked as the YAML and the flags are; any other parameter in the node's namespace is refused by
name. A refused start (a bad parameter, model or topic name) exits with status 1, after
removing from the parameter server the private parameters its own command line set
(``_name:=value``), so that they do not refuse the next start too.
"""

from __future__ import annotations

import json
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

import rosgraph
import rosgraph.names
import rospy
from geometry_msgs.msg import Twist
from rospy.client import load_command_line_node_params
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import String

from trailnav.errors import ConfigError, TrailnavError
from trailnav.io.overlay import annotate
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.ros.config import (
    NODE_PARAMETERS,
    NodeConfig,
    parameter_value,
    renamed_note,
    unknown_parameters,
    with_settings,
)
from trailnav.ros.core import EXIT_FAULT, node_core, node_pipeline, node_topics, started_line
from trailnav.ros.master import master_pid, sent_counts, written
from trailnav.types import CommandStatus, VelocityCommand

__all__ = [
    "EXIT_MASTER_RESTARTED",
    "TrailnavNode",
    "check_topic_names",
    "resolve_config",
    "run_node",
]

EXIT_MASTER_RESTARTED = 3
MASTER_CHECK_S = 1.0


def _twist(cmd: VelocityCommand) -> Twist:
    t = Twist()
    t.linear.x, t.linear.y, t.angular.z = cmd.vx, cmd.vy, cmd.yaw_rate
    return t


class _Rospy:
    """The :class:`~trailnav.ros.core.Transport` over rospy."""

    def __init__(self, cfg: NodeConfig, pipeline: NavigationPipeline) -> None:
        self.cfg = cfg
        self.pipeline = pipeline
        self.cmd_pub = rospy.Publisher(cfg.cmd_topic, Twist, queue_size=1)
        self.overlay_pub = rospy.Publisher(cfg.overlay_topic, Image, queue_size=1)
        self.status_pub = rospy.Publisher(cfg.status_topic, String, queue_size=1)

    def now(self) -> float:
        return float(rospy.get_time())

    def ok(self) -> bool:
        return not rospy.is_shutdown()

    def log(self, level: str, message: str) -> None:
        {
            "debug": rospy.logdebug,
            "info": rospy.loginfo,
            "warn": rospy.logwarn,
            "error": rospy.logerr,
            "fatal": rospy.logfatal,
        }[level](message)

    def publish(
        self, cmd: VelocityCommand, status: dict[str, Any], detail: tuple[Any, Any] | None
    ) -> None:
        self.cmd_pub.publish(_twist(cmd))
        self.status_pub.publish(String(data=json.dumps(status)))
        if detail is not None and self.overlay_pub.get_num_connections() > 0:
            img, out = detail
            vis = annotate(img, out, self.pipeline.planner.camera)
            m = Image()
            m.header.stamp = rospy.Time.from_sec(out.command.stamp)
            m.height, m.width = vis.shape[:2]
            m.encoding, m.step = "rgb8", vis.shape[1] * 3
            m.data = vis.tobytes()
            self.overlay_pub.publish(m)


class TrailnavNode:
    """The ROS 1 node: the shared :class:`~trailnav.ros.core.NodeCore` over rospy.

    Args:
        cfg: its configuration (topic names checked with :func:`check_topic_names`).
        pipeline: the navigation pipeline (model loaded).
        on_stop: called once the node has stopped itself (a failed watchdog), to end the
            main loop.
    """

    def __init__(
        self,
        cfg: NodeConfig,
        pipeline: NavigationPipeline,
        on_stop: Callable[[], None] | None = None,
    ) -> None:
        self.cfg = cfg
        self.pipeline = pipeline
        compressed = cfg.subscribes_compressed
        self._master_lost = False
        self.exit_code: int | None = None
        self.exit_reason = ""
        self._on_stop = on_stop
        self._stop_lock = threading.Lock()
        self.transport = _Rospy(cfg, pipeline)
        self.cmd_pub = self.transport.cmd_pub
        self.core = node_core(pipeline, self.transport, cfg, on_fail=self._fail)
        self._extra_subs: list[Any] = []
        info_topic = cfg.resolved_camera_info_topic
        if info_topic is not None:
            self._extra_subs.append(
                rospy.Subscriber(info_topic, CameraInfo, self._on_camera_info, queue_size=1)
            )
        if cfg.odom_topic:
            from nav_msgs.msg import Odometry  # only with an odometry topic: python3-nav-msgs

            self._extra_subs.append(
                rospy.Subscriber(cfg.odom_topic, Odometry, self.core.odometry_message, queue_size=1)
            )
        if cfg.branch_topic:
            on_branch = self.core.branch_message
            sub = rospy.Subscriber(cfg.branch_topic, String, on_branch, queue_size=10)
            self.core.branch_topic = sub.resolved_name  # in messages: the topic's full name
            self._extra_subs.append(sub)
        self._tf: Any = None
        self._tf_listener: Any = None
        self._tf_timer: Any = None
        if cfg.use_tf:
            try:
                import tf2_ros
            except ImportError:
                rospy.loginfo(
                    "trailnav: tf2_ros is not installed: the camera's mounting comes from the "
                    "configuration (navigation.camera)"
                )
            else:
                self._tf = tf2_ros.Buffer()
                self._tf_listener = tf2_ros.TransformListener(self._tf)
                self._tf_timer = rospy.Timer(rospy.Duration(1.0), lambda _e: self._lookup_mount())
        self.sub = rospy.Subscriber(
            cfg.image_topic,
            CompressedImage if compressed else Image,
            self._on_image,
            queue_size=1,
            buff_size=cfg.buff_size_bytes,
            tcp_nodelay=True,
        )
        self._timer = rospy.Timer(
            rospy.Duration(1.0 / cfg.watchdog_rate_hz), lambda _e: self.core.watchdog()
        )
        rospy.loginfo(started_line(cfg, "Twist"))

    @property
    def processed(self) -> int:
        """Frames run through the pipeline."""
        return self.core.processed

    @property
    def dropped_old(self) -> int:
        """Frames dropped as older than ``max_frame_age_s``."""
        return self.core.dropped_old

    def _fail(self, reason: str) -> None:
        """The core cannot go on: zero Twist, exit status :data:`EXIT_FAULT`."""
        self.stop(reason, EXIT_FAULT)
        if self._on_stop is not None:
            self._on_stop()

    def check_watchdog(self) -> None:
        """Stop the node (:data:`EXIT_FAULT`) when its watchdog timer no longer looks."""
        if not self._timer.is_alive():
            self.core.fail("the watchdog timer stopped")
        elif (stalled := self.core.watchdog_stalled()) is not None:
            self.core.fail(stalled)

    def _on_image(self, msg: Any) -> None:
        self.core.offer(msg, msg.header.stamp.to_sec() if msg.header.stamp else 0.0)

    def _on_camera_info(self, msg: Any) -> None:
        self.core.camera_info(msg.width, msg.height, msg.K, msg.header.frame_id, msg.D)

    def _lookup_mount(self) -> None:
        """The camera's mounting from TF, ``base_frame`` -> the image's frame."""
        tf = self._tf
        if tf is not None:
            self.core.mount_from_tf(
                lambda target, source: tf.lookup_transform(target, source, rospy.Time(0)).transform,
                self.cfg.base_frame,
            )

    # ------------------------------------------------------------------------ stopping
    def stop(self, reason: str, exit_code: int = 0) -> None:
        """Publish a zero Twist and its status with ``reason``; stop publishing.

        Waits (<= 2 s) until both are written to every subscriber's connection. A fault
        (``exit_code`` :data:`EXIT_FAULT`) gives a FAULT zero, a stop a STOPPED one.
        """
        with self._stop_lock:
            if self.core.stopping:
                return
            self._stop(reason, exit_code)

    def _stop(self, reason: str, exit_code: int) -> None:
        self.exit_code, self.exit_reason = exit_code, reason
        # Counted here, off the per-frame path: a frame's command may still go out before the
        # zero, but the wait also needs empty queues and idle writers, which come after the zero.
        pubs = (self.transport.cmd_pub, self.transport.status_pub)
        before = {pub: sent_counts(pub) for pub in pubs}
        status = CommandStatus.FAULT if exit_code == EXIT_FAULT else CommandStatus.STOPPED
        self.core.final_zero(reason, status)  # nothing after the zero command
        deadline = time.monotonic() + 2.0
        while not (out := all(written(pub, counts) for pub, counts in before.items())):
            if time.monotonic() >= deadline:
                break
            time.sleep(0.01)
        if out:
            rospy.loginfo("trailnav: zero velocity published on %s", self.cfg.cmd_topic)
        else:
            rospy.logwarn(
                "trailnav: zero velocity published on %s, but not written to every subscriber "
                "within 2 s",
                self.cfg.cmd_topic,
            )

    def check_master(self, expected_pid: int | None) -> int | None:
        """One look at the master; returns the pid to expect next time.

        A master that answers with another pid than before has restarted: :meth:`stop` with
        exit code :data:`EXIT_MASTER_RESTARTED`.
        """
        uri = rosgraph.get_master_uri()
        pid = master_pid(uri, rospy.get_caller_id())
        if pid is None:
            if not self._master_lost:
                rospy.logwarn(
                    "trailnav: the ROS master at %s does not answer; existing connections carry "
                    "on, new ones cannot be made",
                    uri,
                )
                self._master_lost = True
            return expected_pid
        if self._master_lost:
            self._master_lost = False
            rospy.loginfo("trailnav: the ROS master at %s answers again", uri)
        if expected_pid is not None and pid != expected_pid:
            reason = (
                f"the ROS master at {uri} restarted (pid {expected_pid} -> {pid}): this node's "
                "publishers and subscribers are no longer registered and no new connection can "
                "reach it; exiting so that a supervisor (roslaunch respawn, systemd) restarts it"
            )
            rospy.logfatal("trailnav: %s", reason)
            self.stop(reason, EXIT_MASTER_RESTARTED)
        return pid


def check_topic_names(cfg: NodeConfig) -> None:
    """Raise :class:`ConfigError` naming the setting of a topic name ROS 1 does not allow."""
    for key, topic in node_topics(cfg).items():
        if not rosgraph.names.is_legal_name(topic):
            raise ConfigError(
                f"{topic!r} is not a legal ROS topic name (a letter, '/' or '~', then "
                "letters, digits, '_' and single '/')",
                path=key,
            )


def resolve_config(
    cfg: NodeConfig, params: Mapping[str, Any], flags: Mapping[str, Any], prefix: str = "~"
) -> NodeConfig:
    """``cfg`` (defaults or YAML) < private parameters < command-line flags, checked.

    Args:
        cfg: the defaults or the ``--config`` YAML.
        params: the node's private parameters (name in its namespace -> value).
        flags: the settings given as flags (field -> value).
        prefix: the node's namespace, ``/trailnav/``: errors name ``parameter /trailnav/x``.

    Raises:
        ConfigError: a parameter that is not the node's, or a value of the wrong type or out
            of range (naming the parameter, the value and what it must be).
    """
    unknown = unknown_parameters(list(params), ros1=True)
    if unknown:
        known = [k for k, p in NODE_PARAMETERS.items() if p.ros1]
        raise ConfigError(
            f"unknown parameter{'s' * (len(unknown) > 1)} "
            f"{', '.join(prefix + u for u in unknown)}{renamed_note(unknown)}; the node's "
            f"parameters are {', '.join(known)}"
        )
    labels = {key: f"parameter {prefix}{key}" for key in params}
    values = {
        key: parameter_value(labels[key], NODE_PARAMETERS[key], raw) for key, raw in params.items()
    }
    return with_settings(with_settings(cfg, values, labels), flags)


def _private_params(prefix: str) -> dict[str, Any]:
    """The parameters in the node's namespace ``prefix`` (``/trailnav/``) on the master."""
    names = [n for n in rospy.get_param_names() if n.startswith(prefix)]
    return {n[len(prefix) :]: rospy.get_param(n) for n in names}


def _refuse_start(err: Exception, prefix: str, params: Mapping[str, Any]) -> int:
    """Log why the node does not start; remove the private parameters its command line set."""
    rospy.logfatal("trailnav: %s", err)
    own = sorted(load_command_line_node_params(sys.argv))
    removed = []
    for key in own:
        try:
            rospy.delete_param(prefix + key)
            removed.append(prefix + key)
        except (KeyError, rospy.ROSException, OSError):
            pass
    if removed:
        rospy.logfatal(
            "trailnav: removed this command line's private parameters from the parameter "
            "server (%s), so that they do not stay for the next start",
            ", ".join(removed),
        )
    text = str(err)
    for key in sorted(set(params) - set(own)):
        if re.search(rf"(?<![\w/]){re.escape(prefix + key)}(?![\w/])", text):
            rospy.logfatal(
                "trailnav: %s was set before this start (a launch file, rosparam): correct it "
                "there, or clear it with: rosparam delete %s",
                prefix + key,
                prefix + key,
            )
    rospy.signal_shutdown(text)
    return 1


def run_node(cfg: NodeConfig, flags: dict[str, Any], name: str = "trailnav") -> int:
    """Start the node, load the model (before any command is sent), spin; the exit code.

    A refused start (a bad parameter, model or topic name) logs why and returns 1.
    """
    if not rosgraph.names.is_legal_base_name(name):
        raise ConfigError(
            f"{name!r} is not a legal ROS node name (a letter, then letters, digits and '_')",
            path="--name",
        )
    # Signals are handled here, not by rospy: the zero Twist must go out before shutdown.
    rospy.init_node(name, anonymous=False, disable_signals=True)
    prefix = rospy.get_name().rstrip("/") + "/"
    params: dict[str, Any] = {}
    try:
        params = _private_params(prefix)
        cfg = resolve_config(cfg, params, flags, prefix)
        check_topic_names(cfg)
        pipeline, runs_on = node_pipeline(cfg)
    except TrailnavError as err:
        return _refuse_start(err, prefix, params)
    rospy.loginfo(runs_on)
    stop = threading.Event()
    signals: list[str] = []

    def on_signal(sig: int, _frame: Any) -> None:
        signals.append(signal.Signals(sig).name)
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    try:
        node = TrailnavNode(cfg, pipeline, on_stop=stop.set)
    except (ValueError, rospy.ROSException) as err:  # what the checks above did not foresee
        return _refuse_start(err, prefix, params)
    pid: int | None = None
    while not rospy.is_shutdown() and node.exit_code is None:
        pid = node.check_master(pid)
        node.check_watchdog()
        if stop.wait(MASTER_CHECK_S):
            break
    if signals and node.exit_code is None:
        rospy.loginfo("trailnav: %s -> zero velocity, shutting down", signals[0])
        node.stop(f"shutdown ({signals[0]})")
    elif node.exit_code is None:
        node.stop("shutdown")
    rospy.signal_shutdown(node.exit_reason)
    return node.exit_code or 0
