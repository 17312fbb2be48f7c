"""Command-line arguments shared by the subcommands, checked before any work starts.

The flags that set a config field are generated from the field's declaration
(:func:`~trailnav.config.params.param`): :class:`FieldFlags` adds them to a parser with the
field's help, unit, range and default, converts their values to the field's type, and sets the
fields through the config's own checks (:meth:`FieldFlags.apply`), so a value out of range is
refused with the field's message, named by the flag (exit code 1)::

    trailnav ros: error: --no-frame-timeout: expected a finite number in [0.05, 5] s, got 9.0

The config class is found when a flag's help is shown or its value parsed, not when the parser
is built: building every subcommand's parser imports no simulator. A value that is not of the
field's type (``--hz fast``) or not one of its choices is a usage error (exit code 2).

The ``argparse`` types (:func:`positive_int`, :func:`input_side_px`) make a bad value a usage
error (exit code 2) naming the flag; :func:`check_output_file` and :func:`check_output_dir`
raise :class:`~trailnav.errors.ConfigError` (exit code 1) when an output cannot be written
there, so that a long evaluation or training does not end in a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import tempfile
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from trailnav.config.params import FieldInfo, field_info, with_values
from trailnav.errors import ConfigError

__all__ = [
    "IMAGE_SUFFIXES",
    "MAX_INPUT_SIDE_PX",
    "FieldFlag",
    "FieldFlags",
    "check_output_dir",
    "check_output_file",
    "field_flags_of",
    "float_in",
    "input_side_px",
    "nonnegative_int",
    "positive_int",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
MAX_INPUT_SIDE_PX = 2048  # a model input side; trailnav's models run at 320x240 to 640x480


def _int_at_least(text: str, lo: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= {lo}, got {text!r}") from None
    if value < lo:
        raise argparse.ArgumentTypeError(f"expected an integer >= {lo}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An ``argparse`` type: an integer >= 1."""
    return _int_at_least(text, 1)


def nonnegative_int(text: str) -> int:
    """An ``argparse`` type: an integer >= 0."""
    return _int_at_least(text, 0)


def float_in(lo: float, hi: float, what: str) -> typing.Callable[[str], float]:
    """An ``argparse`` type: a number in ``[lo, hi]``, named ``what`` in its error."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected {what} in [{lo:g}, {hi:g}], got {text!r}")
        return value

    return parse


def input_side_px(text: str) -> int:
    """An ``argparse`` type: a model input side, a multiple of 8 from 8 to MAX_INPUT_SIDE_PX."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of pixels, got {text!r}") from None
    if not 8 <= value <= MAX_INPUT_SIDE_PX or value % 8:
        raise argparse.ArgumentTypeError(
            f"expected a multiple of 8 from 8 to {MAX_INPUT_SIDE_PX} pixels, got {value}"
        )
    return value


def _check_folder(folder: Path, flag: str, path: Path) -> None:
    """Check that ``folder`` exists or can be created and that a file can be made there.

    Nothing is left behind: the check writes a temporary file in the nearest folder that
    exists (``folder`` or a parent of it).
    """
    existing = next((p for p in (folder, *folder.parents) if p.exists()), Path.cwd())
    if not existing.is_dir():
        raise ConfigError(f"{flag} {path}: {existing} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as err:
        raise ConfigError(
            f"{flag} {path}: cannot create or write in {folder} ({err.strerror or err})"
        ) from err


def check_output_file(path: Path, flag: str, suffixes: Sequence[str] | None = None) -> None:
    """Raise ConfigError unless file ``path`` (given as ``flag``) can be written.

    Args:
        path: the output file; its folder may be missing (the writer creates it).
        flag: the command-line flag, named in the error (``--json``).
        suffixes: the accepted extensions (lower case, with the dot), e.g. IMAGE_SUFFIXES.
    """
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ConfigError(
            f"{flag} {path}: unknown extension {path.suffix or '(none)'!r}; "
            f"expected one of {', '.join(suffixes)}"
        )
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder; expected a file name")
    _check_folder(path.parent, flag, path)


def check_output_dir(path: Path, flag: str) -> None:
    """Raise ConfigError unless folder ``path`` (given as ``flag``) can be created and written."""
    _check_folder(path, flag, path)


C = TypeVar("C")


@dataclass(frozen=True)
class FieldFlag:
    """A flag that sets one config field, the field named by its dotted ``path``.

    Attributes:
        flag: the option, ``--no-frame-timeout``.
        path: the field in the command's config class, ``no_frame_timeout_s`` or
            ``loop.latency_s``.
        nargs: as argparse's: None (one value), ``"+"`` (a tuple field), 2 (a ``(min, max)``
            pair) or 0 (a switch that sets a bool field true).
        one: the flag gives one element of a tuple field (``--speed 0.6`` -> ``(0.6,)``).
        default: the command's own default (None: the config's, from ``--config`` or its
            defaults).
        note: text put before the field's help (``pipeline / ros / ros2: ``).
        metavar: as argparse's.
    """

    flag: str
    path: str
    nargs: int | str | None = None
    one: bool = False
    default: Any = None
    note: str = ""
    metavar: str | tuple[str, ...] | None = None

    @property
    def dest(self) -> str:
        """The attribute of the parsed arguments: ``--max-frame-age`` -> ``max_frame_age``."""
        return self.flag.lstrip("-").replace("-", "_")


def _convert(kind: Any, text: str) -> Any:
    if kind is float:
        return float(text)
    if kind is int:
        return int(text)
    return text


class _FieldAction(argparse.Action):
    """Parses one :class:`FieldFlag`; its help comes from the field, looked up when shown."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        self.spec: FieldFlag = kwargs.pop("spec")
        self.flags: FieldFlags = kwargs.pop("flags")
        super().__init__(option_strings, dest, **kwargs)

    @property
    def help(self) -> str:
        return self.flags.help_text(self.spec).replace("%", "%%")

    @help.setter
    def help(self, _value: str | None) -> None:  # argparse sets it; the field gives it
        pass

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        if self.spec.nargs == 0:
            setattr(namespace, self.dest, True)
            return
        info = self.flags.field(self.spec)
        texts = values if isinstance(values, list) else [values]
        try:
            converted = [_convert(info.kind, t) for t in texts]
        except ValueError:
            what = {float: "a number", int: "an integer"}.get(info.kind, "a value")
            parser.error(f"argument {self.spec.flag}: expected {what}, got {' '.join(texts)!r}")
        choices = info.choices
        for v in converted:
            if choices is not None and v not in choices:
                parser.error(
                    f"argument {self.spec.flag}: invalid choice: {v!r} (choose from "
                    f"{', '.join(map(str, choices))})"
                )
        setattr(namespace, self.dest, converted if isinstance(values, list) else converted[0])


class FieldFlags:
    """The flags of one command that set fields of one config class, made from the fields.

    Args:
        config: the config class, or where to import it from, ``"module:Class"`` (imported when
            a flag's help is shown or its value is parsed, so that building the parser imports
            nothing heavy).
        flags: the flags, each naming its field.

    Example:
        >>> from trailnav.ros.config import NodeConfig
        >>> flags = FieldFlags(NodeConfig, FieldFlag("--timeout", "no_frame_timeout_s"))
        >>> parser = argparse.ArgumentParser()
        >>> flags.add_to(parser)
        >>> args = parser.parse_args(["--timeout", "9"])
        >>> flags.apply(NodeConfig(), args)
        Traceback (most recent call last):
        ...
        trailnav.errors.ConfigError: --timeout: expected a finite number in [0.05, 5] s, got 9.0...
    """

    def __init__(self, config: type | str, *flags: FieldFlag) -> None:
        self._config = config
        self.flags = flags

    def config_class(self) -> type:
        """The config class whose fields the flags set."""
        if isinstance(self._config, str):
            module, name = self._config.split(":")
            self._config = typing.cast(type, getattr(importlib.import_module(module), name))
        return self._config

    def field(self, spec: FieldFlag) -> FieldInfo:
        """The field that ``spec`` sets."""
        return field_info(self.config_class(), spec.path)

    def help_text(self, spec: FieldFlag) -> str:
        """The flag's help: the field's help, then its unit, range, choices and default."""
        info = self.field(spec)
        p = info.param
        text = p.help if p is not None else spec.path
        extra = []
        if p is not None and p.describe():
            extra.append(p.describe())
        elif p is not None and p.unit:
            extra.append(p.unit)
        if info.choices is not None:
            extra.append("one of " + ", ".join(map(str, info.choices)))
        default = spec.default if spec.default is not None else info.default
        if isinstance(default, tuple | list):
            default = " ".join(map(str, default))
        if default not in (None, "", ()) and spec.nargs != 0:
            extra.append(f"default {default}")
        return spec.note + text + (f" ({'; '.join(extra)})" if extra else "")

    def add_to(self, parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
        """Add every flag to ``parser`` (or an argument group)."""
        for spec in self.flags:
            parser.add_argument(
                spec.flag,
                action=_FieldAction,
                nargs=spec.nargs,
                default=spec.default,
                metavar=spec.metavar,
                help="",
                spec=spec,
                flags=self,
            )

    def labels(self) -> dict[str, str]:
        """Field path -> the flag that sets it (what an error names)."""
        return {spec.path: spec.flag for spec in self.flags}

    def values(self, args: argparse.Namespace) -> dict[str, Any]:
        """Field path -> value of the flags given (or with a default of the command's)."""
        out: dict[str, Any] = {}
        for spec in self.flags:
            value = getattr(args, spec.dest, None)
            if value is None:
                continue
            if spec.one:
                value = (value,)
            elif isinstance(value, list | tuple):
                value = tuple(value)
            out[spec.path] = value
        return out

    def apply(self, cfg: C, args: argparse.Namespace) -> C:
        """``cfg`` with the flags' values, through its checks; errors name the flag."""
        return typing.cast(C, with_values(cfg, self.values(args), self.labels()))


def field_flags_of(parser: argparse.ArgumentParser) -> list[tuple[str, FieldFlags, FieldFlag]]:
    """Every flag made by :class:`FieldFlags` in ``parser`` and its subcommands' parsers.

    Each with the ``prog`` of the parser that has it (``trailnav sim``).
    """
    out: list[tuple[str, FieldFlags, FieldFlag]] = []
    for action in parser._actions:
        if isinstance(action, _FieldAction):
            out.append((parser.prog, action.flags, action.spec))
        elif isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                out.extend(field_flags_of(sub))
    return out
