"""Lighting and the sky: a scene's brightness, colour temperature, sky colours and their look.

Every scene draws a global gain and white balance (:func:`_lighting`) and a sky (clear or
overcast, with a cloud layer; :func:`_sky_look`) from its look stream. :class:`SceneLook`
gathers everything only the RGB image needs, already lit (:func:`_make_look`), and
:func:`_apply_light` and :func:`_lit` apply the same light to the ground raster and to the
sprites of the standing objects.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from trailnav.sim import textures as tx
from trailnav.sim.raster import RGB, U8
from trailnav.sim.sprites import Occluder

__all__ = ["SceneLook"]


@dataclass(frozen=True, eq=False)
class SceneLook:
    """Everything that only the RGB image needs (absent in label-only scenes)."""

    sky_zenith_rgb: RGB
    sky_horizon_rgb: RGB
    haze_rgb: RGB
    cloud_rgb: RGB
    clouds: tx.TiledTexture  # cloud density on the cloud layer
    cloud_height_m: float
    cloud_cover: float  # 0 clear .. 1 overcast
    border_rgb: RGB  # ground colour beyond the raster
    section_details: tuple[tuple[tx.TiledTexture, ...], ...]  # per section: detail pyramid
    section_ends_m: tuple[float, ...]  # trail sections end at these arc lengths
    gain: float  # global brightness of this scene
    white_balance: tuple[float, float, float]  # per-channel gains (colour temperature)


def _lighting(rng: np.random.Generator, lv: float) -> tuple[float, tuple[float, float, float]]:
    gain = float(1.0 + lv * rng.uniform(-0.35, 0.2))
    warm = lv * rng.uniform(-0.12, 0.12)
    return gain, (1.0 + warm, 1.0, 1.0 - warm)


def _sky_look(rng: np.random.Generator, lv: float) -> dict[str, object]:
    overcast = rng.random() < 0.25
    if overcast:
        zen = tx.jitter_rgb((160, 168, 180), rng, 8, 0.3, 0.15)
        hor = tx.jitter_rgb((205, 208, 212), rng, 8, 0.3, 0.08)
        cover = rng.uniform(0.6, 1.0)
        cloud = tx.jitter_rgb((185, 188, 195), rng, 5, 0.2, 0.15)
    else:
        zen = tx.jitter_rgb((70, 125, 205), rng, 12, 0.25, 0.15)
        hor = tx.jitter_rgb((185, 205, 230), rng, 10, 0.3, 0.08)
        cover = rng.uniform(0.0, 0.7)
        cloud = tx.jitter_rgb((245, 245, 248), rng, 5, 0.1, 0.05)
    tile = tx.cloud_texture(int(rng.integers(0, 8)))
    return {"zen": zen, "hor": hor, "cover": cover, "cloud": cloud, "tile": tile}


def _make_look(
    sky: dict[str, object],
    border: RGB,
    details: tuple[tuple[tx.TiledTexture, ...], ...],
    ends: tuple[float, ...],
    gain: float,
    wb: tuple[float, float, float],
) -> SceneLook:
    def lit(c: object) -> RGB:
        rgbc = np.asarray(c, np.float64) * gain * np.asarray(wb)
        return tuple(float(v) for v in np.clip(rgbc, 0, 255))  # type: ignore[return-value]

    zen, hor = lit(sky["zen"]), lit(sky["hor"])
    haze = tuple(0.75 * hh + 0.25 * b for hh, b in zip(hor, lit(border), strict=True))
    tile = sky["tile"]
    assert isinstance(tile, tx.TiledTexture)
    cover = sky["cover"]
    assert isinstance(cover, float)
    return SceneLook(
        sky_zenith_rgb=zen,
        sky_horizon_rgb=hor,
        haze_rgb=haze,  # type: ignore[arg-type]
        cloud_rgb=lit(sky["cloud"]),
        clouds=tile,
        cloud_height_m=800.0,
        cloud_cover=cover,
        border_rgb=lit(border),
        section_details=details,
        section_ends_m=ends,
        gain=gain,
        white_balance=wb,
    )


def _apply_light(img: U8, gain: float, wb: tuple[float, float, float]) -> U8:
    lut = np.stack(
        [np.clip(np.arange(256) * gain * c, 0, 255).astype(np.uint8) for c in wb], 1
    )  # (256, 3)
    out = np.empty_like(img)
    for ch in range(3):
        out[..., ch] = lut[:, ch][img[..., ch]]
    return out


def _lit(o: Occluder, gain: float, wb: tuple[float, float, float]) -> Occluder:
    if o.rgb is None:
        return o
    return replace(o, rgb=_apply_light(o.rgb, gain, wb))
