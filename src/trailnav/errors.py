"""Exception hierarchy: one type per subpackage, all deriving from :class:`TrailnavError`."""

from __future__ import annotations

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
    """A configuration value or file is invalid."""


class CameraError(TrailnavError, ValueError):
    """Camera parameters are missing, NaN or physically impossible."""


class GeometryError(TrailnavError, ValueError):
    """A class map given to the trail geometry has the wrong dtype, shape or values."""


class SimError(TrailnavError):
    """The simulator was asked for something it cannot do."""
