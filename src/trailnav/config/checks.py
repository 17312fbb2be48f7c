"""The checks every config dataclass's ``__post_init__`` uses, in every subpackage.

Each raises :class:`~trailnav.errors.ConfigError` whose path is the field's name, e.g.
``latency_s: expected a finite number >= 0, got -1``; a loader adds the parent's path and the
file.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Callable, Iterable
from typing import Any, TypeGuard

from trailnav.errors import ConfigError

__all__ = [
    "brief",
    "check_bool",
    "check_choice",
    "check_fields",
    "check_instance",
    "check_int",
    "check_nonnegative",
    "check_number",
    "check_pair",
    "check_positive",
    "check_probability",
    "check_str",
]


def _bounds(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return ""


def _within(v: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> bool:
    if lo is not None and (v <= lo if lo_open else v < lo):
        return False
    return hi is None or (v < hi if hi_open else v <= hi)


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxstring = _REPR.maxother = 60
_MAX_CHARS = 120


def brief(value: Any) -> str:
    """``repr(value)`` cut short, for error messages: a huge value never floods the terminal.

    >>> brief(list(range(10**6)))
    '[0, 1, 2, 3, 4, 5, ...]'
    >>> brief(1.5)
    '1.5'
    """
    text = _REPR.repr(value)
    return text if len(text) <= _MAX_CHARS else text[: _MAX_CHARS - 3] + "..."


def _is_real(value: object) -> TypeGuard[float]:
    """A real number (numpy's included), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: object) -> TypeGuard[int]:
    """An integer (numpy's included), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check_number(
    name: str,
    value: object,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    hint: str = "",
    unit: str = "",
) -> None:
    """Raise :class:`ConfigError` at ``name`` unless ``value`` is a finite number in the bounds.

    ``lo`` and ``hi`` are inclusive unless ``lo_open`` / ``hi_open``; ``unit`` follows the
    bounds and ``hint`` ends the message.

    >>> check_number("latency_s", -1, lo=0)
    Traceback (most recent call last):
    ...
    trailnav.errors.ConfigError: latency_s: expected a finite number >= 0, got -1
    """
    if _is_real(value) and math.isfinite(value) and _within(value, lo, hi, lo_open, hi_open):
        return
    bounds = _bounds(lo, hi, lo_open, hi_open)
    if bounds and unit:
        bounds = f"{bounds} {unit}"
    what = f"a finite number {bounds}" if bounds else "a finite number"
    raise ConfigError(
        f"expected {what}, got {brief(value)}" + (f" ({hint})" if hint else ""), path=name
    )


def check_positive(name: str, value: object, hint: str = "") -> None:
    """A finite number > 0 (a duration, a length, a gain, a limit)."""
    check_number(name, value, lo=0.0, lo_open=True, hint=hint)


def check_nonnegative(name: str, value: object, hint: str = "") -> None:
    """A finite number >= 0."""
    check_number(name, value, lo=0.0, hint=hint)


def check_probability(name: str, value: object, hint: str = "") -> None:
    """A finite number in [0, 1] (a probability, a weight, a fraction)."""
    check_number(name, value, lo=0.0, hi=1.0, hint=hint)


def check_int(name: str, value: object, lo: int | None = None, hi: int | None = None) -> None:
    """An integer (not a bool, not a float) within ``[lo, hi]``.

    >>> check_int("history", 0, lo=1)
    Traceback (most recent call last):
    ...
    trailnav.errors.ConfigError: history: expected an integer >= 1, got 0
    """
    if _is_int(value) and _within(value, lo, hi, False, False):
        return
    bounds = _bounds(lo, hi, False, False)
    raise ConfigError(
        f"expected an integer{' ' + bounds if bounds else ''}, got {brief(value)}", path=name
    )


def check_bool(name: str, value: object) -> None:
    """``True`` or ``False`` (not a string such as ``"false"``, which is truthy)."""
    if not isinstance(value, bool):
        raise ConfigError(f"expected true/false, got {brief(value)}", path=name)


def check_str(name: str, value: object, *, nonempty: bool = False) -> None:
    """A string (with ``nonempty``: one with more than white space: a topic, a folder)."""
    if not isinstance(value, str):
        raise ConfigError(f"expected a string, got {brief(value)}", path=name)
    if nonempty and not value.strip():
        raise ConfigError("expected a name, got an empty string", path=name)


def check_choice(name: str, value: object, choices: Iterable[object]) -> None:
    """One of ``choices`` (a ``Literal`` field's values).

    >>> check_choice("kind", "kalman", ("none", "paper", "improved"))
    Traceback (most recent call last):
    ...
    trailnav.errors.ConfigError: kind: 'kalman' is not one of ['none', 'paper', 'improved']
    """
    options = list(choices)
    if value not in options:
        raise ConfigError(f"{brief(value)} is not one of {options}", path=name)


def check_pair(
    name: str,
    value: object,
    lo: float | None = None,
    hi: float | None = None,
    *,
    integer: bool = False,
) -> None:
    """A ``(min, max)`` pair of finite numbers (integers with ``integer``), ordered and bounded.

    ``lo <= min <= max <= hi``, where the bounds are given.

    >>> check_pair("blob_duration_s", (1.0, 0.5), lo=0)
    Traceback (most recent call last):
    ...
    trailnav.errors.ConfigError: blob_duration_s: expected (min, max) with 0 <= min <= max, ...
    """
    number = _is_int if integer else _is_real
    ok = False
    if isinstance(value, tuple | list) and len(value) == 2 and all(number(v) for v in value):
        a, b = float(value[0]), float(value[1])
        ok = math.isfinite(a) and math.isfinite(b) and a <= b
        ok = ok and _within(a, lo, None, False, False) and _within(b, None, hi, False, False)
    if not ok:
        kind = "integers " if integer else ""
        low = f"{lo:g} <= " if lo is not None else ""
        high = f" <= {hi:g}" if hi is not None else ""
        raise ConfigError(
            f"expected (min, max) {kind}with {low}min <= max{high}, got {brief(value)}", path=name
        )


def check_instance(name: str, value: object, cls: type) -> None:
    """A nested config of type ``cls`` (not a mapping: build those with :func:`from_dict`)."""
    if not isinstance(value, cls):
        raise ConfigError(
            f"expected a {cls.__name__}, got {type(value).__name__} {brief(value)}"
            + (
                "; build nested configs from mappings with from_dict"
                if isinstance(value, dict)
                else ""
            ),
            path=name,
        )


def check_fields(cfg: object, check: Callable[[str, Any], None], *names: str) -> None:
    """Apply ``check(name, value)`` to each named field of ``cfg``."""
    for name in names:
        check(name, getattr(cfg, name))
