"""The ROS nodes' configuration helpers (no ROS import)."""

from __future__ import annotations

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
