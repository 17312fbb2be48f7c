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

The parts of a scene live beside this module: the garden (:mod:`~trailnav.sim.garden`) and
city (:mod:`~trailnav.sim.city`) domains, the standing objects and their sprites
(:mod:`~trailnav.sim.sprites`), lighting and the sky (:mod:`~trailnav.sim.lighting`), and the
label ids and drawing helpers they share (:mod:`~trailnav.sim.raster`). This module holds
:class:`Scene` and :func:`build_scene`, which composes the parts, and re-exports their public
names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError
from trailnav.sim import photo as ph
from trailnav.sim import textures as tx
from trailnav.sim.city import CITY_TRAIL, _city
from trailnav.sim.config import SceneConfig
from trailnav.sim.garden import (
    _SURFACE_DETAIL,
    SURFACES,
    Backdrop,
    _backdrop,
    _garden_geometry,
    _garden_rgb,
    _place_garden_occluders,
    _sections,
)
from trailnav.sim.junctions import branch_trails
from trailnav.sim.lighting import SceneLook, _apply_light, _lighting, _lit, _make_look, _sky_look
from trailnav.sim.meadow import centre_strip
from trailnav.sim.raster import (
    CITYSCAPES_IDS,
    CITYSCAPES_TO_CLASS,
    F64,
    U8,
    _raster_geometry,
    _rng,
)
from trailnav.sim.sprites import Occluder
from trailnav.sim.trail import Trail
from trailnav.types import TRAVERSABLE, UNTRAVERSABLE

__all__ = [
    "CITYSCAPES_IDS",
    "CITYSCAPES_TO_CLASS",
    "CITY_TRAIL",
    "SURFACES",
    "Backdrop",
    "Occluder",
    "Scene",
    "SceneLook",
    "build_scene",
]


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
        SimError: for an invalid trail or seed (the config checks itself when built).
    """
    cfg = cfg or SceneConfig()
    if not isinstance(trail, Trail):
        raise SimError(f"build_scene.trail: expected a Trail, got {type(trail).__name__}")
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise SimError(f"build_scene.seed: expected a non-negative integer, got {seed!r}")
    seed = int(seed)
    branches = branch_trails(trail) if cfg.domain == "garden" and not cfg.no_trail else ()
    x0, y1, res, h, w = _raster_geometry(trail, cfg, tuple(b.polygon for b in branches))
    geo = (x0, y1, res)
    bounds = (x0, y1 - h * res, x0 + w * res, y1)
    look_rng = _rng(seed, 70)
    gain, wb = _lighting(look_rng, cfg.lighting_variation)
    sky = _sky_look(look_rng, cfg.lighting_variation) if rgb else {}
    pano: str | None = None
    if cfg.look == "photo" and cfg.domain == "garden":
        names = ph.panorama_names(cfg.assets)
        pano = names[int(_rng(seed if cfg.site is None else cfg.site, 90).integers(0, len(names)))]
        if rgb:  # haze towards the panorama's own horizon colour
            band = ph.panorama(pano).rgb[-8:].reshape(-1, 3).mean(0)
            sky["hor"] = tuple(float(v) for v in band)

    if cfg.domain == "garden":
        gg = _garden_geometry(trail, cfg, seed, geo, (h, w), branches)
        trav = gg.trav
        occ = _place_garden_occluders(trail, cfg, seed, rgb, bounds, gg.sides)
        sections, ends = _sections(trail, _rng(seed, 20))
        if cfg.natural_surfaces:
            sections = tuple("dirt" if n == "paving" else n for n in sections)
        ground_rgb = None
        look = None
        if rgb:
            ground_rgb, border = _garden_rgb(
                trail, cfg, seed, geo, gg, sections, ends, occ, centre_strip(trail, cfg, seed)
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
