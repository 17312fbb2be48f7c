"""The data subpackage's exception type."""

from __future__ import annotations

from trailnav.errors import TrailnavError

__all__ = ["DatasetError"]


class DatasetError(TrailnavError, ValueError):
    """A dataset file is missing, undecodable or not in the expected format (the file is named)."""
