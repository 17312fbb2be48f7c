"""The physical limits of the settings that bound motion and timing: one table, checked at load."""

from __future__ import annotations

import dataclasses
import math

import pytest

from trailnav.config import (
    CompensationConfig,
    ControllerConfig,
    ImprovedFilterConfig,
    NavigationConfig,
    SceneConfig,
    from_dict,
    load_yaml,
)
from trailnav.config.limits import LIMITS, limit_for
from trailnav.errors import ConfigError
from trailnav.ros.config import NodeConfig

SECTIONS = {
    "controller": ControllerConfig,
    "filter.improved": ImprovedFilterConfig,
    "filter.paper": CompensationConfig,
    "node": NodeConfig,
    "scene": SceneConfig,
}


def _cls(key: str) -> tuple[type, str]:
    section, name = key.rsplit(".", 1)
    return SECTIONS[section], name


def test_every_limit_names_a_field_of_its_section() -> None:
    missing = []
    for key in LIMITS:
        section = key.rsplit(".", 1)[0]
        if section not in SECTIONS:
            continue  # sections whose config lives elsewhere are tested beside it
        cls, name = _cls(key)
        if name not in {f.name for f in dataclasses.fields(cls)}:
            missing.append(key)
    assert missing == []


def test_the_defaults_are_within_their_limits() -> None:
    for key, limit in LIMITS.items():
        section = key.rsplit(".", 1)[0]
        if section not in SECTIONS:
            continue
        cls, name = _cls(key)
        default = next(f.default for f in dataclasses.fields(cls) if f.name == name)
        assert limit.lo <= default <= limit.hi, key


@pytest.mark.parametrize("key", [k for k in LIMITS if k.rsplit(".", 1)[0] in SECTIONS])
def test_each_limit_refuses_just_beyond_its_ends_naming_field_and_range(key: str) -> None:
    cls, name = _cls(key)
    limit = LIMITS[key]
    # Keep the ROS watchdog's two looks per period out of the way of its own two limits.
    base = {"watchdog_rate_hz": 100.0} if cls is NodeConfig and name == "no_frame_timeout_s" else {}
    for bad in (limit.hi * 1.01 + 1e-9, limit.lo - 1e-6 if not limit.lo_open else limit.lo):
        with pytest.raises(ConfigError) as info:
            cls(**{**base, name: bad})
        msg = str(info.value)
        assert msg.startswith(f"{name}: expected a finite number in {limit.describe()}"), msg
    cls(**{**base, name: limit.hi})  # the upper end is allowed


@pytest.mark.parametrize(
    ("section", "values", "field"),
    [
        ({"controller": {"speed_m_s": 50.0, "max_forward_accel_m_s2": 1000.0}}, None, "speed_m_s"),
        ({"controller": {"max_yaw_rate_rad_s": 1.0e6}}, None, "max_yaw_rate_rad_s"),
        ({"controller": {"lost_stop_after_s": 1.0e300}}, None, "lost_stop_after_s"),
    ],
)
def test_the_reported_unbounded_controller_settings_are_refused(section, values, field) -> None:
    with pytest.raises(ConfigError) as info:
        from_dict(NavigationConfig, section)
    assert f"controller.{field}: expected a finite number in" in str(info.value)


def test_the_watchdog_cannot_be_configured_away(tmp_path) -> None:
    for rate in (1.0e300, math.inf):
        with pytest.raises(ConfigError, match="watchdog_rate_hz: expected a finite number"):
            NodeConfig(watchdog_rate_hz=rate)
    # 0.2 Hz would look once in 5 s: the zero up to 5 s late for a 0.5 s watchdog.
    with pytest.raises(ConfigError, match=r"watchdog_rate_hz: expected at least 4 Hz"):
        NodeConfig(watchdog_rate_hz=2.0)
    with pytest.raises(ConfigError, match=r"no_frame_timeout_s: expected a finite number in \[0"):
        NodeConfig(no_frame_timeout_s=1e9)
    p = tmp_path / "node.yaml"
    p.write_text("watchdog_rate_hz: 1.0e+300\n")
    with pytest.raises(ConfigError) as info:
        load_yaml(NodeConfig, p)
    assert str(info.value).startswith(f"{p}: watchdog_rate_hz: expected a finite number in")


def test_ros2_ranges_are_closed_and_inside_the_limit() -> None:
    limit = limit_for("controller", "speed_m_s")
    assert limit is not None
    lo, hi = limit.ros2_range()
    assert 0.0 < lo < 1e-300 and hi == 2.0
    assert limit_for("controller", "k_lateral_1_s") is not None
    assert limit_for("geometry", "near_m") is None
