"""Sprites: the standing objects of a scene and their procedural pictures.

An :class:`Occluder` is an upright textured quad on the ground (a bush, tree, rock, bench,
parked car, pole, or a stretch of city facade). Its sprite is drawn from its own random
stream: a part map (body, trunk or legs or wheels, windows) decides the alpha mask, which the
renderer uses for both the drawn and the labelled pixels, and the colours follow from the part
map (foliage from a grass photograph, rock from gravel, wood, car paint). Label-only scenes
build the alpha mask on first use only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from trailnav.errors import SimError
from trailnav.sim import textures as tx
from trailnav.sim.raster import F32, RGB, U8, _blob, _rng

__all__ = ["Occluder"]


@dataclass(frozen=True, eq=False)
class Occluder:
    """An upright textured quad standing on the ground.

    A billboard (``wall_yaw_rad`` None) turns to face the camera about the vertical axis; a wall
    keeps its orientation (city facades). The sprite's alpha decides both the drawn pixels and
    the labelled ones; it is generated on first use (label-only scenes stay cheap to build) from
    the same random stream whether or not the scene has colours.

    Attributes:
        kind: "bush", "tree", "rock", "bench", "car", "pole", "building".
        x_m, y_m: world position of the bottom centre.
        width_m, height_m: size of the quad.
        cityscapes_id: the Cityscapes labelId of the object.
        sprite_shape: (h, w) of the sprite in pixels.
        wall_yaw_rad: direction of the quad's width axis (from its left end to its right end as
            seen from the street), or None for a billboard.
        base_z_m: height of the bottom edge above the ground.
        rgb: (h, w, 3) uint8 sprite colours, or None for label-only scenes.
        seed, index: the random stream of the sprite's shape.
    """

    kind: str
    x_m: float
    y_m: float
    width_m: float
    height_m: float
    cityscapes_id: int
    sprite_shape: tuple[int, int]
    wall_yaw_rad: float | None = None
    base_z_m: float = 0.0
    rgb: U8 | None = None
    seed: int = 0
    index: int = 0
    _alpha: U8 | None = field(default=None, repr=False)

    @classmethod
    def make(
        cls,
        kind: str,
        x_m: float,
        y_m: float,
        width_m: float,
        height_m: float,
        seed: int = 0,
        index: int = 0,
        rgb: bool = False,
    ) -> Occluder:
        """A procedural object ("bush", "tree", "rock", "bench", "car", "pole") at (x, y).

        Raises:
            SimError: for an unknown kind or a non-positive size.
        """
        if kind not in _SPRITE_KINDS:
            raise SimError(f"Occluder.kind: {kind!r} is not one of {list(_SPRITE_KINDS)}")
        if not (width_m > 0 and height_m > 0):
            raise SimError(f"Occluder.width_m/height_m: must be > 0, got {width_m}, {height_m}")
        return _make_occluder(
            kind, x_m, y_m, width_m, height_m, seed, index, rgb, _SPRITE_KINDS[kind]
        )

    @property
    def alpha(self) -> U8:
        """(h, w) uint8 sprite mask, 0 or 255."""
        if self._alpha is None:
            if self.kind == "building":
                a = np.full(self.sprite_shape, 255, np.uint8)
            else:
                parts = _sprite_parts(
                    self.kind, self.width_m, self.height_m, _rng(self.seed, 31, self.index)
                )
                a = np.where(parts > 0, 255, 0).astype(np.uint8)
            object.__setattr__(self, "_alpha", a)
        assert self._alpha is not None
        return self._alpha


def _sprite_shape(w_m: float, h_m: float, max_px: int = 256) -> tuple[int, int]:
    ppm = min(120.0, max_px / max(w_m, h_m))
    return max(round(h_m * ppm), 4), max(round(w_m * ppm), 4)


def _sprite_parts(kind: str, w_m: float, h_m: float, rng: np.random.Generator) -> U8:
    """Part map of a sprite (0 empty, 1 main body, 2 trunk / legs / wheels, 3 windows)."""
    sh, sw = _sprite_shape(w_m, h_m)
    p = np.zeros((sh, sw), np.uint8)
    if kind == "bush":
        n = int(rng.integers(7, 15))
        for _ in range(n):
            rx = rng.uniform(0.18, 0.35) * sw
            ry = rng.uniform(0.25, 0.45) * sh
            cx = rng.uniform(rx, sw - rx)
            cy = rng.uniform(max(ry, 0.35 * sh), sh - ry * 0.6)
            cv2.ellipse(p, (int(cx), int(cy)), (int(rx), int(ry)), 0, 0, 360, 1, -1)
        cv2.ellipse(p, (sw // 2, sh - 1), (int(sw * 0.47), int(sh * 0.35)), 0, 180, 360, 1, -1)
    elif kind == "tree":
        canopy_base = rng.uniform(0.35, 0.6) * sh
        tw = max(int(rng.uniform(0.05, 0.11) * sw), 2)
        cxm = sw // 2 + int(rng.uniform(-0.05, 0.05) * sw)
        trunk = np.array(
            [
                [cxm - tw, sh],
                [cxm + tw, sh],
                [cxm + int(0.6 * tw), int(canopy_base * 0.7)],
                [cxm - int(0.6 * tw), int(canopy_base * 0.7)],
            ],
            np.int32,
        )
        cv2.fillPoly(p, [trunk], 2)
        if rng.random() < 0.25:  # conifer
            for k in range(4):
                y0 = int(canopy_base * 1.15 - k * 0.22 * canopy_base)
                half = int((0.48 - 0.09 * k) * sw)
                tri = np.array(
                    [[cxm - half, y0], [cxm + half, y0], [cxm, max(y0 - int(0.45 * sh), 0)]],
                    np.int32,
                )
                cv2.fillPoly(p, [tri], 1)
        else:
            for _ in range(int(rng.integers(8, 16))):
                rx = rng.uniform(0.15, 0.3) * sw
                ry = rng.uniform(0.12, 0.25) * sh
                cx = rng.uniform(rx, sw - rx)
                cy = rng.uniform(ry, max(canopy_base * 1.05 - ry * 0.3, ry + 1))
                cv2.ellipse(p, (int(cx), int(cy)), (int(rx), int(ry)), 0, 0, 360, 1, -1)
    elif kind == "rock":
        poly = _blob(rng, sw / 2, sh * 0.95, sw * 0.48, sh * 0.9, 0.0, n=14, rough=0.2)
        poly[:, 1] = np.minimum(poly[:, 1], sh - 1)
        poly = poly[poly[:, 1] <= sh - 1]
        cv2.fillPoly(p, [np.round(poly).astype(np.int32)], 1)
        p[int(sh * 0.9) :, int(sw * 0.08) : int(sw * 0.92)] = np.maximum(
            p[int(sh * 0.9) :, int(sw * 0.08) : int(sw * 0.92)], 1
        )
    elif kind == "bench":
        seat = int(0.52 * sh)
        for k in range(2):  # seat planks
            y = seat + k * max(sh // 14, 2)
            p[y : y + max(sh // 18, 2), :] = 1
        for k in range(3):  # back rest
            y = int(0.08 * sh) + k * max(sh // 8, 3)
            p[y : y + max(sh // 14, 2), int(0.03 * sw) : int(0.97 * sw)] = 1
        lw = max(sw // 22, 2)
        for x in (int(0.1 * sw), int(0.9 * sw) - lw):
            p[int(0.05 * sh) :, x : x + lw] = 2
    elif kind == "car":
        body = np.array(
            [
                [0, int(0.85 * sh)],
                [0, int(0.5 * sh)],
                [int(0.05 * sw), int(0.4 * sh)],
                [sw - 1 - int(0.05 * sw), int(0.4 * sh)],
                [sw - 1, int(0.5 * sh)],
                [sw - 1, int(0.85 * sh)],
            ],
            np.int32,
        )
        cabin = np.array(
            [
                [int(0.12 * sw), int(0.42 * sh)],
                [int(0.2 * sw), int(0.05 * sh)],
                [int(0.8 * sw), int(0.05 * sh)],
                [int(0.88 * sw), int(0.42 * sh)],
            ],
            np.int32,
        )
        cv2.fillPoly(p, [body, cabin], 1)
        win = np.array(
            [
                [int(0.18 * sw), int(0.38 * sh)],
                [int(0.24 * sw), int(0.1 * sh)],
                [int(0.76 * sw), int(0.1 * sh)],
                [int(0.82 * sw), int(0.38 * sh)],
            ],
            np.int32,
        )
        cv2.fillPoly(p, [win], 3)
        for x in (int(0.06 * sw), int(0.78 * sw)):
            p[int(0.8 * sh) :, x : x + int(0.16 * sw)] = 2
    elif kind == "pole":
        p[:, sw // 2 - max(sw // 8, 1) : sw // 2 + max(sw // 8, 1)] = 2
        p[: max(sh // 40, 2), :] = 1
    elif kind == "building":
        p[:] = 1
    else:  # pragma: no cover - internal
        raise SimError(f"unknown occluder kind {kind!r}")
    return p


def _foliage(rng: np.random.Generator, shape: tuple[int, int], dark: RGB, light: RGB) -> F32:
    g = tx.photo("grass")
    y0, x0 = (int(v) for v in rng.integers(0, 256, 2))
    crop = cv2.resize(g[y0 : y0 + 256, x0 : x0 + 256], (shape[1], shape[0]))
    n = tx.value_noise(rng, shape, max(shape) / 3.0, 2)
    t = np.clip(0.65 * crop + 0.35 * n, 0, 1)
    return tx.colorize(t, dark, light)


def _sprite_rgb(kind: str, parts: U8, rng: np.random.Generator) -> U8:
    sh, sw = parts.shape
    shape = (sh, sw)
    img = np.zeros((sh, sw, 3), np.float32)
    vshade = np.linspace(1.1, 0.75, sh, dtype=np.float32)[:, None, None]
    if kind in ("bush", "tree"):
        autumn = rng.random() < 0.12
        base: RGB = (150, 110, 40) if autumn else (70, 110, 45)
        base = tx.jitter_rgb(base, rng, 18, 0.25, 0.25)
        dark = (base[0] * 0.3, base[1] * 0.35, base[2] * 0.3)
        img[:] = _foliage(rng, shape, dark, base) * vshade
        bark = tx.jitter_rgb((95, 75, 58), rng, 10, 0.2, 0.25)
        n = tx.value_noise(rng, shape, 6, 2)[..., None]
        img[parts == 2] = (np.asarray(bark, np.float32) * (0.7 + 0.5 * n))[parts == 2]
    elif kind == "rock":
        g = tx.photo("gravel")
        t = cv2.resize(g[:128, :128], (sw, sh))
        base = tx.jitter_rgb((140, 136, 128), rng, 20, 0.3, 0.2)
        img[:] = tx.colorize(t, (base[0] * 0.5, base[1] * 0.5, base[2] * 0.5), base) * vshade
    elif kind == "bench":
        wood = tx.jitter_rgb((130, 90, 55), rng, 12, 0.25, 0.25)
        n = tx.value_noise(rng, (sh, max(sw // 8, 2)), 3, 2)
        n = cv2.resize(n, (sw, sh))[..., None]
        img[:] = np.asarray(wood, np.float32) * (0.75 + 0.4 * n)
        img[parts == 2] = (45, 45, 48)
    elif kind == "car":
        paint = tx.jitter_rgb(
            [(180, 30, 30), (30, 60, 150), (200, 200, 205), (30, 30, 32), (120, 125, 130)][
                int(rng.integers(0, 5))
            ],
            rng,
            8,
            0.2,
            0.15,
        )
        img[:] = np.asarray(paint, np.float32) * vshade
        img[parts == 2] = (25, 25, 25)
        img[parts == 3] = (60, 70, 85)
    elif kind == "pole":
        img[:] = tx.jitter_rgb((110, 112, 115), rng, 5, 0.2, 0.3)
    img *= rng.uniform(0.85, 1.15)
    return np.clip(img, 0, 255).astype(np.uint8)


def _make_occluder(
    kind: str,
    x: float,
    y: float,
    w: float,
    h: float,
    seed: int,
    index: int,
    rgb: bool,
    cs_id: int,
) -> Occluder:
    col = None
    alpha = None
    if rgb:
        parts = _sprite_parts(kind, w, h, _rng(seed, 31, index))
        alpha = np.where(parts > 0, 255, 0).astype(np.uint8)
        col = _sprite_rgb(kind, parts, _rng(seed, 32, index))
    return Occluder(
        kind,
        float(x),
        float(y),
        float(w),
        float(h),
        cs_id,
        _sprite_shape(w, h),
        rgb=col,
        seed=seed,
        index=index,
        _alpha=alpha,
    )


_SPRITE_KINDS = {"bush": 21, "tree": 21, "rock": 22, "bench": 13, "car": 26, "pole": 17}
