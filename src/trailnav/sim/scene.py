"""Scenes: a top-down ground raster around a trail plus standing objects and a sky.

A :class:`Scene` is built by :func:`build_scene` from a trail, a :class:`SceneConfig` and a seed
and is fully reproducible from them. Geometry (what decides the labels) and look (colours,
textures) use separate random streams, so ``build_scene(..., rgb=False)`` -- the fast path for
closed loops, which builds no textures -- yields exactly the labels of the RGB scene.

Ground raster: cell ``(row, col)`` has its centre at world
``x = x0_m + (col + 0.5) * res_m``, ``y = y1_m - (row + 0.5) * res_m`` (north up).
Garden: ``ground_trav`` is an anti-aliased trail mask (255 trail, 0 not); a ground point is
traversable where the bilinear interpolation of it is >= 128, which the renderer uses for both
labels and the RGB edge. City: ``ground_ids`` holds Cityscapes labelIds (nearest lookup).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError
from trailnav.sim import photo as ph
from trailnav.sim import textures as tx
from trailnav.sim.config import SceneConfig, TrailConfig, check_config
from trailnav.sim.lighting import SceneLook, _apply_light, _lighting, _lit, _make_look, _sky_look
from trailnav.sim.raster import (
    CITYSCAPES_IDS,
    CITYSCAPES_TO_CLASS,
    F32,
    F64,
    RGB,
    U8,
    _blob,
    _poly_px,
    _raster_geometry,
    _rng,
)
from trailnav.sim.sprites import Occluder, _make_occluder, _sprite_shape
from trailnav.sim.trail import Trail
from trailnav.types import TRAVERSABLE, UNTRAVERSABLE

__all__ = [
    "CITYSCAPES_IDS",
    "CITYSCAPES_TO_CLASS",
    "CITY_TRAIL",
    "Backdrop",
    "Occluder",
    "Scene",
    "SceneLook",
    "build_scene",
]

# A street-like centreline for the city domain (gentle curves, long).
CITY_TRAIL = TrailConfig(
    length_m=120.0,
    min_width_m=1.0,
    max_width_m=1.2,
    curvature_std_1_m=0.01,
    max_curvature_1_m=0.03,
    curvature_wavelength_m=40.0,
    raggedness_m=0.0,
    min_self_distance_m=30.0,
)

SURFACES = ("gravel", "dirt", "paving")
_SURFACE_RGB: dict[str, tuple[RGB, RGB]] = {  # (dark, light)
    "gravel": ((118, 110, 98), (192, 184, 170)),
    "dirt": ((92, 68, 46), (160, 126, 92)),
    "paving": ((120, 72, 58), (176, 120, 98)),
}
_SURFACE_DETAIL = {"gravel": ("gravel", 1.0), "dirt": ("dirt", 0.9), "paving": ("brick", 0.8)}


@dataclass(frozen=True, eq=False)
class Backdrop:
    """A distant tree line / hedge all around, drawn between the horizon and the sky.

    It stays at ``distance_m`` from the camera (a backdrop, like the sky: no parallax) and is
    labelled untraversable (Cityscapes: vegetation).

    Attributes:
        distance_m: horizontal distance of the tree line.
        heights_m: (N,) its height over N equal azimuth bins (world yaw 0 .. 2 pi); 0 = gap.
        colours: (N, 3) uint8 foliage colour per bin, or None for label-only scenes.
    """

    distance_m: float
    heights_m: F64
    colours: U8 | None = None


def _backdrop(seed: int, rgb: bool) -> Backdrop | None:
    rng = _rng(seed, 80)
    if rng.random() < 0.2:
        return None
    n = 720
    az = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    base = rng.uniform(2.0, 9.0)
    k = np.arange(1, 61)
    amp = rng.uniform(0.0, 1.0, len(k)) / k**0.7
    ph = rng.uniform(0.0, 2.0 * math.pi, len(k))
    wave = np.sum(amp[:, None] * np.sin(k[:, None] * az[None, :] + ph[:, None]), 0)
    wave /= max(float(np.abs(wave).max()), 1e-6)
    h = base * (1.0 + 0.6 * wave)
    gaps = np.sum(
        np.sin(np.arange(1, 4)[:, None] * az[None, :] + rng.uniform(0, 6.3, (3, 1))), 0
    ) < rng.uniform(-3.0, -0.5)
    h = np.where(gaps, 0.0, np.maximum(h, 0.0))
    dist = float(rng.uniform(35.0, 90.0))
    cols = None
    if rgb:
        crng = _rng(seed, 81)
        base_c = np.asarray(tx.jitter_rgb((55, 85, 45), crng, 15, 0.3, 0.3), np.float64)
        var = 0.75 + 0.5 * tx.value_noise(crng, (1, n), 6.0, 3)[0]
        cols = np.clip(base_c[None, :] * var[:, None], 0, 255).astype(np.uint8)
    return Backdrop(dist, h, cols)


@dataclass(frozen=True, eq=False)
class Scene:
    """A world around one trail. Build with :func:`build_scene`.

    Attributes:
        trail: the trail.
        cfg: the scene configuration.
        seed: the seed it was built from.
        res_m: raster cell size.
        x0_m, y1_m: world x of the raster's left edge and y of its top edge.
        ground_trav: (H, W) uint8 anti-aliased trail mask (garden), None in the city.
        ground_ids: (H, W) uint8 Cityscapes labelIds (city), None in the garden.
        ground_rgb: ground colours, None for label-only scenes: (H, W, 4) uint8 RGBA in the
            garden, whose 4th channel is ``ground_trav`` (one warp renders colours and labels),
            (H, W, 3) in the city.
        occluders: standing objects.
        look: sky, detail textures and lighting, None for label-only scenes.
        sections: surface name of each trail section (garden).
        backdrop: the distant tree line (garden), or None.
        panorama: the real panorama that is the sky and distant scenery (the ``photo`` look;
            see :mod:`trailnav.sim.photo`), or None.
    """

    trail: Trail
    cfg: SceneConfig
    seed: int
    res_m: float
    x0_m: float
    y1_m: float
    ground_trav: U8 | None
    ground_ids: U8 | None
    ground_rgb: U8 | None
    occluders: tuple[Occluder, ...]
    look: SceneLook | None
    sections: tuple[str, ...] = field(default_factory=tuple)
    backdrop: Backdrop | None = None
    panorama: str | None = None

    @property
    def domain(self) -> str:
        """The domain, "garden" or "city"."""
        return self.cfg.domain

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the ground raster."""
        g = self.ground_trav if self.ground_trav is not None else self.ground_ids
        assert g is not None
        return int(g.shape[0]), int(g.shape[1])

    @property
    def has_rgb(self) -> bool:
        """Whether the scene carries textures (can render RGB)."""
        return self.ground_rgb is not None and self.look is not None

    def raster_from_world(self) -> F64:
        """Homography (3, 3) from world (x, y, 1) to raster pixel coordinates (col, row, 1)."""
        r = self.res_m
        return np.array(
            [[1.0 / r, 0.0, -self.x0_m / r - 0.5], [0.0, -1.0 / r, self.y1_m / r - 0.5], [0, 0, 1]]
        )

    def world_to_raster(self, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[F64, F64]:
        """Raster (col, row) coordinates of world points."""
        xa, ya = np.asarray(x, np.float64), np.asarray(y, np.float64)
        return (xa - self.x0_m) / self.res_m - 0.5, (self.y1_m - ya) / self.res_m - 0.5

    def ground_class(self, x: npt.ArrayLike, y: npt.ArrayLike) -> npt.NDArray[np.uint8]:
        """Class (0 traversable / 1 untraversable) of the ground at world points.

        Uses the same rule as the renderer (bilinear trail mask >= 128, or the labelId), so it
        agrees with rendered labels; standing objects are not considered.
        """
        c, r = self.world_to_raster(x, y)
        c, r = np.atleast_1d(c).astype(np.float32), np.atleast_1d(r).astype(np.float32)
        if self.ground_trav is not None:
            v = cv2.remap(
                self.ground_trav,
                c[None, :],
                r[None, :],
                cv2.INTER_LINEAR,
                None,
                cv2.BORDER_CONSTANT,
                0,
            )[0]
            out = np.where(v >= 128, TRAVERSABLE, UNTRAVERSABLE).astype(np.uint8)
        else:
            assert self.ground_ids is not None
            v = cv2.remap(
                self.ground_ids,
                c[None, :],
                r[None, :],
                cv2.INTER_NEAREST,
                None,
                cv2.BORDER_CONSTANT,
                CITYSCAPES_IDS["terrain"],
            )[0]
            out = CITYSCAPES_TO_CLASS[v]
        return out.reshape(np.shape(np.asarray(x)))


_GARDEN_KINDS = ("bush", "tree", "rock", "bench")
_GARDEN_P = (0.42, 0.25, 0.2, 0.13)


def _garden_size(kind: str, rng: np.random.Generator) -> tuple[float, float]:
    if kind == "bush":
        w = rng.uniform(0.5, 2.0)
        return w, w * rng.uniform(0.5, 1.0)
    if kind == "tree":
        h = rng.uniform(2.5, 7.0)
        return h * rng.uniform(0.4, 0.7), h
    if kind == "rock":
        w = rng.uniform(0.2, 0.8)
        return w, w * rng.uniform(0.4, 0.8)
    return rng.uniform(1.2, 1.8), rng.uniform(0.75, 0.9)


def _place_garden_occluders(
    trail: Trail, cfg: SceneConfig, seed: int, rgb: bool, bounds: tuple[float, float, float, float]
) -> list[Occluder]:
    out: list[Occluder] = []
    if not cfg.occluders:
        return out
    rng = _rng(seed, 30)
    n = round(cfg.occluder_density_per_m * trail.length_m)
    cands: list[tuple[str, float, float, float, float, float]] = []
    for _ in range(n):
        kind = _GARDEN_KINDS[int(rng.choice(4, p=_GARDEN_P))]
        w, h = _garden_size(kind, rng)
        s = rng.uniform(0.0, trail.length_m)
        side = 1.0 if rng.random() < 0.5 else -1.0
        x, y, yaw = trail.pose_at(s)
        hw = float(
            np.interp(
                s, trail.s_m, trail.half_width_left_m if side > 0 else trail.half_width_right_m
            )
        )
        lat = side * (hw + cfg.occluder_clearance_m + 0.5 * w + rng.exponential(1.2))
        cands.append(
            (
                kind,
                x - lat * math.sin(yaw),
                y + lat * math.cos(yaw),
                w,
                h,
                cfg.occluder_clearance_m + 0.5 * w,
            )
        )
    # background trees and bushes at the garden's edge
    xmin, ymin, xmax, ymax = bounds
    nb = int(min(cfg.background_trees_per_100m2 * (xmax - xmin) * (ymax - ymin) / 100.0, 400))
    brng = _rng(seed, 33)
    for _ in range(nb):
        bx, by = brng.uniform(xmin, xmax), brng.uniform(ymin, ymax)
        kind = "tree" if brng.random() < 0.7 else "bush"
        w, h = _garden_size(kind, brng)
        if kind == "bush":
            w, h = w * 1.5, h * 1.5
        cands.append((kind, bx, by, w, h, 2.5 + 0.5 * w))
    if not cands:
        return out
    xs = np.array([c[1] for c in cands])
    ys = np.array([c[2] for c in cands])
    pr = trail.project(xs, ys)
    side_w = np.where(pr.lateral_m > 0, pr.half_width_left_m, pr.half_width_right_m)
    free = np.abs(pr.lateral_m) - side_w
    for i, (kind, x, y, w, h, need) in enumerate(cands):
        if free[i] < need:  # too close to the trail (another part of a curving trail)
            continue
        cid = CITYSCAPES_IDS[
            "vegetation" if kind in ("bush", "tree") else "fence" if kind == "bench" else "terrain"
        ]
        out.append(_make_occluder(kind, x, y, w, h, seed, i, rgb, cid))
    return out


# ------------------------------------------------------------------------------- garden
def _sections(trail: Trail, rng: np.random.Generator) -> tuple[tuple[str, ...], tuple[float, ...]]:
    names: list[str] = []
    ends: list[float] = []
    s = 0.0
    cur = SURFACES[int(rng.choice(3, p=(0.45, 0.35, 0.2)))]
    single = rng.random() < 0.6
    while s < trail.length_m:
        s = trail.length_m if single else min(s + rng.uniform(8.0, 25.0), trail.length_m)
        names.append(cur)
        ends.append(s)
        cur = SURFACES[int(rng.integers(0, 3))]
    return tuple(names), tuple(ends)


def _garden_geometry(
    trail: Trail,
    cfg: SceneConfig,
    seed: int,
    geo: tuple[float, float, float],
    shape: tuple[int, int],
) -> tuple[U8, U8 | None, list[F64]]:
    """Trail mask (after patches), the patch mask and the patch polygons."""
    trav: U8 = np.zeros(shape, np.uint8)
    cv2.fillPoly(trav, [_poly_px(geo, trail.polygon())], 255, cv2.LINE_AA, shift=3)
    patches: list[F64] = []
    if cfg.trail_coloured_grass:
        rng = _rng(seed, 40)
        n = int(rng.poisson(cfg.grass_patch_rate_per_m * trail.length_m))
        for _ in range(n):
            s = rng.uniform(1.5, trail.length_m)
            side = 1.0 if rng.random() < 0.5 else -1.0
            x, y, yaw = trail.pose_at(s)
            hw = float(
                np.interp(
                    s, trail.s_m, trail.half_width_left_m if side > 0 else trail.half_width_right_m
                )
            )
            rx, ry = rng.uniform(0.25, 1.2), rng.uniform(0.2, 0.7)
            lat = side * (hw + ry * rng.uniform(0.6, 2.5))
            cx, cy = x - lat * math.sin(yaw), y + lat * math.cos(yaw)
            patches.append(_blob(rng, cx, cy, rx, ry, yaw + rng.uniform(-0.6, 0.6), rough=0.35))
    pmask = None
    if patches:
        pmask = np.zeros(shape, np.uint8)
        cv2.fillPoly(pmask, [_poly_px(geo, p) for p in patches], 255, cv2.LINE_AA, shift=3)
        trav = cv2.min(trav, cv2.bitwise_not(pmask))
    return trav, pmask, patches


_PHOTO_COVER_M = 2.0  # ground extent of one shipped ground photograph


def _photo_tiles(name: str, shape: tuple[int, int], res: float, rng: np.random.Generator) -> F32:
    """A ground photograph tiled (mirrored, so no seams) over a raster of cell size ``res``."""
    img = ph.ground_photo(name)
    side = max(round(_PHOTO_COVER_M * rng.uniform(0.7, 1.4) / res), 8)
    p = cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA).astype(np.float32)
    p = np.rot90(p, int(rng.integers(0, 4)))
    block = np.concatenate(
        [np.concatenate([p, p[:, ::-1]], 1), np.concatenate([p[::-1], p[::-1, ::-1]], 1)], 0
    )  # (2 side, 2 side, 3)
    h, w = shape
    oy, ox = (int(v) for v in rng.integers(0, 2 * side, 2))
    reps = (math.ceil((h + oy) / (2 * side)), math.ceil((w + ox) / (2 * side)), 1)
    tiled = np.tile(block, reps)[oy : oy + h, ox : ox + w]
    gain = rng.uniform(0.85, 1.15, 3).astype(np.float32)  # white balance of that photo
    return np.ascontiguousarray(tiled * gain * np.float32(rng.uniform(0.8, 1.2)))


def _photo_grass(rng: np.random.Generator, shape: tuple[int, int], res: float) -> F32:
    """Untraversable ground from two real photographs mixed by large-scale noise."""
    names = ph.ground_names("grass")
    a, b = (names[int(i)] for i in rng.integers(0, len(names), 2))
    mix = tx.value_noise(rng, shape, 4.0 / res, 2)
    t = np.clip((mix - 0.5) * 3.0 + 0.5, 0, 1)[..., None]
    return _photo_tiles(a, shape, res, rng) * (1 - t) + _photo_tiles(b, shape, res, rng) * t


def _garden_rgb(
    trail: Trail,
    cfg: SceneConfig,
    seed: int,
    geo: tuple[float, float, float],
    trail_mask: U8,
    pmask: U8 | None,
    sections: tuple[str, ...],
    ends: tuple[float, ...],
    occluders: list[Occluder],
) -> tuple[U8, RGB]:
    x0, y1, res = geo
    h, w = trail_mask.shape
    rng = _rng(seed, 50)
    # grass: two colours mixed by large-scale noise, mid-scale brightness, clover and flowers
    g_light = tx.jitter_rgb((105, 140, 60), rng, 14, 0.25, 0.2)
    g_dark = tx.jitter_rgb((45, 80, 30), rng, 14, 0.25, 0.2)
    n_big = tx.value_noise(rng, (h, w), 3.0 / res, 3)
    n_mid = tx.value_noise(rng, (h, w), 0.35 / res, 2)
    grass = tx.colorize(n_big, g_dark, g_light)
    grass *= (0.75 + 0.5 * n_mid)[..., None]
    dry = tx.value_noise(rng, (h, w), 5.0 / res, 2)
    dry_w = np.clip((dry - 0.6) * 2.5, 0, 1)[..., None] * rng.uniform(0.0, 0.6)
    grass = grass * (1 - dry_w) + dry_w * np.asarray((150, 140, 80), np.float32)
    n_fl = int(rng.uniform(0.5, 6.0) * h * w * res * res)
    if n_fl:
        fy, fx = rng.integers(0, h, n_fl), rng.integers(0, w, n_fl)
        pal = np.asarray(
            [(235, 235, 225), (240, 210, 60), (170, 120, 200), (60, 95, 40)], np.float32
        )
        grass[fy, fx] = pal[rng.integers(0, len(pal), n_fl)]
    prng = _rng(seed, 52)
    if cfg.look == "photo":
        grass = _photo_grass(prng, (h, w), res)
    border_rgb = tuple(float(v) for v in grass.reshape(-1, 3).mean(0))

    # trail surface per section
    sec: U8 = np.zeros((h, w), np.uint8)
    left, right = trail.edges()
    s_prev = 0.0
    for k, s_end in enumerate(ends):
        i0 = int(np.searchsorted(trail.s_m, s_prev))
        i1 = int(np.searchsorted(trail.s_m, s_end)) + 1
        poly = np.concatenate([left[i0:i1], right[i0:i1][::-1]])
        cv2.fillPoly(sec, [_poly_px(geo, poly)], k + 1, cv2.LINE_8, shift=3)
        s_prev = s_end
    dark = np.zeros((len(ends) + 1, 3), np.float32)
    light = np.zeros((len(ends) + 1, 3), np.float32)
    dark[0], light[0] = g_dark, g_light
    for k, name in enumerate(sections):
        d, li = _SURFACE_RGB[name]
        light[k + 1] = tx.jitter_rgb(li, rng, 10, 0.3, 0.15)
        dark[k + 1] = np.asarray(light[k + 1]) * np.asarray(d) / np.asarray(li)
    sec = cv2.dilate(sec, np.ones((5, 5), np.uint8))  # cover the anti-aliased rim
    n_t = tx.value_noise(rng, (h, w), 0.6 / res, 3)
    n_f = tx.value_noise(rng, (h, w), 0.08 / res, 1)
    t = np.clip(0.7 * n_t + 0.3 * n_f, 0, 1)[..., None]
    surf = dark[sec] + t * (light[sec] - dark[sec])
    if cfg.look == "photo":
        # each section a real surface photo; sometimes tinted towards the grass beside it
        names = ph.ground_names("trail")
        g_mean = np.asarray(border_rgb, np.float32)
        for k in range(len(ends)):
            tex = _photo_tiles(names[int(prng.integers(0, len(names)))], (h, w), res, prng)
            m = sec == k + 1
            if prng.random() < 0.35:
                t_mean = tex[m].mean(0) if m.any() else g_mean
                blend = prng.uniform(0.3, 0.8)
                tex *= 1.0 + blend * (g_mean / np.maximum(t_mean, 1.0) - 1.0)
            surf[m] = tex[m]
            light[k + 1] = tex[m].mean(0) if m.any() else light[k + 1]
    # pebbles / stones
    n_st = int(rng.uniform(20, 80) * h * w * res * res)
    if n_st:
        sy, sx = rng.integers(0, h, n_st), rng.integers(0, w, n_st)
        surf[sy, sx] *= rng.uniform(0.6, 1.35, (n_st, 1)).astype(np.float32)
    a = (trail_mask.astype(np.float32) / 255.0)[..., None]
    # grass creeping in along the edges (still labelled trail)
    soft = cv2.GaussianBlur(trail_mask, (0, 0), 0.12 / res).astype(np.float32) / 255.0
    edge = np.clip((0.85 - soft) * 3.0, 0, 1)[..., None] * rng.uniform(0.2, 0.7)
    surf = surf * (1 - edge) + grass * edge
    img = grass * (1 - a) + surf * a
    if pmask is not None:  # trail-coloured grass: trail colours with grass structure
        p = (pmask.astype(np.float32) / 255.0)[..., None]
        lum = (0.55 + 0.45 * n_mid / max(float(n_mid.mean()), 1e-3))[..., None]
        tint = np.asarray(light[1], np.float32) * 0.8 * lum
        img = img * (1 - p) + tint * p

    # shadows: from objects (sun direction) and bands across the trail
    shadow: U8 = np.zeros((h, w), np.uint8)
    srng = _rng(seed, 51)
    sun_az = srng.uniform(0, 2 * math.pi)
    cot_el = 1.0 / math.tan(srng.uniform(math.radians(25), math.radians(65)))
    if cfg.shadows:
        for o in occluders:
            length = o.height_m * cot_el
            cx = o.x_m - 0.5 * length * math.cos(sun_az)
            cy = o.y_m - 0.5 * length * math.sin(sun_az)
            poly = _blob(
                srng, cx, cy, max(0.5 * length, 0.3 * o.width_m), 0.5 * o.width_m, sun_az, rough=0.3
            )
            cv2.fillPoly(shadow, [_poly_px(geo, poly)], 255, cv2.LINE_AA, shift=3)
        nb = int(srng.poisson(cfg.shadow_rate_per_m * trail.length_m))
        for _ in range(nb):
            s = srng.uniform(0, trail.length_m)
            x, y, yaw = trail.pose_at(s, srng.uniform(-1.0, 1.0))
            poly = _blob(
                srng,
                x,
                y,
                srng.uniform(1.5, 4.0),
                srng.uniform(0.3, 1.5),
                sun_az + srng.uniform(-0.3, 0.3) + math.pi / 2,
                rough=0.4,
            )
            cv2.fillPoly(shadow, [_poly_px(geo, poly)], 255, cv2.LINE_AA, shift=3)
        shadow = cv2.GaussianBlur(shadow, (0, 0), 0.06 / res)
        dapple = tx.value_noise(srng, (h, w), 0.4 / res, 2)
        sh_f = shadow.astype(np.float32) / 255.0 * (0.75 + 0.25 * dapple)
        img *= (1.0 - cfg.shadow_strength * sh_f)[..., None]
    # light varying along the trail
    lv = cfg.lighting_variation
    if lv > 0:
        field_ = tx.value_noise(srng, (h, w), 12.0 / res, 2)
        img *= (1.0 + lv * 0.5 * (field_ - 0.5))[..., None]
    return np.clip(img, 0, 255).astype(np.uint8), border_rgb  # type: ignore[return-value]


# ------------------------------------------------------------------------------- city
def _city(
    trail: Trail,
    cfg: SceneConfig,
    seed: int,
    rgb: bool,
    geo: tuple[float, float, float],
    shape: tuple[int, int],
) -> tuple[U8, U8 | None, list[Occluder], RGB]:
    road_h = 0.5 * cfg.road_width_m
    walk = road_h + cfg.sidewalk_width_m
    rng = _rng(seed, 60)
    setback_l, setback_r = rng.uniform(0.0, 2.5, 2)
    far = walk + max(setback_l, setback_r) + 1.0
    if float(np.max(np.abs(trail.curvature_1_m))) * far > 0.7:
        raise SimError(
            "build_scene: the city street (half-width "
            f"{far:.1f} m) is too wide for the trail's curvature; build the trail with "
            "trailnav.sim.scene.CITY_TRAIL or a TrailConfig with max_curvature_1_m <= 0.03"
        )
    nrm = np.stack([-np.sin(trail.heading_rad), np.cos(trail.heading_rad)], 1)
    xy = trail.xy
    ext = 60.0  # the street continues beyond both ends of the centreline
    t0 = np.array([math.cos(trail.heading_rad[0]), math.sin(trail.heading_rad[0])])
    t1 = np.array([math.cos(trail.heading_rad[-1]), math.sin(trail.heading_rad[-1])])
    cxy = np.concatenate([xy[:1] - ext * t0, xy, xy[-1:] + ext * t1])
    cn = np.concatenate([nrm[:1], nrm, nrm[-1:]])

    def band(a: float, b: float) -> F64:
        return np.concatenate([cxy + cn * a, (cxy + cn * b)[::-1]])

    ids = np.full(shape, CITYSCAPES_IDS["terrain"], np.uint8)
    for a, b, cid in (
        (-far - 30, far + 30, CITYSCAPES_IDS["terrain"]),
        (-walk, walk, CITYSCAPES_IDS["sidewalk"]),
        (-road_h, road_h, CITYSCAPES_IDS["road"]),
    ):
        cv2.fillPoly(ids, [_poly_px(geo, band(a, b))], cid, cv2.LINE_8, shift=3)

    occ: list[Occluder] = []
    look_rng = _rng(seed, 61)
    # buildings along both sides, as wall segments following the street
    s_all = np.concatenate([[-ext], trail.s_m, [trail.length_m + ext]])
    for side, setback in ((1.0, setback_l), (-1.0, setback_r)):
        s = -ext
        off = side * (walk + setback)
        while s < trail.length_m + ext:
            bw = rng.uniform(6.0, 22.0)
            bh = rng.uniform(6.0, 24.0)
            gap = rng.uniform(1.0, 6.0) if rng.random() < 0.3 else 0.0
            facade = _facade_rgb(bw, bh, look_rng) if rgb else None
            nseg = max(math.ceil(bw / 4.0), 1)
            fh, fw = facade.shape[:2] if facade is not None else _sprite_shape(bw, bh, max_px=1024)
            for k in range(nseg):
                sa, sb = s + k * bw / nseg, s + (k + 1) * bw / nseg
                pa = np.array([np.interp(sa, s_all, cxy[:, i]) for i in range(2)]) + off * np.array(
                    [np.interp(sa, s_all, cn[:, i]) for i in range(2)]
                )
                pb = np.array([np.interp(sb, s_all, cxy[:, i]) for i in range(2)]) + off * np.array(
                    [np.interp(sb, s_all, cn[:, i]) for i in range(2)]
                )
                c0, c1 = round(k * fw / nseg), round((k + 1) * fw / nseg)
                if side < 0:  # read the facade left to right as seen from the street
                    c0, c1 = fw - c1, fw - c0
                d = pb - pa if side > 0 else pa - pb  # left-to-right as seen from the street
                mid = 0.5 * (pa + pb)
                occ.append(
                    Occluder(
                        "building",
                        float(mid[0]),
                        float(mid[1]),
                        float(np.hypot(*d)),
                        bh,
                        CITYSCAPES_IDS["building"],
                        (fh, c1 - c0),
                        wall_yaw_rad=float(math.atan2(d[1], d[0])),
                        rgb=None if facade is None else np.ascontiguousarray(facade[:, c0:c1]),
                    )
                )
            s += bw + gap
    # parked cars, trees and poles
    idx = 0
    s = rng.uniform(0, 8)
    while s < trail.length_m + 20:
        side = 1.0 if rng.random() < 0.5 else -1.0
        x, y, yaw = trail.pose_at(s)
        kind_r = rng.random()
        if kind_r < 0.5:
            lat, kind, wh, cid = (
                road_h - 1.1,
                "car",
                (rng.uniform(1.7, 1.9), rng.uniform(1.4, 1.6)),
                26,
            )
        elif kind_r < 0.8:
            lat, kind, wh, cid = road_h + 0.9, "tree", (0.0, rng.uniform(4.0, 9.0)), 21
            wh = (wh[1] * rng.uniform(0.4, 0.6), wh[1])
        else:
            lat, kind, wh, cid = road_h + 0.4, "pole", (0.18, rng.uniform(4.0, 7.0)), 17
        lat *= side
        occ.append(
            _make_occluder(
                kind,
                x - lat * math.sin(yaw),
                y + lat * math.cos(yaw),
                wh[0],
                wh[1],
                seed,
                20_000 + idx,
                rgb,
                cid,
            )
        )
        idx += 1
        s += rng.exponential(1.0 / max(cfg.car_density_per_m * 2.0, 1e-3)) + 2.0
    ground_rgb = None
    border: RGB = (110, 120, 90)
    if rgb:
        ground_rgb = _city_rgb(ids, geo, look_rng, cxy, cn, road_h)
    return ids, ground_rgb, occ, border


def _facade_rgb(w_m: float, h_m: float, rng: np.random.Generator) -> U8:
    sh, sw = _sprite_shape(w_m, h_m, max_px=1024)
    wall = tx.jitter_rgb(
        [(190, 175, 150), (150, 90, 70), (200, 200, 195), (120, 120, 125), (210, 190, 160)][
            int(rng.integers(0, 5))
        ],
        rng,
        10,
        0.3,
        0.2,
    )
    n = tx.value_noise(rng, (sh, sw), 40, 3)
    img = tx.colorize(n, tuple(c * 0.8 for c in wall), wall)  # type: ignore[arg-type]
    ppm = sw / w_m
    floor_m = rng.uniform(2.8, 3.6)
    win_w, win_h = rng.uniform(0.8, 1.6), rng.uniform(1.0, 1.8)
    pitch_m = win_w + rng.uniform(0.8, 2.0)
    glass = np.asarray(tx.jitter_rgb((60, 75, 95), rng, 15, 0.3, 0.3), np.float32)
    nfl = int(h_m / floor_m)
    for f in range(1, nfl):
        yb = sh - int(f * floor_m * ppm)
        y0 = yb - int((floor_m - 0.5) * ppm)
        for k in range(int(w_m / pitch_m)):
            x0 = int((0.5 * pitch_m + k * pitch_m - win_w / 2) * ppm)
            x1, y1 = x0 + int(win_w * ppm), y0 + int(win_h * ppm)
            if x0 < 0 or x1 >= sw or y0 < 0:
                continue
            img[y0:y1, x0:x1] = glass * rng.uniform(0.6, 1.4)
    # ground floor: shop window or door band
    gb = int(2.6 * ppm)
    img[sh - gb : sh - int(0.3 * ppm), int(0.05 * sw) : int(0.95 * sw)] *= rng.uniform(0.35, 0.7)
    return np.clip(img, 0, 255).astype(np.uint8)


def _city_rgb(
    ids: U8,
    geo: tuple[float, float, float],
    rng: np.random.Generator,
    cxy: F64,
    cn: F64,
    road_h: float,
) -> U8:
    h, w = ids.shape
    x0, y1, res = geo
    n = tx.value_noise(rng, (h, w), 1.0 / res, 3)
    nf = tx.value_noise(rng, (h, w), 0.1 / res, 1)
    pal = np.zeros((256, 3), np.float32)
    pal[7] = tx.jitter_rgb((95, 95, 100), rng, 10, 0.3, 0.25)
    pal[8] = tx.jitter_rgb((165, 160, 150), rng, 15, 0.3, 0.15)
    pal[22] = tx.jitter_rgb((95, 120, 60), rng, 15, 0.3, 0.2)
    t = (0.8 + 0.3 * (0.7 * n + 0.3 * nf))[..., None]
    img = pal[ids] * t
    # kerb stones and lane markings (same labelIds as the surface they lie on)
    over = np.zeros((h, w), np.uint8)

    def line(off: float, width: float, dash: bool) -> None:
        a, b = off - width / 2, off + width / 2
        pts = np.concatenate([cxy + cn * a, (cxy + cn * b)[::-1]])
        if not dash:
            cv2.fillPoly(over, [_poly_px(geo, pts)], 255, cv2.LINE_AA, shift=3)
            return
        seg = np.cumsum(np.r_[0, np.hypot(*np.diff(cxy, axis=0).T)])
        on = (seg % 6.0) < 3.0
        starts = np.flatnonzero(np.diff(on.astype(int)) == 1) + 1
        for i0 in starts:
            i1 = i0
            while i1 < len(on) - 1 and on[i1]:
                i1 += 1
            q = np.concatenate(
                [
                    cxy[i0 : i1 + 1] + cn[i0 : i1 + 1] * a,
                    (cxy[i0 : i1 + 1] + cn[i0 : i1 + 1] * b)[::-1],
                ]
            )
            cv2.fillPoly(over, [_poly_px(geo, q)], 255, cv2.LINE_AA, shift=3)

    line(0.0, 0.12, True)
    for sgn in (1.0, -1.0):
        line(sgn * (road_h - 0.35), 0.1, False)
    o = (over.astype(np.float32) / 255.0)[..., None] * 0.85
    img = img * (1 - o) + o * np.asarray((225, 225, 215), np.float32)
    kerb = np.zeros((h, w), np.uint8)
    for sgn in (1.0, -1.0):
        a, b = sorted((sgn * road_h, sgn * (road_h + 0.15)))
        pts = np.concatenate([cxy + cn * a, (cxy + cn * b)[::-1]])
        cv2.fillPoly(kerb, [_poly_px(geo, pts)], 255, cv2.LINE_AA, shift=3)
    k = (kerb.astype(np.float32) / 255.0)[..., None]
    img = img * (1 - k) + k * np.asarray((185, 185, 180), np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


# ------------------------------------------------------------------------------- entry point
def build_scene(
    trail: Trail, cfg: SceneConfig | None = None, seed: int = 0, rgb: bool = True
) -> Scene:
    """Build the world around ``trail``.

    Args:
        trail: the trail (garden path, or the street centreline in the city).
        cfg: scene configuration (defaults: a garden with every stress feature on).
        seed: random seed; the same (trail, cfg, seed) always gives the same scene.
        rgb: build textures; ``False`` gives a label-only scene (fast: a few tens of ms) that
            renders exactly the same labels.

    Returns:
        The :class:`Scene`.

    Raises:
        SimError: for an invalid configuration or seed.
    """
    cfg = cfg or SceneConfig()
    if not isinstance(trail, Trail):
        raise SimError(f"build_scene.trail: expected a Trail, got {type(trail).__name__}")
    check_config(cfg)
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise SimError(f"build_scene.seed: expected a non-negative integer, got {seed!r}")
    seed = int(seed)
    x0, y1, res, h, w = _raster_geometry(trail, cfg)
    geo = (x0, y1, res)
    bounds = (x0, y1 - h * res, x0 + w * res, y1)
    look_rng = _rng(seed, 70)
    gain, wb = _lighting(look_rng, cfg.lighting_variation)
    sky = _sky_look(look_rng, cfg.lighting_variation) if rgb else {}
    pano: str | None = None
    if cfg.look == "photo" and cfg.domain == "garden":
        names = ph.panorama_names()
        pano = names[int(_rng(seed, 90).integers(0, len(names)))]
        if rgb:  # haze towards the panorama's own horizon colour
            band = ph.panorama(pano).rgb[-8:].reshape(-1, 3).mean(0)
            sky["hor"] = tuple(float(v) for v in band)

    if cfg.domain == "garden":
        trav, pmask, _ = _garden_geometry(trail, cfg, seed, geo, (h, w))
        occ = _place_garden_occluders(trail, cfg, seed, rgb, bounds)
        sections, ends = _sections(trail, _rng(seed, 20))
        ground_rgb = None
        look = None
        if rgb:
            trail_mask = np.zeros((h, w), np.uint8)
            cv2.fillPoly(trail_mask, [_poly_px(geo, trail.polygon())], 255, cv2.LINE_AA, shift=3)
            ground_rgb, border = _garden_rgb(
                trail, cfg, seed, geo, trail_mask, pmask, sections, ends, occ
            )
            # the photo look's ground already has real texture: less synthetic detail on top
            k_det = 0.4 if cfg.look == "photo" else 1.0
            details = tuple(
                tx.detail_pair(
                    (_SURFACE_DETAIL[n][0], _SURFACE_DETAIL[n][1] * k_det), ("grass", k_det)
                )
                for n in sections
            )
            look = _make_look(sky, border, details, ends, gain, wb)
            ground_rgb = np.dstack([_apply_light(ground_rgb, gain, wb), trav])
            occ = [_lit(o, gain, wb) for o in occ]
        return Scene(
            trail,
            cfg,
            seed,
            res,
            x0,
            y1,
            trav,
            None,
            ground_rgb,
            tuple(occ),
            look,
            sections,
            _backdrop(seed, rgb) if cfg.backdrop and pano is None else None,
            pano,
        )

    ids, ground_rgb, occ, border = _city(trail, cfg, seed, rgb, geo, (h, w))
    look = None
    if rgb and ground_rgb is not None:
        look = _make_look(
            sky,
            border,
            (tx.detail_pair(("gravel", 0.35), ("grass", 0.8)),),
            (trail.length_m,),
            gain,
            wb,
        )
        ground_rgb = _apply_light(ground_rgb, gain, wb)
        occ = [_lit(o, gain, wb) for o in occ]
    return Scene(trail, cfg, seed, res, x0, y1, None, ids, ground_rgb, tuple(occ), look, ())
