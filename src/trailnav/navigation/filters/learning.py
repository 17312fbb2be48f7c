"""Learning only (``filter.kind: none``): the segmentation's path, frame by frame, no memory.

The baseline the paper compares its compensation with: each frame's polynomial fit and yaw,
computed exactly as :class:`~trailnav.navigation.filters.compensation.PaperCompensation`
computes them, but not blended with earlier frames, so the two compare fairly. No trail in a
frame, no estimate.
"""

from __future__ import annotations

from trailnav.config import FilterConfig, GeometryConfig, PixelGeometryConfig
from trailnav.navigation.filters.compensation import PaperCompensation
from trailnav.navigation.filters.registry import register_filter

__all__ = ["PerFramePath"]


@register_filter("none")
class PerFramePath(PaperCompensation):
    """Learning only: the paper's per-frame fit and yaw without temporal blending.

    The outputs are defined exactly as in :class:`PaperCompensation`, so the two compare fairly.
    """

    def __init__(
        self,
        cfg: FilterConfig,
        geometry: GeometryConfig | None = None,
        *,
        pixel: PixelGeometryConfig | None = None,
    ) -> None:
        super().__init__(cfg, geometry, blend=False, pixel=pixel)
