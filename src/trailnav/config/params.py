"""Each tunable field's unit, range and help, declared once on its dataclass.

A config dataclass declares a setting with :func:`param`::

    speed_m_s: float = param(0.6, "m/s", (0.0, 2.0), lo_open=True,
                             help="the forward speed asked for; ...")

That declaration is the setting's one entry in the parameter table. :func:`check_params` (which
every config's ``__post_init__`` calls) checks each field against its type and range, so a YAML
file, a CLI flag, a ROS 1 and a ROS 2 parameter are refused with the same message::

    controller.speed_m_s: expected a finite number in (0, 2] m/s, got 50.0 (the forward speed
    asked for; small legged robots trot at 0.2-1.5 m/s)

The CLI flags (:mod:`trailnav.cli.arguments`), the ROS parameters and their ROS 2 descriptors
(:mod:`trailnav.ros.config`) are generated from it: :func:`field_info` finds a field by its
dotted path, :func:`with_values` sets fields by path through the same checks, and
:func:`missing_range` says what a setting exposed to users lacks. The ranges of the settings
that bound motion or timing are what a small legged robot can physically do, not tuning advice:
a value outside them is a typo or a unit mistake (km/h for m/s, degrees for radians, ms for s).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from trailnav.config.checks import (
    check_bool,
    check_choice,
    check_instance,
    check_int,
    check_number,
    check_pair,
    check_str,
)
from trailnav.errors import ConfigError

__all__ = [
    "TIMING_UNITS",
    "FieldInfo",
    "Param",
    "check_params",
    "declared",
    "field_info",
    "missing_range",
    "param",
    "parameters",
    "with_values",
]

_KEY = "trailnav.param"
#: Units of the settings that bound motion or timing: the robot's need a range closed at both ends.
TIMING_UNITS = frozenset({"s", "Hz", "m/s", "m/s^2", "rad/s", "rad/s^2"})


@dataclass(frozen=True)
class Param:
    """A setting's declaration: what it is (``help``), its ``unit`` and its range.

    ``lo`` and ``hi`` (None: unbounded) are inclusive unless ``lo_open`` / ``hi_open``; for a
    tuple field they bound each element. ``nonempty``: a string must hold more than white
    space, a tuple at least one element.
    """

    help: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    nonempty: bool = False

    @property
    def bounded(self) -> bool:
        """Both ends of the range are given."""
        return self.lo is not None and self.hi is not None

    def describe(self) -> str:
        """The range as text, ``(0, 2] m/s`` or ``>= 1`` ("" when there is none)."""
        if self.bounded:
            text = (
                f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}"
                f"{')' if self.hi_open else ']'}"
            )
        elif self.lo is not None:
            text = f"{'>' if self.lo_open else '>='} {self.lo:g}"
        elif self.hi is not None:
            text = f"{'<' if self.hi_open else '<='} {self.hi:g}"
        else:
            return ""
        return f"{text} {self.unit}".rstrip()

    def int_bounds(self) -> tuple[int | None, int | None]:
        """The closed integer range (an open end moved in by one)."""
        lo = None if self.lo is None else math.floor(self.lo) + 1 if self.lo_open else self.lo
        hi = None if self.hi is None else math.ceil(self.hi) - 1 if self.hi_open else self.hi
        return (None if lo is None else int(lo), None if hi is None else int(hi))

    def closed_range(self, integer: bool = False) -> tuple[float, float] | None:
        """The closed range a ROS 2 descriptor publishes (an open end nudged in); None: none."""
        if not self.bounded:
            return None
        if integer:
            ilo, ihi = self.int_bounds()
            return float(typing.cast(int, ilo)), float(typing.cast(int, ihi))
        assert self.lo is not None and self.hi is not None
        lo = math.nextafter(self.lo, math.inf) if self.lo_open else self.lo
        hi = math.nextafter(self.hi, -math.inf) if self.hi_open else self.hi
        return lo, hi

    def check_number(self, name: str, value: object) -> None:
        """Raise :class:`ConfigError` at ``name`` unless ``value`` is a finite number in range.

        >>> Param("the forward speed asked for", "m/s", 0.0, 2.0, lo_open=True).check_number(
        ...     "speed_m_s", 50.0)
        Traceback (most recent call last):
        ...
        trailnav.errors.ConfigError: speed_m_s: expected a finite number in (0, 2] m/s, got 50.0...
        """
        check_number(
            name,
            value,
            self.lo,
            self.hi,
            lo_open=self.lo_open,
            hi_open=self.hi_open,
            hint=self.help,
            unit=self.unit,
        )


def param(
    default: Any = dataclasses.MISSING,
    unit: str = "",
    range: tuple[float | None, float | None] = (None, None),
    *,
    help: str,
    lo_open: bool = False,
    hi_open: bool = False,
    nonempty: bool = False,
    like: Param | None = None,
    factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field declared with its unit, range and help (a :class:`Param`).

    ``like``: the unit and range of another field's declaration (:func:`declared`), for a
    setting that must stay within it (a grid's speeds, the controller's speed).
    ``factory`` makes a mutable or computed default, as ``field(default_factory=...)``.
    """
    if like is not None:
        unit, range, lo_open, hi_open = like.unit, (like.lo, like.hi), like.lo_open, like.hi_open
    spec = Param(help, unit, range[0], range[1], lo_open, hi_open, nonempty)
    meta = {_KEY: spec}
    if factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def declared(cls: type, name: str) -> Param:
    """The declaration of field ``name`` of config class ``cls``.

    Raises:
        ConfigError: no such field, or one declared without :func:`param`.
    """
    for f in dataclasses.fields(cls):
        if f.name == name and _KEY in f.metadata:
            return typing.cast(Param, f.metadata[_KEY])
    raise ConfigError(f"{cls.__name__} has no field {name!r} declared with param()", path=name)


@dataclass(frozen=True)
class FieldInfo:
    """A field of a config class found by its dotted path: its class, type and declaration."""

    owner: type
    name: str
    type: Any
    param: Param | None
    default: Any

    @property
    def kind(self) -> Any:
        """The field's type without ``None`` and, for ``tuple[X, ...]``, the element's."""
        tp = _without_none(self.type)
        if typing.get_origin(tp) is tuple:
            args = typing.get_args(tp)
            return args[0] if args else Any
        return tp

    @property
    def is_tuple(self) -> bool:
        """A tuple field (its range bounds each element)."""
        return typing.get_origin(_without_none(self.type)) is tuple

    @property
    def is_number(self) -> bool:
        """An int or float field (or a tuple of them)."""
        return self.kind in (int, float)

    @property
    def choices(self) -> tuple[Any, ...] | None:
        """The values of a ``Literal`` field (None: not one)."""
        return typing.get_args(self.kind) if typing.get_origin(self.kind) is Literal else None


_HINTS: dict[type, dict[str, Any]] = {}
_TABLES: dict[type, dict[str, FieldInfo]] = {}  # parameters(cls), for field_info


def _hints(cls: type) -> dict[str, Any]:
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = typing.get_type_hints(cls)
    return hints


def _without_none(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)]
        return inner[0] if len(inner) == 1 else tp
    return tp


def _is_config(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def parameters(cls: type, prefix: str = "") -> dict[str, FieldInfo]:
    """Every field of config class ``cls`` and of its nested configs, by dotted path.

    >>> from trailnav.config import NavigationConfig
    >>> parameters(NavigationConfig)["controller.speed_m_s"].param.describe()
    '(0, 2] m/s'
    """
    out: dict[str, FieldInfo] = {}
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        path = f"{prefix}{f.name}"
        if _is_config(tp):
            out.update(parameters(tp, f"{path}."))
            continue
        default = f.default
        if f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        out[path] = FieldInfo(cls, f.name, tp, f.metadata.get(_KEY), default)
    return out


def field_info(cls: type, path: str) -> FieldInfo:
    """The field of config class ``cls`` at dotted ``path`` (``navigation.camera.height_m``).

    Raises:
        ConfigError: no such field.
    """
    table = _TABLES.get(cls)
    if table is None:  # one table a class: flags and ROS parameters look fields up one by one
        table = _TABLES[cls] = parameters(cls)
    info = table.get(path)
    if info is None:
        raise ConfigError(f"{cls.__name__} has no field {path!r}", path=path)
    return info


def missing_range(info: FieldInfo, both_ends: bool = False) -> str:
    """What the declaration of a setting exposed to users lacks ("" when nothing).

    Every such setting is declared with :func:`param` (its help at least), and a number has a
    range; with ``both_ends``, one closed at both ends (what a ROS 2 descriptor publishes, and
    what the robot's settings in :data:`TIMING_UNITS`, which bound motion or timing, need).

    >>> from trailnav.config import NavigationConfig
    >>> missing_range(field_info(NavigationConfig, "geometry.near_m"), both_ends=True)
    "GeometryConfig.near_m: a number whose range '>= 0 m' is not closed at both ends"
    """
    where = f"{info.owner.__name__}.{info.name}"
    p = info.param
    if p is None:
        return f"{where}: not declared with param() (no unit, range or help)"
    if not p.help.strip():
        return f"{where}: no help"
    if info.is_number and p.lo is None and p.hi is None:
        return f"{where}: a number without a range"
    if info.is_number and both_ends and not p.bounded:
        return f"{where}: a number whose range {p.describe()!r} is not closed at both ends"
    return ""


def _check_value(name: str, tp: Any, p: Param | None, value: Any) -> None:
    """Check one value against the field type ``tp`` and the declaration ``p``."""
    inner = _without_none(tp)
    if inner is not tp:
        if value is None:
            return
        tp = inner
    origin = typing.get_origin(tp)
    if _is_config(tp):
        check_instance(name, value, tp)
    elif origin is Literal:
        check_choice(name, value, typing.get_args(tp))
    elif tp is bool:
        check_bool(name, value)
    elif p is None:
        return  # a number, string or tuple not declared with param(): its class checks it
    elif tp is int:
        check_int(name, value, *p.int_bounds())
    elif tp is float:
        p.check_number(name, value)
    elif tp is str:
        check_str(name, value, nonempty=p.nonempty)
    elif origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is not Ellipsis and args[0] is args[1]:
            check_pair(name, value, p.lo, p.hi, integer=args[0] is int)  # (min, max)
            return
        if not isinstance(value, tuple | list):
            raise ConfigError(f"expected a list, got {type(value).__name__}", path=name)
        elem = args[0] if args else Any
        if p.nonempty and not value:
            some = typing.get_args(elem) if typing.get_origin(elem) is Literal else ()
            raise ConfigError(
                f"expected at least one of {list(some)}" if some else "expected at least one value",
                path=name,
            )
        for i, v in enumerate(value):
            _check_value(f"{name}[{i}]", elem, p, v)


def check_params(cfg: Any) -> None:
    """Check every field of the config dataclass ``cfg`` against its type and declaration.

    Nested configs must be of their type (each checked itself when it was made). Of a field
    declared without :func:`param`, only a bool, a choice (``Literal``) or a nested config is
    checked here; the class checks its other such fields itself.
    """
    hints = _hints(type(cfg))
    for f in dataclasses.fields(cfg):
        _check_value(f.name, hints[f.name], f.metadata.get(_KEY), getattr(cfg, f.name))


def _label(labels: Mapping[str, str], path: str) -> str:
    """The label of ``path``, or of the field whose element ``path`` is (``speeds_m_s[1]``)."""
    base = path.split("[", 1)[0]
    return labels.get(path) or labels.get(base) or path


def _apply(cfg: Any, changes: dict[str, Any], prefix: str, labels: Mapping[str, str]) -> Any:
    own: dict[str, Any] = {}
    for name, value in changes.items():
        if isinstance(value, dict) and _is_config(_hints(type(cfg)).get(name)):
            own[name] = _apply(getattr(cfg, name), value, f"{prefix}{name}.", labels)
        else:
            own[name] = value
    try:
        return dataclasses.replace(cfg, **own)
    except ConfigError as err:
        full = f"{prefix}{err.path}" if err.path else prefix.rstrip(".")
        raise ConfigError(err.reason, path=_label(labels, full), file=err.file) from err
    except TypeError as err:  # a field the class does not have
        raise ConfigError(f"{type(cfg).__name__}: {err}", path=prefix.rstrip(".")) from err


def with_values(
    cfg: Any, values: Mapping[str, Any], labels: Mapping[str, str] | None = None
) -> Any:
    """``cfg`` with the fields at the dotted paths of ``values`` set, through every check.

    An error names the value's source as ``labels`` gives it for the path it is about (a
    flag, a ROS parameter), else the dotted path. Values under one parent are set together,
    so settings that depend on each other can change at once.

    >>> from trailnav.config import NavigationConfig
    >>> with_values(NavigationConfig(), {"controller.speed_m_s": 9.0}, {
    ...     "controller.speed_m_s": "--speed"})
    Traceback (most recent call last):
    ...
    trailnav.errors.ConfigError: --speed: expected a finite number in (0, 2] m/s, got 9.0 ...
    """
    changes: dict[str, Any] = {}
    for path, value in values.items():
        *parents, name = path.split(".")
        node = changes
        for part in parents:
            node = node.setdefault(part, {})
        node[name] = value
    return _apply(cfg, changes, "", labels or {})
