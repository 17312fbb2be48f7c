"""The node logic both ROS nodes share (``NodeCore``), driven without ROS: a transport that
records what the node would publish and log."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
from tests.helpers.onnxtools import conv_model
from tests.helpers.scenes import scene

from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.ros.core import NodeCore
from trailnav.segmentation.backends import load_segmenter


class Recorder:
    def __init__(self) -> None:
        self.logs: list[tuple[str, str]] = []
        self.status: list[dict] = []
        self.new = threading.Condition()

    def now(self) -> float:
        return time.time()

    def ok(self) -> bool:
        return True

    def log(self, level: str, message: str) -> None:
        self.logs.append((level, message))

    def publish(self, cmd, status, detail) -> None:  # type: ignore[no-untyped-def]
        with self.new:
            self.status.append(status)
            self.new.notify_all()


def make_core(tmp_path, **kw):  # type: ignore[no-untyped-def]
    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(60, 80))
    rec = Recorder()
    pipe = NavigationPipeline(load_segmenter(str(model), "cpu"))
    c = NodeCore(
        pipe, rec, image_topic="/cam/image_raw", compressed=False, no_frame_timeout_s=5.0,
        max_frame_age_s=5.0, **kw,
    )  # fmt: skip
    return c, rec


@pytest.fixture
def core(tmp_path):  # type: ignore[no-untyped-def]
    c, rec = make_core(tmp_path, camera_info_topic="/cam/camera_info")
    yield c, rec
    c.stopping = True


def send(core: NodeCore, rec: Recorder, w: int = 160, h: int = 120, ahead_s: float = 0.0) -> dict:
    img = scene("left", w, h)
    msg = SimpleNamespace(encoding="rgb8", height=h, width=w, step=3 * w, data=img.tobytes())
    n = len(rec.status)
    core.offer(msg, time.time() + ahead_s)
    with rec.new:
        assert rec.new.wait_for(lambda: len(rec.status) > n, timeout=10), "no status"
        return rec.status[-1]


def test_an_uncalibrated_camera_info_is_refused_and_the_configured_camera_kept(core) -> None:
    c, rec = core
    first = send(c, rec)
    assert first["camera"] == "config"
    assert any("no CameraInfo on /cam/camera_info yet" in m for _, m in rec.logs)
    c.camera_info(160, 120, [0.0] * 9)  # what an uncalibrated driver publishes
    again = send(c, rec)
    assert again["camera"] == "config" and again["status"] != "fault"
    assert any(lvl == "warn" and "not calibrated" in m for lvl, m in rec.logs)


def test_a_frame_that_does_not_fit_the_camera_info_gets_a_zero_with_both_sizes(core) -> None:
    c, rec = core
    c.camera_info(320, 240, [250.0, 0, 159.5, 0, 250.0, 119.5, 0, 0, 1], "cam_optical")
    st = send(c, rec, 160, 120)
    assert st["status"] == "fault" and st["vx"] == 0.0 and st["yaw_rate"] == 0.0
    assert "image 160x120, but /cam/camera_info says 320x240" in st["reason"]
    ok = send(c, rec, 320, 240)
    assert ok["camera"] == "camera_info" and ok["status"] != "fault"
    # a processed frame's status says how long the node held it (a fault's has no pipeline)
    assert 0.0 < ok["segment_ms"] < ok["node_ms"] and "node_ms" not in st


K_160 = [200.0, 0.0, 79.5, 0.0, 200.0, 59.5, 0.0, 0.0, 1.0]


@pytest.mark.parametrize(
    "size, k, expected",
    [
        ((160, 120), [1e-9, 0, 79.5, 0, 1e-9, 59.5, 0, 0, 1], "fx: 1e-09 px"),  # 180 deg
        ((160, 120), [1e12, 0, 79.5, 0, 1e12, 59.5, 0, 0, 1], "fx: 1e+12 px"),  # 0 deg
        ((160, 120), [200.0, 0, -1e6, 0, 200.0, 59.5, 0, 0, 1], "cx: -1e+06 px"),
        ((160, 120), [200.0, 0, 79.5, 0, 900.0, 59.5, 0, 0, 1], "fy: 900 px"),
        ((0, 0), K_160, "width: 0 px"),
    ],
)
def test_an_implausible_camera_info_is_refused_once_naming_the_value(core, size, k, expected):
    """A calibration that is no real camera's is refused before anything is taken from it:
    one warning naming the value and the plausible range, no "camera from" line, the status
    says so and the frames are measured with the configured camera."""
    c, rec = core
    for _ in range(3):  # a driver publishes its CameraInfo beside every frame
        c.camera_info(*size, k, "cam_optical")
    st = send(c, rec)
    warnings = [m for lvl, m in rec.logs if lvl == "warn" and "refused" in m]
    assert len(warnings) == 1 and expected in warnings[0] and "plausible" in warnings[0]
    assert "measuring with the configured camera" in warnings[0]
    assert not any("camera from" in m for _, m in rec.logs), rec.logs
    assert st["camera"] == "config" and expected in st["camera_info_refused"]
    assert st["status"] != "fault" and st["vx"] > 0.0  # the configured camera still measures


def test_a_non_finite_focal_length_is_refused_before_it_is_logged_as_taken(core) -> None:
    c, rec = core
    c.camera_info(160, 120, [float("inf"), 0, 79.5, 0, 200.0, 59.5, 0, 0, 1])
    st = send(c, rec)
    assert [m for _, m in rec.logs if "CameraInfo" in m or "camera from" in m] == [
        "trailnav: /cam/camera_info: CameraInfo 160x120 refused: fx: inf; expected a finite "
        "number of pixels; measuring with the configured camera"
    ]
    assert st["camera"] == "config" and "fx: inf" in st["camera_info_refused"]


def test_a_good_camera_info_after_a_refused_one_is_taken(core) -> None:
    c, rec = core
    c.camera_info(160, 120, [1e-9, 0, 79.5, 0, 1e-9, 59.5, 0, 0, 1])
    c.camera_info(160, 120, K_160)
    st = send(c, rec)
    assert st["camera"] == "camera_info" and "camera_info_refused" not in st
    assert any("camera from /cam/camera_info: 160x120, fx 200.0" in m for _, m in rec.logs)


def test_frames_stamped_ahead_of_the_clock_are_a_clock_fault_not_fresh(core) -> None:
    c, rec = core
    first = send(c, rec)
    assert "segment_ms" in first and first["status"] != "fault"  # a frame like any other
    for _ in range(3):
        st = send(c, rec, ahead_s=10.0)
        assert st["status"] == "fault" and (st["vx"], st["vy"], st["yaw_rate"]) == (0, 0, 0)
        assert "clock fault" in st["reason"], st["reason"]
        ahead = float(st["reason"].split("stamped ")[1].split(" s ahead")[0])
        assert 9.0 < ahead <= 10.0, st["reason"]
        assert "max_clock_skew_s 0.1 s" in st["reason"] and "segment_ms" not in st
    assert sum("clock fault" in m for lvl, m in rec.logs if lvl == "warn") == 1
    # within the skew allowed (a camera a few ms ahead): a frame like any other
    back = send(c, rec, ahead_s=0.05)
    assert "segment_ms" in back and back["status"] != "fault"
    assert any("in step with this clock again" in m for _, m in rec.logs)


class BrokenWatchdog:
    """A watchdog whose look raises, as one whose period divides by zero did."""

    def expired(self, now_s: float) -> bool:
        raise ZeroDivisionError("float division by zero")

    def kick(self, now_s: float) -> None:
        pass


def test_a_watchdog_that_raises_hands_the_node_its_stop(core) -> None:
    c, rec = core
    stopped: list[str] = []
    c.on_fail = stopped.append  # the node: final zero, then exit with EXIT_FAULT
    c.driver.watchdog = BrokenWatchdog()  # type: ignore[assignment]
    c.watchdog()  # the transport's timer: must not raise (a timer thread would die)
    assert stopped == ["the watchdog failed: ZeroDivisionError('float division by zero')"]
    assert any(lvl == "fatal" and "watchdog failed" in m for lvl, m in rec.logs)
    c.watchdog()
    assert len(stopped) == 1  # once


def test_a_watchdog_that_raises_without_a_node_sends_the_zero_itself(core) -> None:
    c, rec = core
    c.driver.watchdog = BrokenWatchdog()  # type: ignore[assignment]
    c.watchdog()
    last = rec.status[-1]
    assert last["status"] == "fault" and last["vx"] == 0.0 and "watchdog failed" in last["reason"]
    assert c.stopping  # nothing is published after the zero


def test_a_watchdog_that_stops_looking_is_noticed(core) -> None:
    c, _rec = core
    assert c.watchdog_stalled() is None
    later = c.last_look + c.no_frame_timeout_s + 2.5
    assert "has not looked for" in (c.watchdog_stalled(later) or "")


def test_odometry_that_stops_gives_the_motion_back_to_the_last_command(tmp_path) -> None:
    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(60, 80))
    rec = Recorder()
    pipe = NavigationPipeline(load_segmenter(str(model), "cpu"))
    c = NodeCore(
        pipe, rec, image_topic="/cam/image_raw", compressed=False, no_frame_timeout_s=5.0,
        max_frame_age_s=5.0, odom_topic="/odom", odom_timeout_s=0.2,
    )  # fmt: skip
    try:
        assert send(c, rec)["motion"] == "command"
        assert any("no odometry yet on /odom" in m for _, m in rec.logs)
        c.odometry(0.2, 0.0, 0.5)
        assert send(c, rec)["motion"] == "odometry"
        c.odometry(float("nan"), 0.0, 0.0)  # refused: the last good twist stands
        assert send(c, rec)["motion"] == "odometry"
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline:  # the odometry ages past its 0.2 s timeout
            time.sleep(0.02)
        assert send(c, rec)["motion"] == "command"
        assert any("odometry 0." in m and "s old on /odom" in m for _, m in rec.logs)
    finally:
        c.stopping = True


class HeldRecorder(Recorder):
    """A transport whose first publish waits until the test releases it (the worker is busy)."""

    def __init__(self) -> None:
        super().__init__()
        self.entered = threading.Event()
        self.release = threading.Event()

    def publish(self, cmd, status, detail) -> None:  # type: ignore[no-untyped-def]
        self.entered.set()
        assert self.release.wait(timeout=30), "the test never released the worker"
        super().publish(cmd, status, detail)


def held_core(tmp_path, rec: HeldRecorder) -> tuple[NodeCore, SimpleNamespace]:  # type: ignore[no-untyped-def]
    """A node core over ``rec``, and a frame message for it."""
    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(60, 80))
    pipe = NavigationPipeline(load_segmenter(str(model), "cpu"))
    c = NodeCore(
        pipe, rec, image_topic="/cam/image_raw", compressed=False, no_frame_timeout_s=5.0,
        max_frame_age_s=5.0,
    )  # fmt: skip
    img = scene("left", 160, 120)
    msg = SimpleNamespace(encoding="rgb8", height=120, width=160, step=480, data=img.tobytes())
    return c, msg


def test_frames_that_arrive_while_the_worker_is_busy_are_counted_as_replaced(tmp_path) -> None:
    rec = HeldRecorder()
    c, msg = held_core(tmp_path, rec)
    try:
        c.offer(msg, time.time())
        assert rec.entered.wait(timeout=10), "the worker never published the first frame"
        for _ in range(3):  # the worker is still publishing frame 1: these share the slot
            c.offer(msg, time.time())
        rec.release.set()
        with rec.new:
            assert rec.new.wait_for(lambda: len(rec.status) >= 2, timeout=10), rec.status
        last = rec.status[-1]
        # 4 received: 2 answered (the first and the newest), 2 replaced, none lost unseen
        assert (last["received"], last["processed"], last["replaced"]) == (4, 2, 2)
        assert "lost" not in last  # this transport cannot tell what it lost
        c.lost = 3  # a transport that can (rclpy's message-lost event) says so
        c.offer(msg, time.time())
        with rec.new:
            assert rec.new.wait_for(lambda: len(rec.status) >= 3, timeout=10), rec.status
        assert rec.status[-1]["lost"] == 3 and rec.status[-1]["received"] == 5
    finally:
        c.stopping = True
        rec.release.set()


class OverlapRecorder(HeldRecorder):
    """A held transport that also records a publish entered while another is in progress."""

    def __init__(self) -> None:
        super().__init__()
        self.busy = False
        self.overlapped = threading.Event()

    def publish(self, cmd, status, detail) -> None:  # type: ignore[no-untyped-def]
        if self.busy:
            self.overlapped.set()
        self.busy = True
        try:
            super().publish(cmd, status, detail)
        finally:
            self.busy = False


def test_the_final_zero_waits_for_a_command_being_published_and_goes_out_last(tmp_path) -> None:
    """Shutdown while the worker publishes a frame's command: the zero follows it, never
    precedes it (a frame's command after the zero would leave the robot walking)."""
    rec = OverlapRecorder()
    c, msg = held_core(tmp_path, rec)
    try:
        c.offer(msg, time.time())
        assert rec.entered.wait(timeout=10), "the worker never published the frame"
        stopper = threading.Thread(target=c.final_zero, args=("shutdown (SIGINT)",))
        stopper.start()
        # the zero must not enter the transport while the frame's command is going out
        assert not rec.overlapped.wait(timeout=0.5)
        rec.release.set()
        stopper.join(timeout=10)
        assert not stopper.is_alive() and not rec.overlapped.is_set()
        reasons = [s["reason"] for s in rec.status]
        assert len(reasons) == 2 and reasons[1] == "shutdown (SIGINT)" != reasons[0]
        assert rec.status[1]["vx"] == 0.0 and rec.status[1]["status"] == "stopped"
    finally:
        c.stopping = True
        rec.release.set()


def test_the_nodes_pipeline_takes_the_segmentation_time_limit_not_the_timeout(tmp_path) -> None:
    from trailnav.ros.config import NodeConfig
    from trailnav.ros.core import node_pipeline

    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(60, 80))
    cfg = NodeConfig(model=str(model), no_frame_timeout_s=2.0, segment_time_limit_s=0.3)
    pipe, _ = node_pipeline(cfg)
    assert pipe.segment_time_limit_s == 0.3


def test_an_intent_on_the_branch_topic_applies_from_the_next_frame_and_a_bad_one_is_logged(
    tmp_path,
) -> None:
    c, rec = make_core(tmp_path, branch_topic="/trailnav/branch")
    pipe = c.pipeline
    try:
        send(c, rec)
        c.branch_message(SimpleNamespace(data="route:left,right"))
        assert pipe.planner.forks.intent.text == ""  # not between two frames' steps
        send(c, rec)
        assert pipe.planner.forks.intent.route == ("left", "right")
        c.branch_message(SimpleNamespace(data="lft"))
        send(c, rec)
        warned = [m for lvl, m in rec.logs if lvl == "warn" and "/trailnav/branch" in m]
        assert len(warned) == 1 and "'lft'" in warned[0] and "'route:left,right'" in warned[0]
        assert pipe.planner.forks.intent.text == "route:left,right"
    finally:
        c.stopping = True
