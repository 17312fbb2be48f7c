"""The segmentation subpackage's exception type."""

from __future__ import annotations

from trailnav.errors import TrailnavError

__all__ = ["ModelError"]


class ModelError(TrailnavError, ValueError):
    """A model name, model file or model input is invalid (the message names it and says why)."""
