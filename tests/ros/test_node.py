"""Integration tests of ``trailnav ros`` against a real roscore (Debian's ROS 1 packages).

A roscore and the node run as subprocesses on loopback; this process publishes camera frames
rendered by the simulator and listens to /cmd_vel and ~status. Every wait is bounded and polls
for the event it needs (no fixed sleeps).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

rospy = pytest.importorskip("rospy", reason="needs Debian's python3-rospy (make test installs it)")
from geometry_msgs.msg import Twist  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from tests.helpers.failing_watchdog import FAILING_WATCHDOG  # noqa: E402


def wait_for(cond: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.01)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def publish_until(
    pub: rospy.Publisher, make: Callable[[], Image], cond: Callable[[], bool], what: str
) -> None:
    """Publish a freshly stamped message every 0.1 s until ``cond`` holds (a camera streams;
    a single message can legitimately be dropped as too old when the machine is loaded)."""
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:
        pub.publish(make())
        t_next = time.monotonic() + 0.1
        while time.monotonic() < t_next:
            if cond():
                return
            time.sleep(0.005)
    raise AssertionError(f"timed out after 15 s waiting for {what}")


@pytest.fixture(scope="module")
def ros_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    from trailnav.bench.ros1 import roscore

    with roscore(str(tmp_path_factory.mktemp("ros_home"))) as env:
        os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOSTNAME")})
        rospy.init_node("trailnav_test", anonymous=True, disable_signals=True)
        yield env


class Listener:
    def __init__(self, ns: str) -> None:
        self.twists: list[tuple[float, Twist]] = []
        self.status: list[dict] = []
        self.lock = threading.Lock()
        self.subs = [
            rospy.Subscriber("/cmd_vel", Twist, self._on_twist, queue_size=100),
            rospy.Subscriber(f"/{ns}/status", String, self._on_status, queue_size=100),
        ]
        wait_for(lambda: all(s.get_num_connections() > 0 for s in self.subs), 10, "connections")

    def _on_twist(self, msg: Twist) -> None:
        with self.lock:
            self.twists.append((time.monotonic(), msg))

    def _on_status(self, msg: String) -> None:
        with self.lock:
            self.status.append(json.loads(msg.data))

    def close(self) -> None:
        for s in self.subs:
            s.unregister()


def frame_msg(img: np.ndarray, encoding: str = "rgb8") -> Image:
    m = Image()
    m.header.stamp = rospy.Time.now()
    m.height, m.width = img.shape[:2]
    m.encoding = encoding
    m.step = img.shape[1] * 3
    m.data = img.tobytes()
    return m


@pytest.fixture(scope="module")
def frames(garden_frames: list[np.ndarray]) -> list[np.ndarray]:
    return garden_frames


@pytest.fixture(scope="module")
def node(ros_env: dict[str, str], tiny_onnx_model: Path) -> Iterator[subprocess.Popen]:
    name = "trailnav_ut"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "trailnav",
            "ros",
            "--model",
            str(tiny_onnx_model),
            "--name",
            name,
            "_no_frame_timeout_s:=0.5",
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    pub = rospy.Publisher("/camera/color/image_raw", Image, queue_size=1)
    try:
        wait_for(lambda: pub.get_num_connections() > 0 or proc.poll() is not None, 60.0, "node")
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        proc.pub = pub  # type: ignore[attr-defined]
        proc.ns = name  # type: ignore[attr-defined]
        yield proc
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


def test_frames_give_twists_within_limits(node, frames) -> None:
    lis = Listener(node.ns)
    try:
        wait_for(lambda: node.pub.get_num_connections() > 0, 10, "subscriber")

        def n_processed() -> int:
            return sum("segment_ms" in s for s in lis.status)

        for i, img in enumerate(frames):
            publish_until(
                node.pub,
                lambda img=img: frame_msg(img),
                lambda i=i: n_processed() > i,
                f"the status of frame {i}",
            )
        processed = [s for s in lis.status if "segment_ms" in s]
        assert len(processed) >= len(frames) - 1
        for s in processed:
            assert all(np.isfinite([s["vx"], s["vy"], s["yaw_rate"]]))
            assert 0.0 <= s["vx"] <= 0.6 + 1e-9 and abs(s["yaw_rate"]) <= 1.2 + 1e-9
        assert lis.twists  # the commands were published on /cmd_vel
    finally:
        lis.close()


def test_watchdog_publishes_zero_when_frames_stop(node, frames) -> None:
    lis = Listener(node.ns)
    try:
        publish_until(
            node.pub,
            lambda: frame_msg(frames[0]),
            lambda: any("segment_ms" in s for s in lis.status),
            "a processed frame",
        )
        wait_for(lambda: any(s["status"] == "stopped" for s in lis.status), 5, "the watchdog")
        with lis.lock:
            i_stop = next(i for i, s in enumerate(lis.status) if s["status"] == "stopped")
            stop = lis.status[i_stop]
            last = [s for s in lis.status[:i_stop] if "segment_ms" in s][-1]
        assert "no frame" in stop["reason"]
        # Not before the watchdog time, by the node's own clock: the frame's capture stamp
        # precedes its processing, after which the watchdog waits 0.5 s.
        assert stop["stamp"] - last["stamp"] >= 0.5 - 1e-3

        # The status and the Twist travel on their own connections: the stopped status can
        # arrive before its Twist does, so wait for the zero on /cmd_vel itself.
        def zero_twist() -> bool:
            with lis.lock:
                twist = lis.twists[-1][1]
            return (twist.linear.x, twist.linear.y, twist.angular.z) == (0.0, 0.0, 0.0)

        wait_for(zero_twist, 5, "a zero Twist on /cmd_vel after the stopped status")
    finally:
        lis.close()


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda m: setattr(m, "encoding", "yuv422"), "encoding 'yuv422' is not handled"),
        (lambda m: setattr(m, "data", m.data[: len(m.data) // 2]), "bytes of data"),
        (lambda m: setattr(m, "data", b""), "bytes of data"),
    ],
)
def test_bad_messages_zero_twist_and_node_stays_up(node, frames, mutate, reason) -> None:
    lis = Listener(node.ns)
    try:

        def bad() -> Image:
            m = frame_msg(frames[1])
            mutate(m)
            return m

        publish_until(
            node.pub, bad, lambda: any(s["status"] == "fault" for s in lis.status), "a fault"
        )
        fault = next(s for s in lis.status if s["status"] == "fault")
        assert reason in fault["reason"]
        assert (fault["vx"], fault["vy"], fault["yaw_rate"]) == (0.0, 0.0, 0.0)
        # still alive: the next good frame is processed
        publish_until(
            node.pub,
            lambda: frame_msg(frames[2]),
            lambda: any("segment_ms" in s for s in lis.status),
            "a good frame after",
        )
        assert node.poll() is None
    finally:
        lis.close()


def test_overlay_is_published_while_subscribed(node, frames) -> None:
    got: list[Image] = []
    sub = rospy.Subscriber(f"/{node.ns}/overlay", Image, got.append, queue_size=5)
    try:
        wait_for(lambda: sub.get_num_connections() > 0, 10, "the overlay connection")
        publish_until(node.pub, lambda: frame_msg(frames[3]), lambda: len(got) > 0, "an overlay")
        img = got[0]
        assert img.encoding == "rgb8" and img.width >= 160
        assert len(img.data) == img.height * img.step
    finally:
        sub.unregister()


def start_node(env: dict[str, str], args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "trailnav", "ros", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def stop_node(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


def compressed_msg(img: np.ndarray, age_s: float = 0.0):  # type: ignore[no-untyped-def]
    import cv2
    from sensor_msgs.msg import CompressedImage

    m = CompressedImage()
    m.header.stamp = rospy.Time.now() - rospy.Duration.from_sec(age_s)
    m.format = "jpeg"
    m.data = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))[1].tobytes()
    return m


def test_yaml_config_compressed_topic_and_old_frames_dropped(
    ros_env, tiny_onnx_model, frames, tmp_path
):
    """NodeConfig from --config YAML: a CompressedImage topic; a frame older than the YAML's
    max_frame_age_s is dropped (counted in ~status) and the next fresh one processed."""
    from sensor_msgs.msg import CompressedImage

    cfg = tmp_path / "node.yaml"
    cfg.write_text(
        f"image_topic: /cam/image/compressed\nmodel: {tiny_onnx_model}\nmax_frame_age_s: 0.3\n"
    )
    name = "trailnav_yaml"
    proc = start_node(ros_env, ["--config", str(cfg), "--name", name])
    pub = rospy.Publisher("/cam/image/compressed", CompressedImage, queue_size=1)
    try:
        wait_for(lambda: pub.get_num_connections() > 0 or proc.poll() is not None, 60.0, "node")
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        lis = Listener(name)
        try:
            publish_until(
                pub,
                lambda: compressed_msg(frames[0]),
                lambda: any("segment_ms" in s for s in lis.status),
                "a processed compressed frame",
            )
            ok = next(s for s in lis.status if "segment_ms" in s)
            assert ok["status"] != "fault" and ok["dropped_old"] == 0  # untrained: may search
            # Frames two seconds late, for a second: the idle worker picks each up and drops
            # it (a fresh frame right behind one would replace it in the one-frame slot).
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                pub.publish(compressed_msg(frames[1], age_s=2.0))
                time.sleep(0.05)
            publish_until(
                pub,
                lambda: compressed_msg(frames[2]),
                lambda: any(s.get("dropped_old", 0) >= 1 for s in lis.status),
                "the old frame counted as dropped",
            )
        finally:
            lis.close()
    finally:
        stop_node(proc)


def test_node_with_a_truncated_model_exits_with_the_reason(ros_env, tiny_onnx_model, tmp_path):
    cut = tmp_path / "cut.onnx"
    cut.write_bytes(tiny_onnx_model.read_bytes()[:2000])
    proc = start_node(ros_env, ["--model", str(cut), "--name", "trailnav_badmodel"])
    try:
        out, _ = proc.communicate(timeout=60)
    finally:
        stop_node(proc)
    assert proc.returncode == 1
    assert "cut.onnx" in out.decode()


def aged_msg(img: np.ndarray, age_s: float) -> Image:
    m = frame_msg(img)
    m.header.stamp = rospy.Time.now() - rospy.Duration.from_sec(age_s)
    return m


def test_stale_frames_are_reported_as_stale_with_their_age(node, frames) -> None:
    """Frames that arrive but are 2 s old (a clock offset between camera and computer): the
    watchdog's zero command says so, and by how much, not only "no frame"."""
    lis = Listener(node.ns)
    try:
        publish_until(
            node.pub,
            lambda: aged_msg(frames[4], 2.0),
            lambda: any("stale" in s["reason"] for s in lis.status),
            "a stale-frame status",
        )
        with lis.lock:
            st = next(s for s in lis.status if "stale" in s["reason"])
        assert st["status"] == "stopped" and (st["vx"], st["vy"], st["yaw_rate"]) == (0, 0, 0)
        assert "frames arrive on /camera/color/image_raw" in st["reason"]
        age = float(st["reason"].split("stale: ")[1].split(" s old")[0])
        assert 2.0 <= age < 3.0 and "clocks" in st["reason"]
    finally:
        lis.close()


class Streamer:
    """Publishes fresh frames at 10 Hz on a thread until closed (a camera that keeps going)."""

    def __init__(self, pub: rospy.Publisher, img: np.ndarray, noise: float = 0.0) -> None:
        self.pub, self.img, self.noise = pub, img, noise
        self.rng = np.random.default_rng(0)
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.done.wait(0.1):
            img = self.img
            if self.noise:  # a live camera's sensor noise: no two frames are bit-identical
                noisy = self.img + self.rng.normal(0.0, self.noise, self.img.shape)
                img = np.clip(noisy, 0, 255).astype(np.uint8)
            self.pub.publish(frame_msg(img))

    def close(self) -> None:
        self.done.set()
        self.thread.join(timeout=5)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stopped_node_sends_a_zero_twist_last(ros_env, frames, sig) -> None:
    name = f"trailnav_sig{int(sig)}"
    proc = start_node(ros_env, ["--name", name])  # the bundled model follows the garden trail
    pub = rospy.Publisher("/camera/color/image_raw", Image, queue_size=1)
    try:
        wait_for(lambda: pub.get_num_connections() > 0 or proc.poll() is not None, 60.0, "node")
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        lis = Listener(name)
        streamer = Streamer(pub, frames[2])
        try:

            def walking() -> bool:
                with lis.lock:
                    return bool(lis.twists) and lis.twists[-1][1].linear.x > 0.05

            wait_for(walking, 30.0, "a walking command")
            os.killpg(proc.pid, sig)  # frames keep coming: the watchdog never fires
            out, _ = proc.communicate(timeout=20)
        finally:
            streamer.close()
        wait_for(lambda: any("shutdown" in s["reason"] for s in lis.status), 5, "the status")

        def zero_last() -> bool:  # the Twist travels on its own connection, beside the status
            with lis.lock:
                last = lis.twists[-1][1]
            return (last.linear.x, last.linear.y, last.angular.z) == (0.0, 0.0, 0.0)

        wait_for(zero_last, 5, "the zero Twist sent at shutdown")
        with lis.lock:
            final = lis.status[-1]
        lis.close()
        assert final["reason"] == f"shutdown ({sig.name})" and final["vx"] == 0.0
        assert proc.returncode == 0
        assert f"{sig.name} -> zero velocity" in out.decode()
    finally:
        stop_node(proc)


def test_a_restarted_master_makes_the_node_exit_with_the_reason(tmp_path, tiny_onnx_model):
    """The master restarts at the same address: the node, whose registrations are lost, says
    so and exits non-zero (for roslaunch respawn / systemd), after a zero Twist."""
    import rosgraph

    from trailnav.bench.ros1 import _free_port, loopback_env

    port = _free_port()
    env = loopback_env(port, str(tmp_path))
    master = rosgraph.Master("/trailnav_probe", master_uri=env["ROS_MASTER_URI"])

    def start_core() -> subprocess.Popen:
        core = subprocess.Popen(
            ["roscore", "-p", str(port)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        wait_for(master.is_online, 30.0, "roscore")
        return core

    def stop_core(core: subprocess.Popen) -> None:
        os.killpg(core.pid, signal.SIGTERM)
        core.wait(timeout=20)

    core = start_core()
    proc = start_node(env, ["--model", str(tiny_onnx_model), "--name", "trailnav_mr"])
    try:

        def registered() -> bool:
            pubs = master.getSystemState()[0]
            return any(t == "/cmd_vel" and "/trailnav_mr" in n for t, n in pubs)

        wait_for(lambda: registered() or proc.poll() is not None, 60.0, "the node registered")
        assert proc.poll() is None
        stop_core(core)
        core = start_core()
        out, _ = proc.communicate(timeout=30)
        text = out.decode()
        assert proc.returncode == 3, text
        assert "the ROS master at" in text and "restarted (pid" in text
        assert "no longer registered" in text and "zero velocity published" in text
    finally:
        stop_node(proc)
        stop_core(core)


def test_camera_info_tf_and_odometry_set_the_camera_and_the_filter_s_motion(
    ros_env, tmp_path
) -> None:
    """A robot's CameraInfo, its static TF base_link -> camera optical frame and its odometry:
    the node measures with the CameraInfo's intrinsics and TF's mounting (above a base frame
    0.05 m over the ground) and moves its filter with the odometry, which a replay of the same
    frames in this process reproduces."""
    import tf2_ros
    from geometry_msgs.msg import TransformStamped
    from nav_msgs.msg import Odometry
    from scipy.spatial.transform import Rotation
    from sensor_msgs.msg import CameraInfo

    from helpers.onnxtools import conv_model
    from helpers.scenes import camera_noise, replay_offsets, scene
    from trailnav.camera import rotation_body_from_optical

    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(60, 80))
    name = "trailnav_rig"
    proc = start_node(
        ros_env,
        ["--model", str(model), "--name", name, "--image-topic", "/rig/image_raw",
         "--odom-topic", "/rig/odom", "_base_height_m:=0.05"],
    )  # fmt: skip
    pitch, height, forward = 0.5, 0.40, 0.10
    tf_msg = TransformStamped()
    tf_msg.header.stamp = rospy.Time.now()
    tf_msg.header.frame_id, tf_msg.child_frame_id = "base_link", "rig_optical"
    tf_msg.transform.translation.x, tf_msg.transform.translation.z = forward, height
    q = Rotation.from_matrix(rotation_body_from_optical(pitch, 0.0)).as_quat()
    r = tf_msg.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in q)
    static = tf2_ros.StaticTransformBroadcaster()
    static.sendTransform(tf_msg)
    k = [200.0, 0.0, 79.5, 0.0, 200.0, 59.5, 0.0, 0.0, 1.0]
    img = scene("left", 160, 120)
    pubs = {
        "img": rospy.Publisher("/rig/image_raw", Image, queue_size=1),
        "info": rospy.Publisher("/rig/camera_info", CameraInfo, queue_size=1),
        "odom": rospy.Publisher("/rig/odom", Odometry, queue_size=1),
    }
    try:
        wait_for(
            lambda: (
                all(p.get_num_connections() > 0 for p in pubs.values()) or proc.poll() is not None
            ),
            60.0,
            "the node's subscriptions",
        )
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        lis = Listener(name)
        try:
            rng = np.random.default_rng(0)

            def frame() -> Image:
                m = frame_msg(camera_noise(img, rng))
                m.header.frame_id = "rig_optical"
                info = CameraInfo(header=m.header, width=160, height=120, K=k)
                odom = Odometry()
                odom.header.stamp = m.header.stamp
                odom.twist.twist.linear.x, odom.twist.twist.angular.z = 0.2, 1.0
                pubs["info"].publish(info)
                pubs["odom"].publish(odom)
                return m

            def ready() -> bool:
                done = [s for s in lis.status if "segment_ms" in s]
                return sum(s["mount"] == "tf" for s in done) >= 6

            publish_until(pubs["img"], frame, ready, "six frames measured with the TF mount")
            with lis.lock:
                done = [dict(s) for s in lis.status if "segment_ms" in s]
        finally:
            lis.close()
    finally:
        stop_node(proc)
    out = proc.stdout.read().decode() if proc.stdout else ""
    assert "camera mounting from TF base_link -> rig_optical: 0.450 m above the ground" in out
    final = done[-1]
    assert (final["camera"], final["mount"], final["motion"]) == ("camera_info", "tf", "odometry")
    for s in done:
        s["odom"] = (0.2, 0.0, 1.0)
    expected = replay_offsets(model, done, img, k, (height + 0.05, pitch, 0.0, forward))
    np.testing.assert_allclose([s["offset_m"] for s in done], expected, atol=2e-4)
    # The configured mounting (0.30 m, 20 deg) would have measured other offsets.
    untilted = [{**s, "mount": "config"} for s in done]
    assert np.max(np.abs(np.subtract(replay_offsets(model, untilted, img, k), expected))) > 0.05


def test_private_parameters_override_the_config_and_a_bad_one_is_named() -> None:
    from trailnav.errors import ConfigError
    from trailnav.ros import node as ros_node
    from trailnav.ros.config import NodeConfig

    params: dict[str, object] = {"odom_timeout_s": "0.75", "camera_height_m": 0.6, "threads": 1}
    params |= {"speed_m_s": 0.4, "filter": "paper"}

    def resolve(flags: dict | None = None) -> NodeConfig:
        return ros_node.resolve_config(NodeConfig(), params, flags or {}, "/tn/")

    cfg = resolve({"base_frame": "body"})
    assert cfg.odom_timeout_s == 0.75 and cfg.base_frame == "body"
    assert cfg.inference_threads == 1
    assert cfg.navigation.camera.height_m == 0.6
    assert cfg.navigation.controller.speed_m_s == 0.4 and cfg.navigation.filter.kind == "paper"
    params["no_frame_timeout_s"] = "1e9"  # YAML 1.1 (rospy's _no_frame_timeout_s:=1e9): a string
    expected = (
        r"^parameter /tn/no_frame_timeout_s: expected a finite number in \[0.05, 5\] s, "
        r"got 1000000000.0"
    )
    with pytest.raises(ConfigError, match=expected):
        resolve()
    params["no_frame_timeout_s"] = 0.5
    params["camera_pitch_deg"] = "steep"
    with pytest.raises(ConfigError, match="parameter /tn/camera_pitch_deg: expected a number"):
        resolve()
    params.pop("camera_pitch_deg")
    params["use_tf"] = "false"  # a string is no bool: it would have been true
    with pytest.raises(ConfigError, match="parameter /tn/use_tf: expected true or false"):
        resolve()
    params.pop("use_tf")
    params["odom_timeout_s"] = [1]
    with pytest.raises(ConfigError, match=r"parameter /tn/odom_timeout_s: expected a number, got"):
        resolve()
    params["odom_timeout_s"] = 0.5
    params["watchdog"], params["navigation/speed_m_s"] = 0.3, 0.4
    unknown = "unknown parameters /tn/navigation/speed_m_s, /tn/watchdog; the node's parameters"
    with pytest.raises(ConfigError, match=unknown):
        resolve()
    params.pop("watchdog"), params.pop("navigation/speed_m_s")
    params["watchdog_s"] = 0.3  # the old name of no_frame_timeout_s
    renamed = r"unknown parameter /tn/watchdog_s \(watchdog_s is now no_frame_timeout_s\);"
    with pytest.raises(ConfigError, match=renamed):
        resolve()


def test_the_shutdown_wait_ends_only_when_the_zero_is_on_the_wire() -> None:
    """rospy's queued connection takes its queue, sends, then counts: the zero is out only
    once the count went up, the queue is empty and the writer waits for data again."""
    from collections import deque
    from types import SimpleNamespace

    from trailnav.ros.master import sent_counts, written

    def conn(cid: int, sent: int, queued: int = 0, idle: bool = True, done: bool = False):
        cond = SimpleNamespace(_waiters=deque([object()] if idle else []))
        return SimpleNamespace(
            id=cid, stat_num_msg=sent, done=done, _queue=[b"m"] * queued, _cond_data_available=cond
        )

    def pub(*conns):
        return SimpleNamespace(impl=SimpleNamespace(connections=list(conns)))

    before = sent_counts(pub(conn(1, 5), conn(2, 7), conn(3, 1, done=True)))
    assert before == {1: 5, 2: 7}  # closed connections are not waited for
    assert not written(pub(conn(1, 5), conn(2, 8)), before)  # 1 has not sent since
    assert not written(pub(conn(1, 6, queued=1), conn(2, 8)), before)  # the zero still queued
    assert not written(pub(conn(1, 6, idle=False), conn(2, 8)), before)  # the zero being sent
    assert written(pub(conn(1, 6), conn(2, 8), conn(4, 0)), before)  # 4 came later: not waited
    assert written(pub(conn(1, 5, done=True), conn(2, 8)), before)  # 1 closed meanwhile
    assert sent_counts(SimpleNamespace()) == {} and written(SimpleNamespace(), before)


def refused(env: dict[str, str], args: list[str]) -> tuple[int, str]:
    """Start a node that must refuse to start: its exit code and output (fails if it runs)."""
    proc = start_node(env, args)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        stop_node(proc)
        raise AssertionError("the node started and kept running") from None
    return proc.returncode, out.decode(errors="replace")


def test_a_bad_private_parameter_refuses_the_start_and_is_not_left_behind(
    ros_env, tiny_onnx_model
) -> None:
    """``_threads:=abc``: the start is refused naming it, and the next start (without it) is
    not refused by what the first one left on the parameter server."""
    name = "trailnav_badparam"
    args = ["--model", str(tiny_onnx_model), "--name", name]
    code, out = refused(ros_env, [*args, "_threads:=abc"])
    assert code == 1, out[-2000:]
    fatal = [ln for ln in out.splitlines() if "FATAL" in ln]
    assert f"parameter /{name}/threads: expected an integer, got 'abc'" in fatal[0], out
    assert "Traceback" not in out
    assert not rospy.has_param(f"/{name}/threads")
    proc = start_node(ros_env, args)
    try:
        wait_for(
            lambda: any(t == "/cmd_vel" and f"/{name}" in n for t, n in _publishers())
            or proc.poll() is not None,
            60.0, "the second start to register",
        )  # fmt: skip
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
    finally:
        stop_node(proc)
    assert proc.returncode == 0


def _publishers() -> list:
    import rosgraph

    return rosgraph.Master("/trailnav_test_probe").getSystemState()[0]


def test_an_unknown_private_parameter_is_refused_by_name(ros_env, tiny_onnx_model) -> None:
    """A typo (``~watchdog`` for ``~no_frame_timeout_s``) set outside the command line: refused by
    name, with how to clear it (the node does not delete what it did not set)."""
    name = "trailnav_unknown"
    rospy.set_param(f"/{name}/watchdog", 0.3)
    try:
        code, out = refused(ros_env, ["--model", str(tiny_onnx_model), "--name", name])
        assert code == 1, out[-2000:]
        assert f"unknown parameter /{name}/watchdog; the node's parameters are" in out
        assert f"rosparam delete /{name}/watchdog" in out
        assert rospy.get_param(f"/{name}/watchdog") == 0.3
    finally:
        rospy.delete_param(f"/{name}/watchdog")


@pytest.mark.parametrize("flag, topic", [("--image-topic", "bad topic"), ("--cmd-topic", "1cmd")])
def test_an_invalid_topic_name_refuses_the_start(ros_env, tiny_onnx_model, flag, topic) -> None:
    code, out = refused(
        ros_env, ["--model", str(tiny_onnx_model), "--name", "trailnav_topic", flag, topic]
    )
    assert code == 1 and "Traceback" not in out, out[-2000:]
    assert f"'{topic}' is not a legal ROS topic name" in out, out[-2000:]


def test_frames_stamped_ahead_of_the_clock_get_a_zero_twist_with_a_clock_fault(
    node, frames
) -> None:
    lis = Listener(node.ns)
    try:
        publish_until(
            node.pub,
            lambda: aged_msg(frames[5], -10.0),  # 10 s in the future
            lambda: any("clock fault" in s["reason"] for s in lis.status),
            "a clock-fault status",
        )
        with lis.lock:
            st = next(s for s in lis.status if "clock fault" in s["reason"])
        assert st["status"] == "fault" and (st["vx"], st["vy"], st["yaw_rate"]) == (0, 0, 0)
        assert "ahead of this computer's clock" in st["reason"] and "segment_ms" not in st
    finally:
        lis.close()


def test_a_failing_watchdog_zeroes_the_twist_and_exits_with_4(ros_env, tiny_onnx_model, frames):
    name = "trailnav_wdfail"
    proc = subprocess.Popen(
        [sys.executable, "-c", FAILING_WATCHDOG, "ros", "--model", str(tiny_onnx_model),
         "--name", name, "--image-topic", "/wdfail/image_raw"],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    pub = rospy.Publisher("/wdfail/image_raw", Image, queue_size=1)
    try:
        wait_for(lambda: pub.get_num_connections() > 0 or proc.poll() is not None, 60.0, "node")
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        lis = Listener(name)
        streamer = Streamer(pub, frames[0])  # frames keep coming: only the fault stops it
        try:
            out, _ = proc.communicate(timeout=60)
            wait_for(lambda: any("watchdog failed" in s["reason"] for s in lis.status), 5, "it")
            with lis.lock:
                final, twist = lis.status[-1], lis.twists[-1][1]
        finally:
            streamer.close()
            lis.close()
    finally:
        stop_node(proc)
    text = out.decode(errors="replace")
    assert proc.returncode == 4, text[-2000:]
    assert "the watchdog failed: ZeroDivisionError" in text and "zero velocity published" in text
    assert final["status"] == "fault" and "the watchdog failed" in final["reason"]
    assert (twist.linear.x, twist.linear.y, twist.angular.z) == (0.0, 0.0, 0.0)


def test_a_view_that_is_not_a_trail_never_tracks_on_cmd_vel_and_stops(ros_env) -> None:
    """The bundled model on a smooth colour gradient streamed at 10 Hz with sensor noise: the
    node never sends TRACKING nor more than half the speed, and stops after the scene check's
    time (scene.stop_after_s, 1.5 s)."""
    from helpers.scenes import gradient
    from trailnav.config import NavigationConfig

    cfg = NavigationConfig()
    name = "trailnav_scene"
    proc = start_node(ros_env, ["--name", name, "--image-topic", "/scene/image_raw"])
    pub = rospy.Publisher("/scene/image_raw", Image, queue_size=1)
    try:
        wait_for(lambda: pub.get_num_connections() > 0 or proc.poll() is not None, 60.0, "node")
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        lis = Listener(name)
        streamer = Streamer(pub, gradient(320, 240), noise=1.0)
        try:

            def stopped_for_long() -> bool:
                with lis.lock:
                    return sum(s["status"] == "stopped" for s in lis.status) >= 5

            wait_for(stopped_for_long, 30.0, "the node to stop")
        finally:
            streamer.close()
        with lis.lock:
            done = [dict(s) for s in lis.status if "segment_ms" in s]
            twists = [tw for _, tw in lis.twists]
        lis.close()
    finally:
        stop_node(proc)
    assert done and twists
    assert all(s["status"] != "tracking" for s in done), done
    assert max(tw.linear.x for tw in twists) <= 0.5 * cfg.controller.speed_m_s + 1e-9
    stops = [s for s in done if s["status"] == "stopped"]
    assert stops and "not a trail scene for" in stops[0]["reason"], done[-3:]
    assert "no texture" in stops[0]["reason"]
    assert stops[0]["stamp"] - done[0]["stamp"] >= cfg.scene.stop_after_s - 1e-6


def test_the_branch_parameter_and_topic_pick_the_branch_at_a_fork(ros_env, tmp_path) -> None:
    """A Y-fork streamed at 10 Hz: ``_branch:=left`` takes the left branch; ``right`` published
    on ~branch during the walk takes the right one from then on; text that is no intent is
    logged and the node goes on with the intent in force."""
    from helpers.forks import fork_image
    from helpers.onnxtools import conv_model

    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(240, 320))
    name = "trailnav_fork"
    args = ["--name", name, "--model", str(model), "--image-topic", "/fork/image_raw"]
    proc = start_node(ros_env, [*args, "_branch:=left"])
    pub = rospy.Publisher("/fork/image_raw", Image, queue_size=1)
    branch = rospy.Publisher(f"/{name}/branch", String, queue_size=1, latch=True)
    try:
        wait_for(lambda: pub.get_num_connections() > 0 or proc.poll() is not None, 60.0, "node")
        assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
        lis = Listener(name)
        streamer = Streamer(pub, fork_image(320, 240), noise=1.0)  # a live camera

        def taken(side: str, asked: str) -> Callable[[], bool]:
            def cond() -> bool:
                with lis.lock:
                    fork = lis.status[-1].get("fork", {}) if lis.status else {}
                return fork.get("taken") == side and fork.get("asked") == asked

            return cond

        try:
            wait_for(taken("left", "left"), 30.0, "the left branch taken")
            wait_for(lambda: branch.get_num_connections() > 0, 10.0, "the ~branch subscriber")
            branch.publish(String(data="right"))
            wait_for(taken("right", "right"), 30.0, "the right branch taken")
            with lis.lock:
                n = len(lis.status)
            branch.publish(String(data="lft"))
            wait_for(lambda: len(lis.status) > n + 10, 30.0, "frames after a bad intent")
            assert taken("right", "right")()
            assert proc.poll() is None
        finally:
            streamer.close()
        with lis.lock:
            last = dict(lis.status[-1])
        lis.close()
    finally:
        stop_node(proc)
    out = proc.stdout.read().decode() if proc.stdout else ""
    assert "fork: 2 branches, took right (asked right)" in last["reason"]
    assert f"/{name}/branch: 'lft' in 'lft' is not a branch" in out, out[-2000:]
