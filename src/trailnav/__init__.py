"""trailnav: vision-based trail following for small legged robots."""

from trailnav.types import (
    Frame,
    PathEstimate,
    SegmentationResult,
    TrailObservation,
    VelocityCommand,
)

__version__ = "0.1.0"

__all__ = [
    "Frame",
    "PathEstimate",
    "SegmentationResult",
    "TrailObservation",
    "VelocityCommand",
    "__version__",
]
