"""The city domain: a street with sidewalks, facades, parked cars, trees and poles.

:data:`CITY_TRAIL` is the street-like centreline the city is built around. :func:`_city` lays
the ground out in Cityscapes labelIds (road, sidewalk, terrain beyond) along the centreline,
which continues 60 m beyond both of its ends, and lines the street with building facades (wall
segments that follow it) and with parked cars, trees and poles; :func:`_facade_rgb` paints a
facade with floors of windows and a ground-floor band, and :func:`_city_rgb` the ground, with
kerb stones and lane markings.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from trailnav.errors import SimError
from trailnav.sim import textures as tx
from trailnav.sim.config import SceneConfig, TrailConfig
from trailnav.sim.raster import CITYSCAPES_IDS, F64, RGB, U8, _poly_px, _rng
from trailnav.sim.sprites import Occluder, _make_occluder, _sprite_shape
from trailnav.sim.trail import Trail

__all__ = ["CITY_TRAIL"]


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
