"""Procedural and photographic textures for the simulator.

Photographs come from scikit-image's bundled data (``skimage.data.grass``, ``gravel``,
``brick``: greyscale, 512x512, no download). They are used as fine detail (luminance modulation
near the camera) and, colourised, for sprites. Procedural textures are multi-octave value noise
made with ``cv2.resize``. Anything that does not depend on a scene's random draw is cached
(``functools.lru_cache``) and returned read-only.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError

__all__ = [
    "PHOTOS",
    "TiledTexture",
    "cloud_texture",
    "colorize",
    "detail_pair",
    "detail_tile",
    "jitter_rgb",
    "photo",
    "tileable_noise",
    "value_noise",
]

F32 = npt.NDArray[Any]  # float32 images
U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)
PHOTOS = ("grass", "gravel", "brick")


@lru_cache(maxsize=4)
def photo(name: str) -> F32:
    """A scikit-image photograph as float32 (512, 512) in [0, 1], read-only.

    Raises:
        SimError: for an unknown name.
    """
    if name not in PHOTOS:
        raise SimError(f"textures.photo: unknown photo {name!r}; choose one of {list(PHOTOS)}")
    from skimage import data  # local: only the simulator's RGB path needs scikit-image

    img = np.asarray(getattr(data, name)(), dtype=np.float32) / 255.0
    if img.ndim == 3:
        img = img.mean(axis=2)
    img.setflags(write=False)
    return img


def value_noise(
    rng: np.random.Generator,
    shape: tuple[int, int],
    scale_px: float,
    octaves: int = 3,
    persistence: float = 0.5,
) -> F32:
    """Multi-octave value noise in [0, 1] (not tileable).

    Args:
        rng: random generator.
        shape: (H, W) of the output.
        scale_px: size of the coarsest features in pixels.
        octaves: number of octaves, each half the size of the previous.
        persistence: amplitude ratio between consecutive octaves.
    """
    h, w = shape
    out = np.zeros((h, w), np.float32)
    amp, total, scale = 1.0, 0.0, float(scale_px)
    for _ in range(octaves):
        gh = max(math.ceil(h / scale) + 2, 2)
        gw = max(math.ceil(w / scale) + 2, 2)
        grid = rng.random((gh, gw), dtype=np.float32)
        up = cv2.resize(grid, (int(gw * scale), int(gh * scale)), interpolation=cv2.INTER_CUBIC)
        out += amp * up[:h, :w]
        total += amp
        amp *= persistence
        scale = max(scale / 2.0, 1.0)
    out /= total
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-6)


@lru_cache(maxsize=32)
def tileable_noise(size_px: int, cells: int, octaves: int, seed: int) -> F32:
    """Tileable multi-octave value noise (size_px, size_px) in [0, 1], read-only.

    Args:
        size_px: side of the square tile.
        cells: number of coarsest noise cells across the tile.
        octaves: octaves, each with twice the cells.
        seed: random seed.
    """
    rng = np.random.default_rng([seed, 0x70153])
    out = np.zeros((size_px, size_px), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        n = cells * 2**o
        grid = rng.random((n, n), dtype=np.float32)
        # wrap-pad so cubic interpolation continues across the seam, then crop one period
        pad = np.pad(grid, 2, mode="wrap")
        cell = size_px / n
        up = cv2.resize(
            pad, (round((n + 4) * cell), round((n + 4) * cell)), interpolation=cv2.INTER_CUBIC
        )
        off = round(2 * cell - cell / 2)
        out += amp * up[off : off + size_px, off : off + size_px]
        total += amp
        amp *= 0.5
    out /= total
    lo, hi = float(out.min()), float(out.max())
    out = (out - lo) / max(hi - lo, 1e-6)
    out.setflags(write=False)
    return out


def _mirror_tile(img: F32) -> F32:
    """A seamless tile (2H, 2W) made of the image and its mirror images."""
    top = np.concatenate([img, img[:, ::-1]], 1)
    return np.concatenate([top, top[::-1]], 0)


DETAIL_M_PX = 0.002  # ground detail resolution
_LEVEL_CONTRAST = (1.0, 0.75, 0.5, 0.3)
_DETAIL_TILE_PX = 416  # one period of every detail texture (0.83 m; halves exactly 4 times)


@lru_cache(maxsize=16)
def detail_tile(name: str, contrast: float = 1.0) -> U8:
    """Fine luminance detail for the ground, uint8 centred on 128, seamless, read-only.

    ``name`` is a photo ("grass", "gravel", "brick") or "dirt" (procedural). The tile is
    ``_DETAIL_TILE_PX`` square at ``DETAIL_M_PX`` metres per pixel (gravel stones about 1.5 cm,
    bricks about 10 cm wide). The low frequencies are removed (they come from the coarse ground
    raster), so multiplying an image by ``tile / 128`` adds texture without changing its mean
    colour.
    """
    p = _DETAIL_TILE_PX
    if name == "dirt":
        base = tileable_noise(512, 24, 4, seed=11).astype(np.float32)
        grit = tileable_noise(512, 128, 2, seed=12).astype(np.float32)
        img = cv2.resize(0.6 * base + 0.4 * grit, (p, p), interpolation=cv2.INTER_AREA)
    elif name == "brick":  # the photo is about 2 mm per pixel already
        img = _mirror_tile(np.ascontiguousarray(photo(name)[: p // 2, : p // 2]))
    else:  # grass and gravel photos: about 0.8 mm per pixel
        img = cv2.resize(_mirror_tile(photo(name)), (p, p), interpolation=cv2.INTER_AREA)
    pad = 72
    low = cv2.GaussianBlur(np.pad(img, pad, mode="wrap"), (0, 0), 24.0)[pad:-pad, pad:-pad]
    hp = img - low
    hp = hp / max(float(hp.std()), 1e-6)
    out = np.clip(128.0 + 34.0 * contrast * hp, 0, 255).astype(np.uint8)
    out.setflags(write=False)
    return out


def jitter_rgb(
    rgb: tuple[float, float, float],
    rng: np.random.Generator,
    hue_deg: float = 10.0,
    sat: float = 0.15,
    val: float = 0.15,
) -> tuple[float, float, float]:
    """A colour (0-255 floats) with random hue, saturation and value changes."""
    h, s, v = colorsys.rgb_to_hsv(*(c / 255.0 for c in rgb))
    h = (h + rng.uniform(-hue_deg, hue_deg) / 360.0) % 1.0
    s = float(np.clip(s * (1.0 + rng.uniform(-sat, sat)), 0.0, 1.0))
    v = float(np.clip(v * (1.0 + rng.uniform(-val, val)), 0.0, 1.0))
    r, g, b = colorsys.hsv_to_rgb(h, s, v)
    return r * 255.0, g * 255.0, b * 255.0


def colorize(
    t: F32, dark_rgb: tuple[float, float, float], light_rgb: tuple[float, float, float]
) -> F32:
    """Map a field in [0, 1] (H, W) to colours (H, W, 3) float32 between two RGB colours."""
    d = np.asarray(dark_rgb, np.float32)
    l_ = np.asarray(light_rgb, np.float32)
    return d[None, None, :] + t[..., None] * (l_ - d)[None, None, :]


@dataclass(frozen=True, eq=False)
class TiledTexture:
    """A periodic texture pre-tiled over a square so that warps never need ``BORDER_WRAP``.

    World point ``(x, y)`` maps to pixel ``col = (x - ox) / m_px + offset_px``,
    ``row = -(y - oy) / m_px + offset_px`` where ``(ox, oy)`` is any multiple of ``period_m``
    (pick the one nearest the camera); everything within ``coverage_m`` of it is inside.
    Beyond the image a constant border is used (OpenCV's slow path for out-of-range pixels is
    only taken by ``BORDER_WRAP`` / ``BORDER_REFLECT``, so this keeps warps fast).
    """

    image: U8
    m_px: float
    period_m: float
    offset_px: int
    coverage_m: float

    def origin_near(self, x: float, y: float) -> tuple[float, float]:
        """The tiling origin nearest the world point (x, y)."""
        p = self.period_m
        return round(x / p) * p, round(y / p) * p

    def map_from_world(self, x: float, y: float) -> npt.NDArray[np.float64]:
        """Homography (3, 3) world (x, y, 1) -> texture pixel, tiled around (x, y)."""
        ox, oy = self.origin_near(x, y)
        m, o = self.m_px, self.offset_px
        return np.array([[1.0 / m, 0.0, o - ox / m], [0.0, -1.0 / m, o + oy / m], [0, 0, 1.0]])


def _pretile(tile: U8, m_px: float, coverage_m: float) -> TiledTexture:
    p = tile.shape[0]
    period = p * m_px
    k = math.ceil(coverage_m / period + 0.5)
    reps = (2 * k + 1, 2 * k + 1) + (1,) * (tile.ndim - 2)
    big = np.ascontiguousarray(np.tile(tile, reps))
    big.setflags(write=False)
    return TiledTexture(big, m_px, period, k * p, coverage_m)


@lru_cache(maxsize=3)
def detail_pair(
    trav: tuple[str, float], untrav: tuple[str, float], coverage_m: float = 6.0, levels: int = 4
) -> tuple[TiledTexture, ...]:
    """Two ground details in one pre-tiled texture (one warp renders both), as a pyramid.

    Channels: 0 and 2 the traversable surface's detail, 1 and 3 the untraversable ground's
    (OpenCV warps 4-channel images faster than 2-channel ones). Level ``k`` has
    ``DETAIL_M_PX * 2**k`` metres per pixel and the same period, so farther image rows sample a
    coarser level (less aliasing, fewer cache misses). Level ``k`` covers
    ``min(coverage_m, 2 * 2**k)`` metres around its origin (fine levels are only sampled near).

    Args:
        trav: (name, contrast) of the traversable surface's detail.
        untrav: (name, contrast) of the untraversable ground's detail.
        coverage_m: radius around the tiling origin that the coarser levels cover.
        levels: pyramid levels.
    """
    a, b = detail_tile(*trav), detail_tile(*untrav)
    quad: npt.NDArray[Any] = np.dstack([a, b, a, b]).astype(np.float32)
    out = []
    for k in range(levels):
        # coarser levels (farther away) get less contrast: the detail fades with distance
        c = _LEVEL_CONTRAST[min(k, len(_LEVEL_CONTRAST) - 1)]
        lev = np.clip(128.0 + (quad - 128.0) * c, 0, 255).astype(np.uint8)
        out.append(_pretile(lev, DETAIL_M_PX * 2**k, min(coverage_m, 2.0 * 2**k)))
        p = quad.shape[0] // 2
        quad = cv2.resize(quad, (p, p), interpolation=cv2.INTER_AREA)
    return tuple(out)


@lru_cache(maxsize=8)
def cloud_texture(seed: int, tile_m: float = 2500.0, coverage_m: float = 12000.0) -> TiledTexture:
    """Cloud density (uint8) on a horizontal layer, pre-tiled over ``coverage_m``."""
    n = tileable_noise(128, 4, 5, seed=seed)
    tile = (np.clip(n, 0, 1) * 255).astype(np.uint8)
    return _pretile(tile, tile_m / 128.0, coverage_m)
