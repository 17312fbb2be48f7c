"""Exception hierarchy: one type per subpackage, all deriving from :class:`TrailnavError`."""

from __future__ import annotations

from os import PathLike

__all__ = [
    "CameraError",
    "ConfigError",
    "GeometryError",
    "SimError",
    "TrailnavError",
]


class TrailnavError(Exception):
    """Base class of every error trailnav raises on purpose."""


class ConfigError(TrailnavError, ValueError):
    """A configuration value or file is invalid.

    An error about one field carries its dotted ``path`` (relative to the dataclass that
    raised it) and the ``reason``, and, once a loader has added it, the ``file`` it was read
    from; the message is ``"{file}: {path}: {reason}"`` without the empty parts. The loader
    that builds the field's parent calls :meth:`within` to name the full path.

    >>> err = ConfigError("expected a finite number >= 0, got -1", path="latency_s")
    >>> str(err.within("filter.improved").in_file("nav.yaml"))
    'nav.yaml: filter.improved.latency_s: expected a finite number >= 0, got -1'

    Attributes:
        reason: what is wrong (the message without the file and the path).
        path: the field's dotted path ("" when the error is not about one field).
        file: the configuration file the value came from ("" when none).
    """

    def __init__(self, reason: str, *, path: str = "", file: str = "") -> None:
        super().__init__(": ".join(part for part in (file, path, reason) if part))
        self.reason = reason
        self.path = path
        self.file = file

    def within(self, parent: str) -> ConfigError:
        """The same error with its path under ``parent``, a dotted path such as ``filter``."""
        path = f"{parent}.{self.path}" if self.path else parent
        return ConfigError(self.reason, path=path, file=self.file)

    def in_file(self, file: str | PathLike[str]) -> ConfigError:
        """The same error, naming the configuration file the value came from."""
        return ConfigError(self.reason, path=self.path, file=str(file))


class CameraError(TrailnavError, ValueError):
    """Camera parameters are missing, NaN or physically impossible."""


class GeometryError(TrailnavError, ValueError):
    """A class map given to the trail geometry has the wrong dtype, shape or values."""


class SimError(TrailnavError):
    """The simulator was asked for something it cannot do."""
