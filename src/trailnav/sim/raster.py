"""The ground raster's shared pieces: Cityscapes label ids, image types and drawing helpers.

What every part of a scene (ground, standing objects, lighting) is built with: the Cityscapes
labelIds the simulator labels with (:data:`CITYSCAPES_IDS`) and the trailnav class of each
(:data:`CITYSCAPES_TO_CLASS`), the image type aliases, seeded random streams (``_rng``), world
polygons in raster pixels for ``cv2.fillPoly`` (``_poly_px``), irregular blobs (``_blob``) and
the raster's extent and cell size around a trail (``_raster_geometry``). The raster's
conventions are described in :mod:`trailnav.sim.scene`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.sim.config import SceneConfig
from trailnav.sim.trail import Trail
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE

__all__ = ["CITYSCAPES_IDS", "CITYSCAPES_TO_CLASS"]


U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)
F32 = npt.NDArray[Any]  # float32 images
F64 = npt.NDArray[np.float64]
RGB = tuple[float, float, float]

# Official Cityscapes labelIds used by the city domain.
CITYSCAPES_IDS = {
    "road": 7,
    "sidewalk": 8,
    "building": 11,
    "wall": 12,
    "fence": 13,
    "pole": 17,
    "traffic sign": 20,
    "vegetation": 21,
    "terrain": 22,
    "sky": 23,
    "person": 24,
    "car": 26,
}
# labelId -> trailnav class (road and sidewalk traversable, sky sky, the rest untraversable).
CITYSCAPES_TO_CLASS = np.full(256, UNTRAVERSABLE, np.uint8)
CITYSCAPES_TO_CLASS[[7, 8]] = TRAVERSABLE
CITYSCAPES_TO_CLASS[23] = SKY
CITYSCAPES_TO_CLASS.setflags(write=False)


def _rng(seed: int, *stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, *stream])


def _poly_px(scene_geo: tuple[float, float, float], pts: F64) -> npt.NDArray[np.int32]:
    """World polygon (N, 2) -> int32 raster polygon in 1/8 px (for fillPoly shift=3)."""
    x0, y1, res = scene_geo
    c = (pts[:, 0] - x0) / res - 0.5
    r = (y1 - pts[:, 1]) / res - 0.5
    return np.round(np.stack([c, r], 1) * 8.0).astype(np.int32)


def _blob(
    rng: np.random.Generator,
    cx: float,
    cy: float,
    rx: float,
    ry: float,
    angle: float,
    n: int = 18,
    rough: float = 0.25,
) -> F64:
    """An irregular closed blob (n, 2) around (cx, cy) with radii rx, ry rotated by angle."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    k = np.arange(1, 4)
    ph = rng.uniform(0, 2 * math.pi, 3)
    amp = rng.uniform(0, rough, 3) / k
    rad = 1.0 + np.sum(amp[:, None] * np.sin(k[:, None] * t[None, :] + ph[:, None]), 0)
    x, y = rx * rad * np.cos(t), ry * rad * np.sin(t)
    ca, sa = math.cos(angle), math.sin(angle)
    return np.stack([cx + ca * x - sa * y, cy + sa * x + ca * y], 1)


def _raster_geometry(
    trail: Trail, cfg: SceneConfig, extra: tuple[F64, ...] = ()
) -> tuple[float, float, float, int, int]:
    """The ground raster around ``trail`` and the ``extra`` polygons (a fork's branches).

    Returns ``(x0, y1, res, h, w)``; the extra polygons get up to 3 m of margin.
    """
    xmin, ymin, xmax, ymax = trail.bounds(cfg.margin_m)
    pad = min(cfg.margin_m, 3.0)
    for poly in extra:
        lo, hi = poly.min(0) - pad, poly.max(0) + pad
        xmin, ymin = min(xmin, float(lo[0])), min(ymin, float(lo[1]))
        xmax, ymax = max(xmax, float(hi[0])), max(ymax, float(hi[1]))
    res = cfg.resolution_m_px
    area = (xmax - xmin) * (ymax - ymin)
    if area / res**2 > cfg.max_raster_px:
        res = math.sqrt(area / cfg.max_raster_px)
    res = max(res, max(xmax - xmin, ymax - ymin) / 30000.0)  # OpenCV remap limit
    w = math.ceil((xmax - xmin) / res)
    h = math.ceil((ymax - ymin) / res)
    return xmin, ymax, res, h, w
