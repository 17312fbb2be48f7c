"""One parameter table: each setting's unit, range and help are declared once, on its field.

The ROS 1 and ROS 2 parameters and the CLI flags that set a field are made from that declaration
and refused by its range, with the same message, whatever the source.
"""

from __future__ import annotations

import argparse
import math
import typing
from dataclasses import dataclass

import pytest

from trailnav.cli.arguments import FieldFlag, FieldFlags, field_flags_of
from trailnav.cli.main import build_parser
from trailnav.config import NavigationConfig, from_dict, load_yaml, param
from trailnav.config.params import (
    TIMING_UNITS,
    FieldInfo,
    field_info,
    missing_range,
    parameters,
    with_values,
)
from trailnav.errors import ConfigError
from trailnav.ros.config import NODE_PARAMETERS, Node2Config, NodeConfig, with_settings

# (where it is exposed, the config class, the field's path, needs both ends, apply a value)
Exposed = tuple[str, type, str, bool, object]


def ros_parameters() -> list[Exposed]:
    """Every ROS 1 and ROS 2 parameter that sets a field (``config`` names a YAML file)."""
    out: list[Exposed] = []
    for name, p in NODE_PARAMETERS.items():
        if not p.path:
            assert name == "config"
            continue
        where = f"{'ROS 1 and ROS 2' if p.ros1 else 'ROS 2'} parameter {name}"

        def apply(value, name=name):  # type: ignore[no-untyped-def]
            return with_settings(Node2Config(), {name: value}, {name: f"parameter {name}"})

        out.append((where, Node2Config, p.path, True, apply))
    return out


def cli_overrides(parser: argparse.ArgumentParser) -> list[Exposed]:
    """Every flag of ``parser`` (and its subcommands) that sets a config field."""
    out: list[Exposed] = []
    for prog, flags, spec in field_flags_of(parser):
        cls = flags.config_class()

        def apply(value, flags=flags, spec=spec, cls=cls):  # type: ignore[no-untyped-def]
            """Parse the flag given ``value`` (each of its values) and set it in ``cls()``."""
            given = [value] * (spec.nargs if isinstance(spec.nargs, int) else 1)
            parsed = given if spec.nargs is not None else value
            ns = argparse.Namespace(**{s.dest: None for s in flags.flags})
            setattr(ns, spec.dest, parsed)
            return flags.apply(cls(), ns)

        out.append((f"{prog} {spec.flag}", cls, spec.path, False, apply))
    return out


def problems(exposed: list[Exposed]) -> list[str]:
    """What each exposed setting's declaration lacks, or where it is checked otherwise."""
    found = []
    for where, cls, path, both_ends, _ in exposed:
        try:
            info = field_info(cls, path)
        except ConfigError as err:
            found.append(f"{where}: {err}")
            continue
        lacks = missing_range(info, both_ends=both_ends)
        if lacks:
            found.append(f"{where}: {lacks}")
    return found


def test_every_ros_parameter_and_cli_override_maps_to_a_declared_field() -> None:
    exposed = ros_parameters() + cli_overrides(build_parser())
    flags = {w for w, *_ in exposed if w.startswith("trailnav ")}
    # the flags the issue names, in each command that has them
    for command in ("run", "sim", "demo", "bench", "ros", "ros2"):
        assert f"trailnav {command} --model" in flags, command
    assert {
        "trailnav run --providers",
        "trailnav ros --providers",
        "trailnav ros2 --providers",
    } <= (flags)
    assert {"trailnav sim --fault-rate", "trailnav demo --fault-rate"} <= flags
    assert {"trailnav ros --no-frame-timeout", "trailnav ros2 --segment-time-limit"} <= flags
    assert {"trailnav sim --fault-duration", "trailnav demo --fault-duration"} <= flags
    assert len(exposed) > 40
    assert problems(exposed) == []


@dataclass(frozen=True)
class Planted:
    """A config with the mistakes the table must catch."""

    declared: float = param(0.5, "m/s", (0.0, 2.0), help="a well declared speed")
    bare: float = 0.5  # no declaration at all
    unbounded: float = param(1.0, "m", help="a length without a range")
    half_open: float = param(4.0, "Hz", (0.0, None), lo_open=True, help="a rate above 0")


def test_a_planted_field_without_a_range_fails_the_table() -> None:
    parser = argparse.ArgumentParser(prog="planted")
    FieldFlags(
        Planted,
        FieldFlag("--declared", "declared"),
        FieldFlag("--bare", "bare"),
        FieldFlag("--unbounded", "unbounded"),
        FieldFlag("--no-such-field", "missing"),
    ).add_to(parser)
    found = problems(cli_overrides(parser))
    assert found == [
        "planted --bare: Planted.bare: not declared with param() (no unit, range or help)",
        "planted --unbounded: Planted.unbounded: a number without a range",
        "planted --no-such-field: missing: Planted has no field 'missing'",
    ]
    # a ROS 2 descriptor publishes both ends: a half-open range is not enough for a parameter
    ros = [("parameter rate_hz", Planted, "half_open", True, None)]
    assert problems(ros) == [
        "parameter rate_hz: Planted.half_open: a number whose range '> 0 Hz' is not closed at "
        "both ends"
    ]


def _beyond(info: FieldInfo) -> list[float]:
    """Values just outside the declared range, at each end that has one."""
    p = info.param
    assert p is not None
    out = []
    if p.hi is not None:
        out.append(p.hi + (1 if info.kind is int else max(1e-6, abs(p.hi) * 1e-6)))
    if p.lo is not None:
        out.append(p.lo if p.lo_open else p.lo - (1 if info.kind is int else 1e-6))
    return out


def _expected(info: FieldInfo) -> str:
    """The start of the message the field's check gives a value out of its range."""
    p = info.param
    assert p is not None
    if info.is_tuple and typing.get_args(info.type)[1] is not Ellipsis:
        return "expected (min, max) with "
    what = "an integer" if info.kind is int else "a finite number"
    return f"expected {what} {'in ' if p.bounded else ''}{p.describe()}"


@pytest.mark.parametrize(
    "exposed",
    [e for e in ros_parameters() + cli_overrides(build_parser()) if field_info(*e[1:3]).is_number],
    ids=lambda e: e[0],
)
def test_each_source_refuses_what_its_field_refuses_naming_itself_and_the_range(exposed) -> None:
    where, cls, path, _, apply = exposed
    info = field_info(cls, path)
    label = where.split()[-1] if where.startswith("trailnav ") else f"parameter {where.split()[-1]}"
    for bad in _beyond(info):
        with pytest.raises(ConfigError) as err:
            apply(bad)  # type: ignore[operator]
        assert str(err.value).startswith(f"{label}: {_expected(info)}"), str(err.value)


def test_every_ros_parameter_publishes_its_fields_range_and_help() -> None:
    for name, p in NODE_PARAMETERS.items():
        if not p.path:
            continue
        info = field_info(Node2Config, p.path)
        assert p.param is info.param, name
        assert p.description.startswith(info.param.help), name
        if info.is_number:
            lo, hi = p.range  # type: ignore[misc]
            decl = info.param
            assert (lo > decl.lo) if decl.lo_open else (lo == decl.lo), name
            assert (hi < decl.hi) if decl.hi_open else (hi == decl.hi), name
            assert math.nextafter(lo, -math.inf) <= decl.lo, name  # nudged in by one step


def test_the_robots_settings_that_bound_motion_or_timing_are_closed_at_both_ends() -> None:
    timing = {
        path: info
        for path, info in parameters(Node2Config).items()
        if info.param is not None and info.param.unit in TIMING_UNITS
    }
    assert {"no_frame_timeout_s", "segment_time_limit_s", "navigation.scene.stop_after_s"} <= (
        set(timing)
    )
    assert {p: missing_range(i, both_ends=True) for p, i in timing.items()} == dict.fromkeys(
        timing, ""
    )
    # every setting of the node that bounds its timing is a parameter of both nodes
    node_own = {p for p in timing if "." not in p}
    assert node_own <= {p.path for p in NODE_PARAMETERS.values() if p.ros1}


@pytest.mark.parametrize(
    "path",
    [
        p
        for p, i in parameters(Node2Config).items()
        if i.kind is float and i.param is not None and i.param.bounded
    ],
)
def test_each_declared_range_refuses_just_beyond_its_ends_naming_field_and_range(path) -> None:
    info = field_info(Node2Config, path)
    p = info.param
    assert p is not None and p.lo is not None and p.hi is not None
    # keep the watchdog's two looks per period out of the way of its own two limits
    base = with_values(Node2Config(), {"watchdog_rate_hz": 100.0})
    for bad in _beyond(info):
        with pytest.raises(ConfigError) as err:
            with_values(base, {path: bad})
        assert str(err.value).startswith(f"{path}: expected a finite number in {p.describe()}")
    if p.unit in TIMING_UNITS:  # (others may be bound to a neighbour: near_m and far_m)
        with_values(base, {path: p.hi if not p.hi_open else math.nextafter(p.hi, -math.inf)})


@pytest.mark.parametrize(
    ("section", "field"),
    [
        ({"controller": {"speed_m_s": 50.0, "max_forward_accel_m_s2": 1000.0}}, "speed_m_s"),
        ({"controller": {"max_yaw_rate_rad_s": 1.0e6}}, "max_yaw_rate_rad_s"),
        ({"controller": {"lost_stop_after_s": 1.0e300}}, "lost_stop_after_s"),
    ],
)
def test_the_reported_unbounded_controller_settings_are_refused(section, field) -> None:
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


def test_ros2_ranges_are_closed_and_inside_the_declared_range() -> None:
    speed = field_info(NavigationConfig, "controller.speed_m_s").param
    assert speed is not None
    lo, hi = speed.closed_range()  # type: ignore[misc]
    assert 0.0 < lo < 1e-300 and hi == 2.0
    threads = NODE_PARAMETERS["threads"]
    assert threads.type is int and threads.range == (0.0, 256.0)
    assert field_info(NavigationConfig, "geometry.near_m").param.closed_range() is None  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("yaml_text", "path", "new"),
    [
        ("filter:\n  geometry_space: pixel\n", "filter.geometry_space", "pixel_geometry "),
        (
            "filter:\n  pixel_offset_scale_m: 0.5\n",
            "filter.pixel_offset_scale_m",
            "pixel_geometry.",
        ),
        ("filter:\n  paper:\n    sigma_offset_px: 24\n", "filter.paper.sigma_offset_px", "pixel_"),
    ],
)
def test_the_paper_only_switches_are_not_the_robots_and_say_where_they_are(
    tmp_path, yaml_text, path, new
) -> None:
    p = tmp_path / "nav.yaml"
    p.write_text(yaml_text)
    with pytest.raises(ConfigError) as err:
        load_yaml(NavigationConfig, p)
    text = str(err.value)
    assert text.startswith(f"{p}: {path}: moved out of the navigation configuration"), text
    assert new in text and "ExperimentConfig" in text and "--geometry pixel" in text
    names = set(parameters(Node2Config))
    assert not {n for n in names if "geometry_space" in n or "pixel" in n or "_px" in n} - {
        n
        for n in names
        if n.startswith("navigation.camera.") or n.startswith("navigation.geometry.")
    }
