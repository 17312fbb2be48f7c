"""``trailnav ros``: camera topic in, ``/cmd_vel`` out.

Design for bounded latency: the subscriber has a queue of one and a receive buffer big enough
for a whole frame; the callback only stores the newest message and wakes the worker thread, so
when frames arrive faster than they can be processed the old ones are replaced, never queued.
Frames older than ``max_frame_age_s`` when the worker picks them up are dropped. A watchdog
publishes a zero Twist whenever no frame has been processed for ``watchdog_s``. A message that
cannot be decoded (wrong encoding, wrong size, empty data) gives a zero Twist and a logged
reason; the node stays up.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import replace
from typing import Any

import numpy as np
import rospy
from geometry_msgs.msg import Twist
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import String

from trailnav.errors import ConfigError, TrailnavError
from trailnav.io.images import decode_compressed, decode_ros_image
from trailnav.io.overlay import annotate
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.ros.config import NodeConfig
from trailnav.types import CommandStatus, Frame, VelocityCommand

__all__ = ["TrailnavNode", "run_node"]


def _twist(cmd: VelocityCommand) -> Twist:
    t = Twist()
    t.linear.x, t.linear.y, t.angular.z = cmd.vx, cmd.vy, cmd.yaw_rate
    return t


class TrailnavNode:
    """The node's state: newest frame slot, worker thread, watchdog timer, publishers."""

    def __init__(self, cfg: NodeConfig, pipeline: NavigationPipeline) -> None:
        self.cfg = cfg
        self.pipeline = pipeline
        compressed = cfg.compressed
        if compressed is None:
            compressed = cfg.image_topic.rstrip("/").endswith("compressed")
        self._compressed = compressed
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._newest: tuple[Any, float] | None = None
        self._last_processed = time.monotonic()
        self._stale = False
        self.processed = 0
        self.dropped_old = 0
        self.cmd_pub = rospy.Publisher(cfg.cmd_topic, Twist, queue_size=1)
        self.overlay_pub = rospy.Publisher(cfg.overlay_topic, Image, queue_size=1)
        self.status_pub = rospy.Publisher(cfg.status_topic, String, queue_size=1)
        self.sub = rospy.Subscriber(
            cfg.image_topic,
            CompressedImage if compressed else Image,
            self._on_image,
            queue_size=1,
            buff_size=cfg.buff_size_bytes,
            tcp_nodelay=True,
        )
        self._worker = threading.Thread(target=self._loop, name="trailnav-worker", daemon=True)
        self._worker.start()
        self._timer = rospy.Timer(rospy.Duration(1.0 / cfg.watchdog_rate_hz), self._watchdog)
        rospy.loginfo(
            "trailnav: %s (%s) -> %s; watchdog %.2f s, max frame age %.2f s",
            cfg.image_topic,
            "CompressedImage" if compressed else "Image",
            cfg.cmd_topic,
            cfg.watchdog_s,
            cfg.max_frame_age_s,
        )

    # ------------------------------------------------------------------------ callbacks
    def _on_image(self, msg: Any) -> None:
        with self._lock:
            self._newest = (msg, time.monotonic())
        self._wake.set()

    def _watchdog(self, _event: Any) -> None:
        if time.monotonic() - self._last_processed > self.cfg.watchdog_s:
            if not self._stale:
                rospy.logwarn(
                    "trailnav: no frame for %.2f s on %s -> zero velocity",
                    self.cfg.watchdog_s,
                    self.cfg.image_topic,
                )
                self._stale = True
            cmd = VelocityCommand.zero(
                rospy.get_time(), CommandStatus.STOPPED, f"no frame for {self.cfg.watchdog_s} s"
            )
            self._publish(cmd, None)

    # ------------------------------------------------------------------------ worker
    def _loop(self) -> None:
        while not rospy.is_shutdown():
            if not self._wake.wait(timeout=0.1):
                continue
            with self._lock:
                item, self._newest = self._newest, None
                self._wake.clear()
            if item is None:
                continue
            try:
                self._process(*item)
            except Exception as err:  # fail safe: never leave the last command running
                rospy.logerr("trailnav: unexpected error on a frame: %r -> zero velocity", err)
                reason = f"internal error: {err!r}"
                self._publish(
                    VelocityCommand.zero(rospy.get_time(), CommandStatus.FAULT, reason), None
                )

    def _process(self, msg: Any, received_mono: float) -> None:
        stamp = msg.header.stamp.to_sec() if msg.header.stamp else 0.0
        now = rospy.get_time()
        if stamp <= 0.0:
            stamp = now - (time.monotonic() - received_mono)
        age = now - stamp
        if age > self.cfg.max_frame_age_s:
            self.dropped_old += 1
            rospy.logdebug("trailnav: dropped a frame %.3f s old", age)
            return
        where = self.cfg.image_topic
        try:
            if self._compressed:
                img = decode_compressed(bytes(msg.data), where)
            else:
                img = decode_ros_image(
                    msg.encoding, msg.height, msg.width, msg.step, bytes(msg.data), where
                )
        except TrailnavError as err:
            rospy.logwarn("trailnav: %s -> zero velocity", err)
            self._last_processed = time.monotonic()
            self._publish(VelocityCommand.zero(stamp, CommandStatus.FAULT, str(err)), None)
            return
        out = self.pipeline.step(Frame(img, stamp, self.processed))
        self.processed += 1
        self._last_processed = time.monotonic()
        if self._stale:
            rospy.loginfo("trailnav: frames are back")
            self._stale = False
        self._publish(out.command, (img, out))

    def _publish(self, cmd: VelocityCommand, detail: Any) -> None:
        self.cmd_pub.publish(_twist(cmd))
        status = {
            "stamp": cmd.stamp,
            "status": cmd.status.value,
            "reason": cmd.reason,
            "vx": cmd.vx,
            "vy": cmd.vy,
            "yaw_rate": cmd.yaw_rate,
            "processed": self.processed,
            "dropped_old": self.dropped_old,
        }
        if detail is not None:
            status["segment_ms"] = round(detail[1].segment_ms, 2)
            status["plan_ms"] = round(detail[1].plan_ms, 3)
        self.status_pub.publish(String(data=json.dumps(status)))
        if detail is not None and self.overlay_pub.get_num_connections() > 0:
            img, out = detail
            self.overlay_pub.publish(self._overlay(img, out))

    def _overlay(self, img: np.ndarray, out: Any) -> Image:
        vis = annotate(img, out, self.pipeline.planner.camera)
        m = Image()
        m.header.stamp = rospy.Time.from_sec(out.command.stamp)
        m.height, m.width = vis.shape[:2]
        m.encoding, m.step = "rgb8", vis.shape[1] * 3
        m.data = vis.tobytes()
        return m


_PARAMS = {
    "image_topic": str,
    "cmd_topic": str,
    "model": str,
    "providers": str,
    "watchdog_s": float,
    "max_frame_age_s": float,
    "compressed": bool,
}


def resolve_config(cfg: NodeConfig, flags: dict[str, Any]) -> NodeConfig:
    """``cfg`` (defaults or YAML) < private parameters (``~name``) < command-line flags."""
    values: dict[str, Any] = {}
    for key, typ in _PARAMS.items():
        if rospy.has_param(f"~{key}"):
            raw = rospy.get_param(f"~{key}")
            try:
                values[key] = typ(raw)
            except (TypeError, ValueError) as err:
                raise ConfigError(
                    f"parameter ~{key}: expected {typ.__name__}, got {raw!r}"
                ) from err
    values.update(flags)
    out = replace(cfg, **values)
    if not out.watchdog_s > 0 or not out.max_frame_age_s > 0:
        raise ConfigError("watchdog_s and max_frame_age_s must be positive")
    return out


def run_node(cfg: NodeConfig, flags: dict[str, Any], name: str = "trailnav") -> int:
    """Start the node, load the model (before any command is sent), spin; the exit code."""
    from trailnav.cli.run import load_segmenter

    rospy.init_node(name, anonymous=False)
    try:
        cfg = resolve_config(cfg, flags)
        pipeline = NavigationPipeline(load_segmenter(cfg.model, cfg.providers), cfg.navigation)
    except TrailnavError as err:
        rospy.logfatal("trailnav: %s", err)
        return 1
    TrailnavNode(cfg, pipeline)
    rospy.spin()
    return 0
