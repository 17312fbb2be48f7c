"""The garden domain: a trail through grass, with its surfaces, objects, shadows and tree line.

:func:`_garden_geometry` draws the anti-aliased trail mask and the trail-coloured grass
patches beside it (what decides the labels), :func:`_place_garden_occluders` puts bushes,
trees, rocks and benches along the trail and background trees around it, clear of every part
of the trail, and :func:`_sections` splits the trail into stretches of one surface
(:data:`SURFACES`). :func:`_garden_rgb` paints the ground: grass, the surface of each section
(procedural, or real photographs in the ``photo`` look), pebbles, grass creeping in along the
edges, object shadows and shadow bands, light varying along the trail. :class:`Backdrop` is
the distant tree line around the garden (:func:`_backdrop`). The meadow and forest features
(branch trails, grass over the edges, two tracks) come from :mod:`~trailnav.sim.meadow`, a
fork's dead-end branches from :mod:`~trailnav.sim.forks`; a ``no_trail`` scene draws no trail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
from scipy.spatial import cKDTree

from trailnav.sim import photo as ph
from trailnav.sim import textures as tx
from trailnav.sim.config import SceneConfig
from trailnav.sim.meadow import SideTrail, overgrowth, side_trails
from trailnav.sim.raster import CITYSCAPES_IDS, F32, F64, RGB, U8, _blob, _poly_px, _rng
from trailnav.sim.sprites import Occluder, _make_occluder
from trailnav.sim.trail import Trail

__all__ = ["SURFACES", "Backdrop"]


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


def _beside_trail(
    trail: Trail, rng: np.random.Generator, s_min_m: float
) -> tuple[float, float, float]:
    """A random place beside the trail: arc length, side and the half width there.

    The arc length is uniform from ``s_min_m`` to the end, the side +1 (left) or -1 (right);
    the caller picks how far from the edge.
    """
    s = rng.uniform(s_min_m, trail.length_m)
    side = 1.0 if rng.random() < 0.5 else -1.0
    return s, side, trail.half_width_at(s, side)


def _place_garden_occluders(
    trail: Trail,
    cfg: SceneConfig,
    seed: int,
    rgb: bool,
    bounds: tuple[float, float, float, float],
    avoid: tuple[SideTrail, ...] = (),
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
        s, side, hw = _beside_trail(trail, rng, 0.0)
        lat = side * (hw + cfg.occluder_clearance_m + 0.5 * w + rng.exponential(1.2))
        x, y, _ = trail.pose_at(s, lat)
        cands.append((kind, x, y, w, h, cfg.occluder_clearance_m + 0.5 * w))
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
    for st in avoid:  # branch trails: keep their corridors free too
        d, _ = cKDTree(st.xy).query(np.stack([xs, ys], 1))
        free = np.minimum(free, d - st.max_half_width_m)
    for i, (kind, x, y, w, h, need) in enumerate(cands):
        if free[i] < need:  # too close to the trail (another part of a curving trail)
            continue
        cid = CITYSCAPES_IDS[
            "vegetation" if kind in ("bush", "tree") else "fence" if kind == "bench" else "terrain"
        ]
        out.append(_make_occluder(kind, x, y, w, h, seed, i, rgb, cid))
    return out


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


class GardenGeometry(NamedTuple):
    """What decides a garden's labels.

    Attributes:
        trav: (H, W) anti-aliased traversable mask: the trail and its branches, less the
            trail-coloured grass patches and the grass over the edges.
        pmask: mask of the trail-coloured grass patches, or None.
        patches: the patch polygons (world).
        trail_mask: the outline of the trail and its branches, before the cut-outs.
        cover: mask of the grass grown over the edges (:func:`~trailnav.sim.meadow.overgrowth`),
            or None.
        sides: the branch trails.
    """

    trav: U8
    pmask: U8 | None
    patches: list[F64]
    trail_mask: U8
    cover: U8 | None
    sides: tuple[SideTrail, ...]


def _garden_geometry(
    trail: Trail,
    cfg: SceneConfig,
    seed: int,
    geo: tuple[float, float, float],
    shape: tuple[int, int],
    branches: tuple[SideTrail, ...] = (),
) -> GardenGeometry:
    """The trail mask, its branches (``side_trails`` and ``branches``), patches, overgrowth."""
    trav: U8 = np.zeros(shape, np.uint8)
    sides = side_trails(trail, cfg, seed) + branches
    if not cfg.no_trail:
        for poly in (trail.polygon(), *(st.polygon for st in sides)):  # one by one: a union
            cv2.fillPoly(trav, [_poly_px(geo, poly)], 255, cv2.LINE_AA, shift=3)
    trail_mask = trav.copy()
    cover = overgrowth(trav, cfg, seed, geo[2])
    if cover is not None:
        trav = cv2.min(trav, cv2.bitwise_not(cover))
    patches: list[F64] = []
    if cfg.trail_coloured_grass:
        rng = _rng(seed, 40)
        n = int(rng.poisson(cfg.grass_patch_rate_per_m * trail.length_m))
        for _ in range(n):
            s, side, hw = _beside_trail(trail, rng, 1.5)
            rx, ry = rng.uniform(0.25, 1.2), rng.uniform(0.2, 0.7)
            lat = side * (hw + ry * rng.uniform(0.6, 2.5))
            cx, cy, yaw = trail.pose_at(s, lat)
            patches.append(_blob(rng, cx, cy, rx, ry, yaw + rng.uniform(-0.6, 0.6), rough=0.35))
    pmask = None
    if patches:
        pmask = np.zeros(shape, np.uint8)
        cv2.fillPoly(pmask, [_poly_px(geo, p) for p in patches], 255, cv2.LINE_AA, shift=3)
        trav = cv2.min(trav, cv2.bitwise_not(pmask))
    return GardenGeometry(trav, pmask, patches, trail_mask, cover, sides)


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


def _photo_grass(
    rng: np.random.Generator,
    shape: tuple[int, int],
    res: float,
    split: ph.AssetSplit = "all",
    site: int | None = None,
) -> F32:
    """Untraversable ground from two real photographs mixed by large-scale noise.

    The photographs are drawn from ``rng``, or from ``site`` where one is given.
    """
    names = ph.ground_names("grass", split)
    picks = rng.integers(0, len(names), 2)
    if site is not None:
        picks = _rng(site, 52).integers(0, len(names), 2)
    a, b = (names[int(i)] for i in picks)
    mix = tx.value_noise(rng, shape, 4.0 / res, 2)
    t = np.clip((mix - 0.5) * 3.0 + 0.5, 0, 1)[..., None]
    return _photo_tiles(a, shape, res, rng) * (1 - t) + _photo_tiles(b, shape, res, rng) * t


def _garden_rgb(
    trail: Trail,
    cfg: SceneConfig,
    seed: int,
    geo: tuple[float, float, float],
    gg: GardenGeometry,
    sections: tuple[str, ...],
    ends: tuple[float, ...],
    occluders: list[Occluder],
    strip: F64 | None = None,
) -> tuple[U8, RGB]:
    x0, y1, res = geo
    trail_mask, pmask = gg.trail_mask, gg.pmask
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
        grass = _photo_grass(prng, (h, w), res, cfg.assets, cfg.site)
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
    for st in gg.sides:  # a branch has the surface of the section it leaves
        k = min(int(np.searchsorted(np.asarray(ends), st.s_branch_m)), len(ends) - 1)
        cv2.fillPoly(sec, [_poly_px(geo, st.polygon)], k + 1, cv2.LINE_8, shift=3)
    dark = np.zeros((len(ends) + 1, 3), np.float32)
    light = np.zeros((len(ends) + 1, 3), np.float32)
    dark[0], light[0] = g_dark, g_light
    for k, name in enumerate(sections):
        d, li = _SURFACE_RGB[name]
        light[k + 1] = tx.jitter_rgb(li, rng, 10, 0.3, 0.15)
        dark[k + 1] = np.asarray(light[k + 1]) * np.asarray(d) / np.asarray(li)
    sec = np.asarray(cv2.dilate(sec, np.ones((5, 5), np.uint8)), np.uint8)  # cover the rim
    n_t = tx.value_noise(rng, (h, w), 0.6 / res, 3)
    n_f = tx.value_noise(rng, (h, w), 0.08 / res, 1)
    t = np.clip(0.7 * n_t + 0.3 * n_f, 0, 1)[..., None]
    surf = dark[sec] + t * (light[sec] - dark[sec])
    if cfg.look == "photo":
        # each section a real surface photo; sometimes tinted towards the grass beside it
        names = ph.ground_names("trail", cfg.assets, natural=cfg.natural_surfaces)
        g_mean = np.asarray(border_rgb, np.float32)
        # a site has one surface photograph and one tint on every section
        site = None
        if cfg.site is not None:
            srng = _rng(cfg.site, 53)
            site = (int(srng.integers(0, len(names))), srng.random() < 0.35, srng.uniform(0.3, 0.8))
        for k in range(len(ends)):
            pick = int(prng.integers(0, len(names)))
            tex = _photo_tiles(names[pick if site is None else site[0]], (h, w), res, prng)
            m = sec == k + 1
            tinted, blend = prng.random() < 0.35, None
            if site is not None:
                tinted, blend = site[1], site[2]
            if tinted:
                t_mean = tex[m].mean(0) if m.any() else g_mean
                blend = prng.uniform(0.3, 0.8) if blend is None else blend
                tex *= 1.0 + blend * (g_mean / np.maximum(t_mean, 1.0) - 1.0)
            surf[m] = tex[m]
            light[k + 1] = tex[m].mean(0) if m.any() else light[k + 1]
    if cfg.trail_grass_blend > 0:  # trails close to the colour of the grass beside them
        g_mean = np.asarray(border_rgb, np.float32)
        for k in range(len(ends)):
            m = sec == k + 1
            if m.any():
                t_mean = np.maximum(surf[m].mean(0), 1.0)
                surf[m] *= 1.0 + cfg.trail_grass_blend * (g_mean / t_mean - 1.0)
                light[k + 1] = surf[m].mean(0)
    # pebbles / stones
    n_st = int(rng.uniform(20, 80) * h * w * res * res)
    if n_st:
        sy, sx = rng.integers(0, h, n_st), rng.integers(0, w, n_st)
        surf[sy, sx] *= rng.uniform(0.6, 1.35, (n_st, 1)).astype(np.float32)
    a = (trail_mask.astype(np.float32) / 255.0)[..., None]
    # grass creeping in along the edges (still labelled trail)
    soft = cv2.GaussianBlur(trail_mask, (0, 0), 0.12 / res).astype(np.float32) / 255.0
    edge = np.clip((0.85 - soft) * 3.0, 0, 1)[..., None] * rng.uniform(0.2, 0.7)
    edged = surf * (1 - edge) + grass * edge
    img = grass * (1 - a) + edged * a
    mrng = _rng(seed, 98)
    if strip is not None:  # two tracks: shorter, worn grass between them (still trail)
        sm: U8 = np.zeros((h, w), np.uint8)
        cv2.fillPoly(sm, [_poly_px(geo, strip)], 255, cv2.LINE_AA, shift=3)
        sm_f = cv2.GaussianBlur(sm, (0, 0), 0.04 / res).astype(np.float32) / 255.0
        worn = mrng.uniform(0.0, 0.3)
        strip_rgb = grass * (1.0 - worn) + surf * worn
        st_w = (sm_f * np.minimum(a[..., 0], 1.0))[..., None]
        img = img * (1 - st_w) + strip_rgb * st_w
    if gg.cover is not None:  # grass over the edges, exactly where the labels say grass
        c = (gg.cover.astype(np.float32) / 255.0)[..., None]
        tuft = grass * np.float32(mrng.uniform(0.9, 1.15))
        img = img * (1 - c) + tuft * c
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
