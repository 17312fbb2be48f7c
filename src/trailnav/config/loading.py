"""Config dataclasses to and from plain data and YAML files, naming the field and the file."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar

from trailnav.config.checks import brief
from trailnav.config.yamlfile import read_yaml
from trailnav.errors import ConfigError

__all__ = ["from_dict", "load_yaml", "to_dict"]

T = TypeVar("T")


def to_dict(cfg: Any) -> dict[str, Any]:
    """The resolved configuration as plain data (for YAML/JSON)."""
    return dataclasses.asdict(cfg)


def _check_value(name: str, tp: Any, value: Any) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, dict):
            raise ConfigError(f"{name}: expected a mapping for {tp.__name__}, got {brief(value)}")
        return from_dict(tp, value, prefix=name)
    if origin is Literal:
        if value not in args:
            raise ConfigError(f"{name}: {brief(value)} is not one of {list(args)}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _check_value(name, inner[0], value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected true/false, got {brief(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}: expected an integer, got {brief(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{name}: expected a number, got {brief(value)}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{name}: expected a finite number, got {brief(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}: expected a string, got {brief(value)}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{name}: expected a list, got {brief(value)}")
        elem = args[0] if args else Any
        return tuple(_check_value(f"{name}[{i}]", elem, v) for i, v in enumerate(value))
    return value


def _key(prefix: str, key: object) -> str:
    return f"{prefix}.{key}" if prefix else str(key)


def from_dict(cls: type[T], data: dict[str, Any], prefix: str = "") -> T:
    """Fill dataclass ``cls`` from ``data``; unknown keys and wrong types raise ConfigError.

    ``prefix`` is the dotted path of ``cls`` in the tree being built; every error names its
    field under it, the checks of the dataclasses' ``__post_init__`` included. A key that a
    dataclass has renamed (its ``RENAMED_KEYS`` class attribute, old -> new) is refused with
    an error that names the new key; one that left it (``MOVED_KEYS``, old -> why) with the
    reason given there, which says where the setting is now.

    >>> from trailnav.config import NavigationConfig
    >>> from_dict(NavigationConfig, {"filter": {"improved": {"latency_s": -1}}})
    Traceback (most recent call last):
    ...
    trailnav.errors.ConfigError: filter.improved.latency_s: expected a finite number in [0, 2]...
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or cls.__name__}: expected a mapping, got {brief(data)}")
    hints = typing.get_type_hints(cls)
    all_fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    fields = {f.name for f in all_fields}
    unknown = sorted(set(data) - fields, key=str)
    renamed: dict[str, str] = getattr(cls, "RENAMED_KEYS", {})
    moved: dict[str, str] = getattr(cls, "MOVED_KEYS", {})
    for key in unknown:
        if key in renamed:
            new = _key(prefix, renamed[key])
            raise ConfigError(f"renamed to {new}; write {new} instead", path=_key(prefix, key))
        if key in moved:
            raise ConfigError(moved[key], path=_key(prefix, key))
    if unknown:
        raise ConfigError(
            f"{prefix or cls.__name__}: unknown key(s) {brief(unknown)}; "
            f"valid keys are {sorted(fields)}"
        )
    missing = [
        f.name
        for f in all_fields
        if f.name not in data
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ConfigError(f"{prefix or cls.__name__}: missing key(s) {missing}")
    kwargs = {
        k: _check_value(f"{prefix}.{k}" if prefix else k, hints[k], v) for k, v in data.items()
    }
    try:
        return cls(**kwargs)
    except ConfigError as err:  # a __post_init__ check: name the field under this config
        raise (err.within(prefix) if prefix else err) from err


def load_yaml(cls: type[T], path: str | Path) -> T:
    """Read a YAML file into dataclass ``cls``, naming the file in any error.

    The file is read by :func:`~trailnav.config.yamlfile.read_yaml`: aliases, merge keys and
    duplicate keys are refused, and ``1e6`` is a number.
    """
    data = read_yaml(path)
    if data is None:
        data = {}
    try:
        return from_dict(cls, data)
    except ConfigError as err:
        raise err.in_file(path) from err
