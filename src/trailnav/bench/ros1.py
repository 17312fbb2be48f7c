"""``trailnav bench ros``: camera image published -> Twist received, through a real ROS master.

The benchmark starts its own roscore on a free loopback port and the trailnav node as a
separate process (``python -m trailnav ros``), exactly as on the robot. This process plays the
camera: it publishes rendered 640x480 garden frames as ``sensor_msgs/Image`` rgb8 at a fixed
rate, each stamped when it is published, and listens to the node's ``geometry_msgs/Twist`` and
its JSON ``~status`` (which carries the stamp of the frame each command came from).

The node publishes the Twist and then the status of one frame from the same thread, so the
k-th command Twist and the k-th command status belong together; the latency of a frame is the
Twist's arrival time minus the frame's stamp (one clock: both ends are on this machine).
Watchdog commands (no frame for ``no_frame_timeout_s``; their status has no ``segment_ms``) are
excluded.

Per rate: median, p99 and max latency, the fraction of published frames that produced a
command, and the latency growth (median of the last third of the window minus the first
third): a node that queues frames instead of taking the newest shows a growing latency at a
rate above what it can process. The baseline is the pipeline's own per-frame time on the same
frames, measured in this process before the node starts.

rospy and the message packages are imported by the functions that use them (only
:mod:`trailnav.ros` imports ROS at module level): :func:`require_ros` fails at once where they
are missing.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from trailnav.bench.latency import LatencyRun, Replies, baseline_rows, sweep_rates, wait_until
from trailnav.errors import TrailnavError
from trailnav.sim.frames import trail_images

__all__ = ["bench_ros", "require_ros", "roscore"]

_NS = "trailnav_bench"


def require_ros() -> None:
    """Import rospy and the message packages the benchmark uses.

    Raises:
        ImportError: one of them is not installed.
    """
    import rospy  # noqa: F401
    from geometry_msgs.msg import Twist  # noqa: F401
    from sensor_msgs.msg import Image  # noqa: F401
    from std_msgs.msg import String  # noqa: F401


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _sleep() -> None:
    time.sleep(0.01)


def loopback_env(port: int, home: str) -> dict[str, str]:
    """This process's environment pointed at a ROS master on loopback ``port``, logs in ``home``."""
    env = dict(os.environ)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_IP="127.0.0.1",
        ROS_HOSTNAME="127.0.0.1",
        ROS_HOME=home,
        ROS_LOG_DIR=os.path.join(home, "log"),
    )
    return env


@contextmanager
def roscore(home: str) -> Iterator[dict[str, str]]:
    """A roscore on a free loopback port; yields the environment that points at it.

    The core runs in its own process group and is stopped by its process id on exit.
    """
    port = _free_port()
    env = loopback_env(port, home)
    try:
        core = subprocess.Popen(
            ["roscore", "-p", str(port)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except FileNotFoundError as err:
        raise TrailnavError(
            "bench ros: roscore not found; on Debian/Ubuntu: apt-get install ros-core"
        ) from err
    try:
        import rosgraph

        master = rosgraph.Master("/trailnav_bench_probe", master_uri=env["ROS_MASTER_URI"])
        wait_until("bench ros", master.is_online, 30.0, f"roscore on port {port}", _sleep)
        yield env
    finally:
        os.killpg(core.pid, signal.SIGTERM)
        core.wait(timeout=20)


def _image(img: np.ndarray, stamp_s: float) -> Any:
    import rospy
    from sensor_msgs.msg import Image

    m = Image()
    m.header.stamp = rospy.Time.from_sec(stamp_s)
    m.height, m.width = img.shape[:2]
    m.encoding = "rgb8"
    m.step = img.shape[1] * 3
    m.data = img.tobytes()
    return m


def bench_ros(run: LatencyRun) -> list[dict[str, Any]]:
    """Latency from image published to Twist received, per camera rate.

    Args:
        run: the model, the camera rates, the window, the frame size and the threads.

    Returns:
        ``{"name", "value", "unit"}`` rows: ``baseline_pipeline_ms`` (this process, frames
        back to back) and ``baseline_pipeline_ms_<R>hz`` (one frame per camera period),
        ``latency_median_ms_<R>hz``, ``latency_p99_ms_<R>hz``, ``latency_max_ms_<R>hz``,
        ``latency_growth_ms_<R>hz``, ``node_median_ms_<R>hz`` (frame received by the node to
        its command published), ``commands_per_frame_<R>hz``,
        ``latency_ratio_<R>hz`` (median / baseline), and what became of the frames published
        (:func:`~trailnav.bench.latency.rate_rows`):
        ``frames_{sent,answered,dropped_stale,replaced,unaccounted}_<R>hz`` and
        ``frames_accounted_<R>hz``.

    Raises:
        TrailnavError: roscore or the node did not come up, or no command came back.
        ImportError: rospy or a message package is not installed.
    """
    require_ros()
    import rospy
    from sensor_msgs.msg import Image

    model, rates_hz, seconds, threads = run.model, run.rates_hz, run.seconds, run.threads
    w, h = run.size
    frames = trail_images(12, (w, h))
    out = baseline_rows(model, frames, threads, rates_hz)
    base_ms = float(out[0]["value"])

    with tempfile.TemporaryDirectory(prefix="trailnav_bench_ros_") as home, roscore(home) as env:
        for key in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOSTNAME"):
            os.environ[key] = env[key]
        image_topic, cmd_topic = f"/{_NS}/image", f"/{_NS}/cmd_vel"
        node = subprocess.Popen(
            [
                sys.executable, "-m", "trailnav", "ros", "--model", model, "--name", _NS,
                "--image-topic", image_topic, "--cmd-topic", cmd_topic,
                "--threads", str(threads),
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )  # fmt: skip
        try:
            from geometry_msgs.msg import Twist
            from std_msgs.msg import String

            rospy.init_node("trailnav_bench_camera", anonymous=True, disable_signals=True)
            replies = Replies()
            subs = [
                rospy.Subscriber(cmd_topic, Twist, replies.on_twist, queue_size=1000),
                rospy.Subscriber(f"/{_NS}/status", String, replies.on_status, queue_size=1000),
            ]
            pub = rospy.Publisher(image_topic, Image, queue_size=1)

            def node_up() -> bool:
                if node.poll() is not None:
                    err = node.stderr.read().decode(errors="replace") if node.stderr else ""
                    raise TrailnavError(f"bench ros: the node exited: {err[-2000:]}")
                return pub.get_num_connections() > 0 and bool(replies.snapshot()[0])

            wait_until("bench ros", node_up, 60.0, "the trailnav node (its watchdog Twist)", _sleep)
            out += sweep_rates(
                "bench ros",
                rates_hz,
                seconds,
                frames,
                lambda img, stamp: pub.publish(_image(img, stamp)),
                lambda t: time.sleep(max(0.0, t - time.monotonic())),
                replies,
                base_ms,
            )
            for sub in subs:
                sub.unregister()
            pub.unregister()
        finally:
            os.killpg(node.pid, signal.SIGTERM)
            try:
                node.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(node.pid, signal.SIGKILL)
                node.wait(timeout=20)
    return out
