"""Checks of command-line arguments shared by the subcommands, before any work starts.

The ``argparse`` types (:func:`positive_int`, :func:`input_side_px`) make a bad value a usage
error (exit code 2) naming the flag; :func:`check_output_file` and :func:`check_output_dir`
raise :class:`~trailnav.errors.ConfigError` (exit code 1) when an output cannot be written
there, so that a long evaluation or training does not end in a traceback.
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path

from trailnav.errors import ConfigError

__all__ = [
    "IMAGE_SUFFIXES",
    "MAX_INPUT_SIDE_PX",
    "check_output_dir",
    "check_output_file",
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
