"""Integration tests of ``trailnav ros2`` over real DDS (Fast DDS from the ROS 2 Jazzy wheels).

The node and a camera / listener probe (``tests/helpers/ros2_probe.py``) run as separate
processes with the ROS 2 environment's Python (``.venv-ros2``, made by ``make test``; ROS 2's
message packages share their Python names with ROS 1's, so they live apart from this one), on
their own ``ROS_DOMAIN_ID`` with discovery limited to localhost. The model is a 1x1 convolution
that reads colours as classes, so a frame's trail direction is known.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from tests.helpers.failing_watchdog import FAILING_WATCHDOG
from tests.helpers.onnxtools import conv_model
from tests.helpers.scenes import replay_offsets, scene

from trailnav.ros.config import DDS_PROFILE

REPO = Path(__file__).resolve().parents[2]
PROBE = REPO / "tests" / "helpers" / "ros2_probe.py"


def _ros2_python() -> str:
    path = os.environ.get("TRAILNAV_ROS2_PYTHON", str(REPO / ".venv-ros2" / "bin" / "python"))
    if not Path(path).is_file():
        pytest.skip(
            f"no ROS 2 environment at {path} (make test creates .venv-ros2 from the wheels)"
        )
    check = subprocess.run([path, "-c", "import rclpy, trailnav"], capture_output=True, timeout=60)
    if check.returncode != 0:
        pytest.skip(f"{path} cannot import rclpy and trailnav: {check.stderr.decode()[-300:]}")
    return path


@pytest.fixture(scope="module")
def ros2() -> dict[str, str]:
    py = _ros2_python()
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("ROS_", "RMW_", "AMENT_", "FASTDDS_", "FASTRTPS_"))
    }
    env.update(
        ROS_DOMAIN_ID=str(random.Random(os.getpid()).randrange(20, 200)),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        PYTHONUNBUFFERED="1",
        TRAILNAV_ROS2_PYTHON=py,
        # this checkout's trailnav, whichever one the ROS 2 environment has installed
        PYTHONPATH=str(REPO / "src"),
        # The camera (the probe) uses the Fast DDS profile trailnav ships and the node uses
        # by itself, as the README tells a robot's camera driver to (Fast DDS 2 reads the
        # FASTRTPS_ name, Fast DDS 3 the FASTDDS_ one).
        FASTRTPS_DEFAULT_PROFILES_FILE=str(DDS_PROFILE),
        FASTDDS_DEFAULT_PROFILES_FILE=str(DDS_PROFILE),
    )
    return env


@pytest.fixture(scope="module")
def colour_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return conv_model(
        tmp_path_factory.mktemp("ros2") / "colours.onnx", 10 * np.eye(3), input_size=(60, 80)
    )


def start_node(env: dict[str, str], model: Path, name: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [
            env["TRAILNAV_ROS2_PYTHON"],
            "-m",
            "trailnav",
            "ros2",
            "--model",
            str(model),
            "--name",
            name,
            "--image-topic",
            f"/{name}/image",
            "--cmd-topic",
            f"/{name}/cmd_vel",
            *extra,
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def stop_node(proc: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[int, str]:
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
    return proc.returncode, out.decode(errors="replace") if out else ""


def probe(env: dict[str, str], name: str, phases: list[dict], linger_s: float = 0.3) -> dict:
    plan = {
        "image_topic": f"/{name}/image",
        "cmd_topic": f"/{name}/cmd_vel",
        "status_topic": f"/{name}/status",
        "branch_topic": f"/{name}/branch",
        "phases": phases,
        "linger_s": linger_s,
    }
    res = subprocess.run(
        [env["TRAILNAV_ROS2_PYTHON"], str(PROBE), json.dumps(plan)],
        env=env,
        capture_output=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr.decode()[-2000:]
    record = json.loads(res.stdout.decode().strip().splitlines()[-1])
    assert record["connected"], "the probe never discovered the node's image subscription"
    return record


@pytest.fixture(scope="module")
def node(ros2: dict[str, str], colour_model: Path) -> Iterator[str]:
    name = "trailnav_r2"
    proc = start_node(
        ros2, colour_model, name, "--ros-args", "-p", "no_frame_timeout_s:=0.5", "-p", "threads:=1"
    )
    try:
        yield name
    finally:
        code, out = stop_node(proc)
        assert code == 0, out[-2000:]
        assert "colours.onnx on CPUExecutionProvider, 1 thread" in out, out[-2000:]


def processed(record: dict) -> list[dict]:
    return [s for _, s in record["status"] if "segment_ms" in s]


def test_frames_in_commands_out_with_the_trail_s_sign(ros2, node) -> None:
    turns = {}
    for side in ("left", "right"):
        rec = probe(
            ros2, node, [{"scene": side, "seconds": 20, "hz": 10, "until_processed": 12,
                          "width": 320, "height": 240}],
        )  # fmt: skip
        done = processed(rec)
        assert len(done) >= 12, rec["status"][-3:]
        assert rec["twists"], "no command on the Twist topic"
        last = done[-4:]
        assert all(s["status"] in ("tracking", "degraded") for s in last), last
        turns[side] = np.mean([s["yaw_rate"] for s in last])
    # REP 103: left is positive
    assert turns["left"] > 0.05 and turns["right"] < -0.05, turns


def test_a_bad_frame_gives_a_zero_command_with_the_reason(ros2, node) -> None:
    rec = probe(
        ros2, node,
        [{"scene": "bad", "seconds": 10, "hz": 5, "until_processed": 0},
         {"scene": "left", "seconds": 10, "hz": 10, "until_processed": 2, "width": 320,
          "height": 240}],
    )  # fmt: skip
    faults = [s for _, s in rec["status"] if s["status"] == "fault"]
    assert faults and "yuv422" in faults[0]["reason"], rec["status"][:3]
    assert faults[0]["vx"] == 0.0 and faults[0]["yaw_rate"] == 0.0
    assert processed(rec), "the node did not go on after the bad frame"


def test_a_camera_dropout_gives_a_zero_within_the_watchdog(ros2, node) -> None:
    rec = probe(
        ros2, node,
        [{"scene": "left", "seconds": 10, "hz": 10, "until_processed": 5, "width": 320,
          "height": 240},
         {"scene": "none", "seconds": 1.5}],
    )  # fmt: skip
    silence_from = rec["phases"][1][1]
    zeros = [
        (t, s) for t, s in rec["status"]
        if t > silence_from and s["status"] == "stopped" and "no frame" in s["reason"]
    ]  # fmt: skip
    assert zeros, rec["status"][-3:]
    last_sent = max(t for t, _ in rec["sent"])
    # watchdog 0.5 s, checked at 20 Hz; the margin is for a loaded machine
    assert zeros[0][0] - last_sent < 0.5 + 0.4
    twist_after = [tw for tw in rec["twists"] if tw[0] > zeros[0][0]]
    assert twist_after and twist_after[-1][1:] == [0.0, 0.0, 0.0]


def test_a_30_hz_flood_keeps_latency_bounded_and_accounts_for_every_frame(ros2, node) -> None:
    rec = probe(
        ros2, node,
        [{"scene": "none", "seconds": 1.0},  # the idle node's watchdog: its counters before
         {"scene": "right", "seconds": 4, "hz": 30, "width": 640, "height": 480}], linger_s=1.0,
    )  # fmt: skip
    done = processed(rec)
    sent = len(rec["sent"])
    assert sent >= 90 and done, (sent, len(done))
    # nothing queues: the last answer follows the last frame
    last_sent = max(t for t, _ in rec["sent"])
    answered = [t for t, s in rec["status"] if "segment_ms" in s]
    assert max(answered) - last_sent < 0.5
    assert len(done) <= sent  # no frame is answered twice
    # every 0.9 MB frame reaches the node or is reported lost by the middleware, and each one
    # that reaches it is answered, replaced by a newer one or dropped as stale
    flood_from = rec["phases"][1][1]
    before = [s for t, s in rec["status"] if t < flood_from][-1]
    after = rec["status"][-1][1]  # the watchdog's, after the last frame
    delta = {k: after[k] - before[k] for k in ("received", "lost", "processed", "replaced")}
    delta["dropped_old"] = after["dropped_old"] - before["dropped_old"]
    assert delta["received"] + delta["lost"] == sent, (delta, sent)
    assert delta["processed"] + delta["replaced"] + delta["dropped_old"] == delta["received"]
    assert delta["processed"] == len(done), (delta, len(done))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stopped_node_sends_a_zero_last(ros2, colour_model, sig) -> None:
    name = f"trailnav_stop_{sig.name.lower()}"
    proc = start_node(ros2, colour_model, name)
    listen = subprocess.Popen(
        [ros2["TRAILNAV_ROS2_PYTHON"], str(PROBE), json.dumps({
            "image_topic": f"/{name}/image", "cmd_topic": f"/{name}/cmd_vel",
            "status_topic": f"/{name}/status", "linger_s": 6.0,
            "phases": [{"scene": "left", "seconds": 20, "hz": 10, "until_processed": 3,
                        "width": 320, "height": 240}]})],
        env=ros2, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        # the probe says when its frames have been answered; it then listens for a while
        line = listen.stderr.readline().decode() if listen.stderr else ""
        assert line.startswith("phase done"), line
        code, out = stop_node(proc, sig)
        out_probe, _ = listen.communicate(timeout=60)
    finally:
        if listen.poll() is None:
            listen.kill()
        if proc.poll() is None:
            stop_node(proc, signal.SIGKILL)
    assert code == 0, out[-2000:]
    rec = json.loads(out_probe.decode().strip().splitlines()[-1])
    assert processed(rec), rec["status"][-3:]
    assert rec["twists"][-1][1:] == [0.0, 0.0, 0.0]
    assert rec["status"][-1][1]["reason"] == f"shutdown ({sig.name})"


def test_camera_info_and_odometry_drive_the_offset_and_the_filter(ros2, colour_model) -> None:
    """Frames without a CameraInfo, then with one whose focal length is not the configured
    camera's, then with odometry, then with a CameraInfo of another size: the node measures
    with the configured camera, then with the CameraInfo's (its metric offset moves), its
    filter moves with the odometry, and a frame that does not fit the CameraInfo is refused."""
    name = "trailnav_info"
    odom = {"topic": f"/{name}/odom", "vx": 0.2, "vy": 0.0, "wz": 1.0}
    k = [200.0, 0.0, 79.5, 0.0, 200.0, 59.5, 0.0, 0.0, 1.0]
    info = {"topic": f"/{name}/camera_info", "k": k}  # the default topic beside /NAME/image
    proc = start_node(ros2, colour_model, name, "--odom-topic", odom["topic"])
    try:
        phase = {"scene": "left", "seconds": 20, "hz": 10, "width": 160, "height": 120}
        rec = probe(
            ros2, name,
            [{**phase, "until_processed": 8},
             {**phase, "until_processed": 8, "camera_info": info},
             {**phase, "until_processed": 8, "camera_info": info, "odom": odom},
             {**phase, "seconds": 1.0, "camera_info": {**info, "width": 320, "height": 240}}],
        )  # fmt: skip
    finally:
        code, out = stop_node(proc)
    assert code == 0, out[-2000:]
    assert "no CameraInfo on /trailnav_info/camera_info yet" in out
    assert "camera from /trailnav_info/camera_info" in out and "fx 200.0" in out
    done = processed(rec)
    cams = [s["camera"] for s in done]
    assert cams[0] == "config" and "camera_info" in cams, cams
    assert [s["motion"] for s in done if s["camera"] == "config"] == ["command"] * cams.count(
        "config"
    )
    moving = [s for s in done if s["motion"] == "odometry"]
    assert moving, [s["motion"] for s in done]
    for s in done:
        s["odom"] = (odom["vx"], odom["vy"], odom["wz"])
    img = scene("left", 160, 120)
    expected = replay_offsets(colour_model, done, img, k)
    got = [s["offset_m"] for s in done]
    np.testing.assert_allclose(got, expected, atol=2e-4)
    # What the CameraInfo and the odometry changed: without either, the same frames give others.
    uncalibrated = [{**s, "camera": "config"} for s in done]
    assert (
        np.max(np.abs(np.subtract(replay_offsets(colour_model, uncalibrated, img, k), got))) > 0.05
    )
    still = [{**s, "motion": "command"} for s in done]
    assert np.max(np.abs(np.subtract(replay_offsets(colour_model, still, img, k), got))) > 0.01
    refused = [s for _, s in rec["status"] if "camera_info says 320x240" in s["reason"]]
    assert refused and refused[0]["status"] == "fault" and refused[0]["vx"] == 0.0


def refused_start(env: dict[str, str], model: Path, name: str, *extra: str) -> tuple[int, str]:
    """Start a node that must refuse to start; its exit code and output (fails if it runs)."""
    proc = start_node(env, model, name, *extra)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        code, out_text = stop_node(proc)
        raise AssertionError(f"it started (exit {code} when stopped): {out_text[-1500:]}") from None
    return proc.returncode, out.decode(errors="replace")


@pytest.mark.parametrize(
    "params, line",
    [
        (["no_frame_timeout_s:=1.0e9"], "parameter no_frame_timeout_s: expected a finite "
                                         "number in [0.05, 5] s, got 1000000000.0"),
        (["no_frame_timeout_s:=abc"], "parameter no_frame_timeout_s: expected a number, got "
                                       "'abc' (str)"),
        (["threads:=1.5"], "parameter threads: expected an integer, got 1.5 (float)"),
        (["speed_m_s:=50.0"], "parameter speed_m_s: expected a finite number in (0, 2] m/s, got "
                              "50.0"),
        (["watchdog_rate_hz:=1.0e300"], "parameter watchdog_rate_hz: expected a finite number "
                                        "in [1, 100] Hz, got 1e+300"),
        (["watchdog:=0.3", "foo:=1"], "unknown parameters foo, watchdog for node /trailnav_bad; "
                                      "its parameters are image_topic"),
        (["watchdog_s:=0.3"], "unknown parameter watchdog_s (watchdog_s is now "
                              "no_frame_timeout_s) for node /trailnav_bad"),
    ],
    ids=["range", "type", "int", "speed", "rate", "unknown", "renamed"],
)  # fmt: skip
def test_a_bad_parameter_refuses_the_start_with_one_line_naming_it(
    ros2, colour_model, params, line
) -> None:
    args = [a for p in params for a in ("-p", p)]
    code, out = refused_start(ros2, colour_model, "trailnav_bad", "--ros-args", *args)
    assert code == 1, out[-2000:]
    assert "Traceback" not in out, out[-2000:]
    assert line in out, out[-2000:]
    fatal = [ln for ln in out.splitlines() if "FATAL" in ln]
    assert len(fatal) == 1 and line in fatal[0], out[-2000:]


def test_an_invalid_topic_name_refuses_the_start(ros2, colour_model) -> None:
    code, out = refused_start(
        ros2, colour_model, "trailnav_topic", "--odom-topic", "odom?", "--ros-args", "-p",
        "threads:=1",
    )  # fmt: skip
    assert code == 1 and "Traceback" not in out, out[-2000:]
    assert "odom_topic: 'odom?' is not a legal ROS 2 topic name" in out, out[-2000:]


def test_the_parameters_publish_their_fields_ranges_and_are_read_only(ros2, node) -> None:
    from trailnav.config.params import field_info
    from trailnav.ros.config import NODE_PARAMETERS, Node2Config

    res = subprocess.run(
        [ros2["TRAILNAV_ROS2_PYTHON"], str(REPO / "tests" / "helpers" / "ros2_params.py"), node],
        env=ros2, capture_output=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr.decode()[-2000:]
    got = json.loads(res.stdout.decode().strip().splitlines()[-1])
    params = got["parameters"]
    assert set(NODE_PARAMETERS) <= set(params)
    ranged = 0
    for key, p in NODE_PARAMETERS.items():  # every parameter as `ros2 param describe` shows it
        info = field_info(Node2Config, p.path) if p.path else None
        if info is not None and info.is_number:
            ranged += 1
            want = info.param.closed_range(integer=info.kind is int)
            assert params[key]["range"] == pytest.approx(list(want)), key
            assert params[key]["description"].startswith(info.param.help), key
        else:
            assert params[key]["range"] is None, key
    assert ranged >= 10
    assert params["threads"]["range"] == [0, 256]
    assert params["speed_m_s"]["range"][1] == 2.0 and 0 < params["speed_m_s"]["range"][0] < 1e-300
    assert all(params[k]["read_only"] for k in NODE_PARAMETERS)
    # the values in force: -p no_frame_timeout_s:=0.5 -p threads:=1, the rest from the defaults
    assert params["no_frame_timeout_s"]["value"] == 0.5 and params["threads"]["value"] == 1
    assert params["max_clock_skew_s"]["value"] == 0.1
    # a parameter read at the start cannot be changed while the node runs, and says so
    assert not got["set_no_frame_timeout_s"]["successful"]
    assert "read-only" in got["set_no_frame_timeout_s"]["reason"]


def test_a_failing_watchdog_zeroes_the_command_and_exits_with_4(ros2, colour_model) -> None:
    name = "trailnav_wdfail"
    proc = subprocess.Popen(
        [ros2["TRAILNAV_ROS2_PYTHON"], "-c", FAILING_WATCHDOG, "ros2", "--model",
         str(colour_model), "--name", name, "--image-topic", f"/{name}/image", "--cmd-topic",
         f"/{name}/cmd_vel"],
        env=ros2, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        rec = probe(
            ros2, name,
            [{"scene": "left", "seconds": 20, "hz": 10, "until_processed": 3, "width": 160,
              "height": 120},
             {"scene": "left", "seconds": 3, "hz": 10, "width": 160, "height": 120}],
            linger_s=1.0,
        )  # fmt: skip
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            stop_node(proc, signal.SIGKILL)
    text = out.decode(errors="replace")
    assert proc.returncode == 4, text[-2000:]
    assert "the watchdog failed: ZeroDivisionError" in text and "shutting down" in text
    assert processed(rec), rec["status"][-3:]
    last = rec["status"][-1][1]
    assert last["status"] == "fault" and "the watchdog failed" in last["reason"]
    assert rec["twists"][-1][1:] == [0.0, 0.0, 0.0]


def test_implausible_camera_info_and_frames_from_the_future_give_no_motion(
    ros2, colour_model
) -> None:
    """A CameraInfo with a focal length of 1e-9 px (a 180 deg view) is refused once, naming
    the value, and the configured camera measures; frames stamped 10 s ahead of the node's
    clock are a clock fault with a zero command, not fresh frames."""
    name = "trailnav_faults"
    bad = {"topic": f"/{name}/camera_info", "k": [1e-9, 0.0, 79.5, 0.0, 1e-9, 59.5, 0, 0, 1]}
    proc = start_node(ros2, colour_model, name)
    try:
        phase = {"scene": "left", "hz": 10, "width": 160, "height": 120}
        rec = probe(
            ros2, name,
            [{**phase, "seconds": 20, "until_processed": 6, "camera_info": bad},
             {**phase, "seconds": 1.5, "stamp_ahead_s": 10.0}],
        )  # fmt: skip
    finally:
        code, out = stop_node(proc)
    assert code == 0, out[-2000:]
    done = processed(rec)
    assert done and all(s["camera"] == "config" for s in done)
    assert "fx: 1e-09 px" in done[-1]["camera_info_refused"]
    assert out.count("CameraInfo 160x120 refused: fx: 1e-09 px") == 1, out[-2000:]
    assert "camera from" not in out
    ahead_from = rec["phases"][1][1]
    clock = [s for t, s in rec["status"] if t > ahead_from and "clock fault" in s["reason"]]
    assert clock, rec["status"][-3:]
    assert all(s["status"] == "fault" and s["vx"] == 0.0 for s in clock)
    ahead = float(clock[0]["reason"].split("stamped ")[1].split(" s ahead")[0])
    assert 9.0 < ahead <= 10.0, clock[0]["reason"]
    # no frame from the future is processed (their stamps are 10 s after the clock faults')
    assert max(s["stamp"] for s in processed(rec)) < min(s["stamp"] for s in clock) + 5.0
    assert rec["twists"][-1][1:] == [0.0, 0.0, 0.0]


def test_a_view_that_is_not_a_trail_never_tracks_on_cmd_vel_and_stops(ros2) -> None:
    """The bundled model on a smooth colour gradient at 10 Hz: never TRACKING nor more than
    half the speed on the Twist topic, and a stop after scene.stop_after_s (1.5 s)."""
    from trailnav.config import NavigationConfig

    cfg = NavigationConfig()
    name = "trailnav_r2scene"
    proc = subprocess.Popen(
        [ros2["TRAILNAV_ROS2_PYTHON"], "-m", "trailnav", "ros2", "--name", name,
         "--image-topic", f"/{name}/image", "--cmd-topic", f"/{name}/cmd_vel"],
        env=ros2, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        rec = probe(
            ros2, name,
            [{"scene": "gradient", "seconds": 30, "hz": 10, "until_processed": 30,
              "width": 320, "height": 240}],
        )  # fmt: skip
    finally:
        code, out = stop_node(proc)
    assert code == 0, out[-2000:]
    done = processed(rec)
    assert len(done) >= 20 and rec["twists"], rec["status"][-3:]
    assert all(s["status"] != "tracking" for s in done), done
    assert max(tw[1] for tw in rec["twists"]) <= 0.5 * cfg.controller.speed_m_s + 1e-9
    stops = [s for s in done if s["status"] == "stopped"]
    assert stops and "not a trail scene for" in stops[0]["reason"], done[-3:]
    assert stops[0]["stamp"] - done[0]["stamp"] >= cfg.scene.stop_after_s - 1e-6


def test_the_branch_parameter_and_topic_pick_the_branch_at_a_fork(ros2, tmp_path) -> None:
    """A Y-fork: ``-p branch:=left`` takes the left branch; ``right`` on ~/branch during the
    walk the right one; text that is no intent is logged and the intent in force kept."""
    from tests.helpers.forks import fork_image

    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(240, 320))
    frame = tmp_path / "fork.npy"
    np.save(frame, fork_image(320, 240))
    name = "trailnav_fork2"
    proc = start_node(ros2, model, name, "--ros-args", "-p", "branch:=left")
    try:
        phase = {"scene": "npy", "npy": str(frame), "seconds": 20, "hz": 10}
        rec = probe(
            ros2,
            name,
            [
                {**phase, "until_processed": 15},
                {**phase, "until_processed": 15, "branch": "right"},
                {**phase, "until_processed": 10, "branch": "lft"},
            ],
        )
    finally:
        code, out = stop_node(proc)
    assert code == 0, out[-2000:]
    done = processed(rec)
    forks = [s.get("fork", {}) for s in done]
    first_right = next(i for i, f in enumerate(forks) if f.get("taken") == "right")
    assert forks[5:first_right] and all(
        f == {"branches": 2, "taken": "left", "asked": "left", "forks_passed": 0}
        for f in forks[5:first_right]
    ), forks[:first_right]
    assert all(f.get("taken") == "right" for f in forks[first_right:]), forks[first_right:]
    assert len(forks) - first_right >= 20  # right through the bad intent's phase
    assert f"/{name}/branch: 'lft' in 'lft' is not a branch" in out, out[-2000:]
