"""The ROS nodes' configuration helpers (no ROS import)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from trailnav.errors import ConfigError
from trailnav.ros.config import DDS_PROFILE, NodeConfig, use_large_frame_profile

VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def test_trailnav_s_profile_is_named_for_fast_dds_2_and_3() -> None:
    env: dict[str, str] = {}
    assert use_large_frame_profile(env) == str(DDS_PROFILE)
    # Fast DDS 2 (Jazzy) reads only the FASTRTPS_ name, Fast DDS 3 only the FASTDDS_ one
    assert {env[v] for v in VARS} == {str(DDS_PROFILE)}


def test_the_user_s_profile_is_kept_and_named_for_both_versions() -> None:
    for var in VARS:
        env = {var: "/robot/dds.xml"}
        assert use_large_frame_profile(env) == "/robot/dds.xml"
        assert {env[v] for v in VARS} == {"/robot/dds.xml"}, var


def test_another_middleware_gets_no_fast_dds_profile() -> None:
    env = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert use_large_frame_profile(env) is None
    assert not any(v in env for v in VARS)


def test_threads_are_onnx_runtime_s_default_unless_set() -> None:
    assert NodeConfig().inference_threads is None
    assert NodeConfig(threads=3).inference_threads == 3
    with pytest.raises(ConfigError, match=r"threads: expected an integer in \[0, 256\], got -1"):
        NodeConfig(threads=-1)


def test_each_parameter_is_made_from_the_field_it_sets() -> None:
    """One declaration: a parameter's type, description and range are its field's."""
    from trailnav.config.params import field_info
    from trailnav.ros.config import NODE_PARAMETERS, Node2Config

    paths = {k: p.path for k, p in NODE_PARAMETERS.items()}
    assert paths["speed_m_s"] == "navigation.controller.speed_m_s"
    assert paths["filter"] == "navigation.filter.kind"
    assert paths["camera_height_m"] == "navigation.camera.height_m"
    assert paths["config"] == ""  # a navigation YAML, not a field
    for name, p in NODE_PARAMETERS.items():
        if p.path:
            info = field_info(Node2Config, p.path)
            assert p.param is info.param and p.description.startswith(info.param.help), name
    # the node's own settings keep their field's name as the parameter's
    assert all(p.path == k for k, p in NODE_PARAMETERS.items() if p.path and "." not in p.path)


def test_parameter_values_are_their_type_or_a_named_error() -> None:
    from trailnav.ros.config import NODE_PARAMETERS, parameter_value

    p = NODE_PARAMETERS
    assert parameter_value("x", p["no_frame_timeout_s"], 1) == 1.0  # -p no_frame_timeout_s:=1
    assert parameter_value("x", p["no_frame_timeout_s"], "1e-1") == 0.1  # YAML 1.1's string
    assert parameter_value("x", p["threads"], "2") == 2
    for name, raw, what in [
        ("use_tf", "false", "true or false"),  # bool("false") is True
        ("threads", 1.5, "an integer"),
        ("threads", True, "an integer"),
        ("no_frame_timeout_s", "abc", "a number"),
        ("image_topic", 5, "a string"),
    ]:
        with pytest.raises(ConfigError, match=f"^parameter {name}: expected {what}, got"):
            parameter_value(f"parameter {name}", p[name], raw)


def test_settings_errors_name_their_source_and_the_limit() -> None:
    from trailnav.ros.config import Node2Config, with_settings

    cases = [
        ({"no_frame_timeout_s": 1e9}, r"--no-frame-timeout: expected a finite number in \[0.05, 5"),
        ({"speed_m_s": 50.0}, r"parameter speed_m_s: expected a finite number in \(0, 2\] m/s"),
        ({"watchdog_rate_hz": 1e300}, r"watchdog_rate_hz: expected a finite number in \[1, 100\]"),
        ({"watchdog_rate_hz": 2.0}, r"watchdog_rate_hz: expected at least 4 Hz"),
        ({"max_clock_skew_s": -1.0}, r"max_clock_skew_s: expected a finite number in \(0, 5\] s"),
        ({"filter": "kalman"}, r"parameter filter: 'kalman' is not one of"),
        (
            {"camera_height_m": -0.2},
            r"parameter camera_height_m: expected a finite number in \(0, 5\] m",
        ),
    ]
    labels = {"no_frame_timeout_s": "--no-frame-timeout", "speed_m_s": "parameter speed_m_s"}
    labels |= {"filter": "parameter filter", "camera_height_m": "parameter camera_height_m"}
    for values, message in cases:
        with pytest.raises(ConfigError, match=message):
            with_settings(Node2Config(), values, labels)
    cfg = with_settings(Node2Config(), {"speed_m_s": 0.4, "max_clock_skew_s": 0.05})
    assert cfg.navigation.controller.speed_m_s == 0.4 and cfg.max_clock_skew_s == 0.05


@pytest.mark.parametrize(
    "argv, line",
    [
        (["ros", "--no-frame-timeout", "1e9"], "trailnav ros: error: --no-frame-timeout: "
                                   "expected a finite number in [0.05, 5] s, got 1000000000.0"),
        (["ros2", "--max-frame-age", "-1"], "trailnav ros2: error: --max-frame-age: expected a "
                                            "finite number in (0, 5] s, got -1.0"),
        (["ros2", "--segment-time-limit", "0"], "trailnav ros2: error: --segment-time-limit: "
                                                "expected a finite number in (0, 5] s, got 0.0"),
        (["ros", "--watchdog", "0.3"], "trailnav ros: error: --watchdog: renamed to "
                                       "--no-frame-timeout"),
    ],
)  # fmt: skip
def test_a_flag_out_of_range_is_refused_before_ros_starts(argv, line) -> None:
    """No master, no DDS: the flag is refused at once (rospy would wait for a master)."""
    env = {**os.environ, "ROS_MASTER_URI": "http://127.0.0.1:9"}  # nothing listens there
    res = subprocess.run(
        [sys.executable, "-m", "trailnav", *argv], env=env, capture_output=True, timeout=60
    )
    assert res.returncode == 1
    lines = res.stderr.decode().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(line), lines


def test_each_node_s_help_lists_its_parameters() -> None:
    from trailnav.cli import ros, ros2
    from trailnav.ros.config import NODE_PARAMETERS

    ros1_words, ros2_words = set(ros.EPILOG.split()), set(ros2.EPILOG.split())
    assert {k for k, p in NODE_PARAMETERS.items() if p.ros1} <= ros1_words
    assert set(NODE_PARAMETERS) <= ros2_words
