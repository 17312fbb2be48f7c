"""``trailnav bench ros2``: camera image published -> Twist received, over real DDS.

As ``bench ros`` (:mod:`trailnav.bench.ros1`) for ROS 2: the trailnav node runs as a separate
process (``python -m trailnav ros2``), this process is the camera and the listener, both on a
``ROS_DOMAIN_ID`` of their own with discovery limited to localhost. Frames are published with
the best-effort QoS of a camera driver (keep last 1), stamped when published; Twists and statuses
are received reliably. Both ends use trailnav's Fast DDS profile (shared memory that holds a
whole frame). Rows are named as ``bench ros``'s with a ``ros2_`` prefix, so
``bench ros --ros2-python`` can report both from one run; each rate also says what became of
every frame published: answered, dropped as stale, replaced by a newer one, lost on the way
(reported by Fast DDS) or unaccounted (gone without a trace).

rclpy (through :mod:`trailnav.ros.node2`, which preloads its middleware) and the message
packages are imported by the functions that use them (only :mod:`trailnav.ros` imports ROS at
module level): :func:`require_ros` fails at once where they are missing.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from trailnav.bench.latency import LatencyRun, Replies, baseline_rows, sweep_rates, wait_until
from trailnav.errors import TrailnavError
from trailnav.ros.config import use_large_frame_profile
from trailnav.sim.frames import trail_images

__all__ = ["bench_ros2", "require_ros"]

_NS = "trailnav_bench2"


def require_ros() -> None:
    """Import the ROS 2 node's module: rclpy, after its middleware preload, and the messages.

    Raises:
        ImportError: rclpy or a message package is not installed.
    """
    import trailnav.ros.node2  # noqa: F401


def bench_ros2(run: LatencyRun) -> list[dict[str, Any]]:
    """Latency from image published to Twist received over DDS, per camera rate.

    Args:
        run: the model, the camera rates, the window, the frame size and the threads.

    Returns:
        ``{"name", "value", "unit"}`` rows: ``ros2_baseline_pipeline_ms`` (this process, frames
        back to back) and, per rate ``R``, ``ros2_baseline_pipeline_ms_<R>hz`` (one frame per
        camera period), ``ros2_latency_{median,p99,max,growth}_ms_<R>hz``,
        ``ros2_node_median_ms_<R>hz`` (the node's own share), ``ros2_commands_per_frame_<R>hz``,
        ``ros2_latency_ratio_<R>hz``,
        ``ros2_frames_{sent,answered,dropped_stale,replaced,lost_reported,unaccounted}_<R>hz``
        and ``ros2_frames_accounted_<R>hz`` (answered + dropped as stale + replaced by a newer
        frame + reported lost, per frame published: below 1, frames vanished unreported).

    Raises:
        TrailnavError: the node did not come up, or no command came back.
        ImportError: rclpy or a message package is not installed.
    """
    require_ros()  # first: the middleware is preloaded before rclpy is imported
    from geometry_msgs.msg import Twist
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    from std_msgs.msg import String

    from trailnav.ros.node2 import SENSOR_QOS, rclpy  # the middleware is preloaded there

    model, rates_hz, seconds, threads = run.model, run.rates_hz, run.seconds, run.threads
    w, h = run.size
    frames = trail_images(12, (w, h))
    out = baseline_rows(model, frames, threads, rates_hz, prefix="ros2_")
    base = float(out[0]["value"])

    os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randrange(20, 200)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    use_large_frame_profile()  # what trailnav recommends for the camera driver, and uses itself
    image_topic, cmd_topic = f"/{_NS}/image", f"/{_NS}/cmd_vel"
    log = tempfile.TemporaryFile()  # noqa: SIM115  (the node's log; closed in the finally)
    node_proc = subprocess.Popen(
        [
            sys.executable, "-m", "trailnav", "ros2", "--model", model, "--name", _NS,
            "--image-topic", image_topic, "--cmd-topic", cmd_topic,
            "--camera-info-topic", "none",
        "--threads", str(threads),
        ],
        env=dict(os.environ),
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=False,  # in the benchmark's session: a Ctrl-C stops both
    )  # fmt: skip
    rclpy.init()
    node = rclpy.create_node("trailnav_bench2_camera")
    replies = Replies()

    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Twist, cmd_topic, replies.on_twist, reliable)
    node.create_subscription(String, f"/{_NS}/status", replies.on_status, reliable)
    pub = node.create_publisher(Image, image_topic, SENSOR_QOS)
    # One thread publishes and, between frames, spins (callbacks run only while spinning).
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)

    def spin_until(t_mono: float) -> None:
        while True:
            left = t_mono - time.monotonic()
            if left <= 0:
                return
            executor.spin_once(timeout_sec=min(left, 0.005))

    def image(img: np.ndarray, stamp_s: float) -> Any:
        m = Image()
        sec = int(stamp_s)
        m.header.stamp.sec, m.header.stamp.nanosec = sec, int((stamp_s - sec) * 1e9)
        m.height, m.width = int(img.shape[0]), int(img.shape[1])
        m.encoding, m.step = "rgb8", int(img.shape[1] * 3)
        m.data = img.tobytes()
        return m

    try:

        def node_up() -> bool:
            if node_proc.poll() is not None:
                log.seek(0)
                err = log.read().decode(errors="replace")
                raise TrailnavError(f"bench ros2: the node exited: {err[-2000:]}")
            return pub.get_subscription_count() > 0 and bool(replies.snapshot()[0])

        wait_until(
            "bench ros2",
            node_up,
            60.0,
            "the trailnav node (its watchdog Twist)",
            lambda: spin_until(time.monotonic() + 0.01),
        )
        out += sweep_rates(
            "bench ros2",
            rates_hz,
            seconds,
            frames,
            lambda img, stamp: pub.publish(image(img, stamp)),
            spin_until,
            replies,
            base,
            prefix="ros2_",
        )
    finally:
        node_proc.send_signal(signal.SIGTERM)
        try:
            node_proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            node_proc.kill()
            node_proc.wait(timeout=20)
        log.close()
        node.destroy_node()
        rclpy.shutdown()
    return out
