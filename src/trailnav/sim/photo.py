"""Photographic assets for the simulator's ``photo`` look (``SceneConfig.look = "photo"``).

Shipped in ``trailnav/sim/assets/`` (made by ``tools/build_sim_assets.py``; sources and licences
in ``assets/README.md``):

- ``sky/NAME.jpg`` + ``sky/NAME_mask.png``: the upper half of a real outdoor panorama (Poly
  Haven, CC0), 768 x 192 pixels covering azimuth 0-360 deg and elevation 0-90 deg, and its sky
  mask (255 sky, 0 trees, hills and buildings). The renderer looks up every pixel above the
  horizon by its ray's azimuth and elevation, so the real sky and distant scenery turn with the
  camera's yaw, pitch and roll, and labels them from the mask.
- ``ground/grass_*.jpg`` and ``ground/trail_*.jpg``: top-down ground photographs (real meadow,
  dry grass, forest floor and leaf litter; dirt, gravel and paving), reprojected from the
  panoramas' lower halves (2 x 2 m patches) or real ground textures. The garden tiles them over
  the untraversable ground and the trail.

**Asset splits** (``SceneConfig.assets``, ``trailnav generate --assets``): every panorama and
ground photograph belongs to one *source*, the panorama or texture it was made from (the name
without its ``grass_`` / ``trail_`` prefix and its ``_0`` .. ``_3`` patch suffix). The sources in
:data:`HELDOUT_SOURCES` form the ``heldout`` split, all others the ``train`` split, and ``all``
is both. The split is fixed by name, so a model trained on ``train`` has never seen a
``heldout`` sky, meadow or trail surface. :data:`NATURAL_TRAIL_SOURCES` are the trail
photographs of unpaved ground (dirt, sand, gravel, rock) that meadow and forest trails use.

Everything is read once and cached read-only.
"""

from __future__ import annotations

import re
import typing
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError

__all__ = [
    "ASSET_SPLITS",
    "HELDOUT_SOURCES",
    "NATURAL_TRAIL_SOURCES",
    "AssetSplit",
    "PanoramaSky",
    "asset_source",
    "asset_split",
    "ground_names",
    "ground_photo",
    "panorama",
    "panorama_names",
]

ASSETS = Path(__file__).with_name("assets")
U8 = npt.NDArray[Any]

AssetSplit = Literal["all", "train", "heldout"]
ASSET_SPLITS: tuple[str, ...] = typing.get_args(AssetSplit)
# Sources of the heldout split: four panoramas (a hillside meadow, a park lawn, a grey road
# under moonlight, a city square), the forest floor of a fifth, and one sand texture, so the
# heldout split has its own skies, meadows, forest floor, dirt, gravel and paving.
HELDOUT_SOURCES = frozenset(
    {
        "hilly_terrain_01",
        "rooitou_park",
        "narrow_moonlit_road",
        "potsdamer_platz",
        "phalzer_forest_01",
        "godot_sand",
    }
)
NATURAL_TRAIL_SOURCES = frozenset(
    {"ambientcg_rock023", "godot_rock", "godot_sand", "kiara_1_dawn", "narrow_moonlit_road"}
)
_GROUND_NAME = re.compile(r"^(?:grass|trail)_(.+?)(?:_\d)?$")


def asset_source(name: str) -> str:
    """The panorama or texture a shipped asset was made from.

    Example:
        >>> asset_source("grass_hilly_terrain_01_2"), asset_source("hilly_terrain_01")
        ('hilly_terrain_01', 'hilly_terrain_01')
    """
    m = _GROUND_NAME.match(name)
    return m.group(1) if m else name


def asset_split(name: str) -> str:
    """``"heldout"`` or ``"train"``: the split a panorama or ground photograph belongs to."""
    return "heldout" if asset_source(name) in HELDOUT_SOURCES else "train"


def _in_split(name: str, split: str) -> bool:
    if split not in ASSET_SPLITS:
        raise SimError(f"unknown asset split {split!r}; choose one of {list(ASSET_SPLITS)}")
    return split == "all" or asset_split(name) == split


@dataclass(frozen=True, eq=False)
class PanoramaSky:
    """The upper hemisphere of a panorama: (H, W, 3) RGB uint8 and its (H, W) bool sky mask.

    Row 0 is the zenith, row H the horizon; column 0 is azimuth 0 (world yaw), increasing with
    yaw (counter-clockwise seen from above).
    """

    name: str
    rgb: U8
    sky: npt.NDArray[np.bool_]


def _read_rgb(path: Path) -> U8:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise SimError(f"{path}: cannot read the simulator asset (is the install complete?)")
    out = np.ascontiguousarray(img[:, :, ::-1])
    out.setflags(write=False)
    return out


@lru_cache(maxsize=4)
def panorama_names(split: AssetSplit = "all") -> tuple[str, ...]:
    """Names of the shipped panorama skies of one split (default all of them)."""
    names = sorted(p.stem for p in (ASSETS / "sky").glob("*.jpg"))
    return tuple(n for n in names if _in_split(n, split))


@lru_cache(maxsize=16)
def panorama(name: str) -> PanoramaSky:
    """A shipped panorama sky by name (see :func:`panorama_names`)."""
    if name not in panorama_names():
        raise SimError(f"unknown panorama {name!r}; choose one of {list(panorama_names())}")
    rgb = _read_rgb(ASSETS / "sky" / f"{name}.jpg")
    mask = cv2.imread(str(ASSETS / "sky" / f"{name}_mask.png"), cv2.IMREAD_GRAYSCALE)
    if mask is None or mask.shape != rgb.shape[:2]:
        raise SimError(f"{ASSETS / 'sky'}: the sky mask of {name!r} is missing or mis-sized")
    sky = mask > 127
    sky.setflags(write=False)
    return PanoramaSky(name, rgb, sky)


@lru_cache(maxsize=16)
def ground_names(
    kind: Literal["grass", "trail"], split: AssetSplit = "all", natural: bool = False
) -> tuple[str, ...]:
    """Names of the shipped ground photographs of one kind and split.

    Args:
        kind: ``grass`` (untraversable ground) or ``trail`` (trail surfaces).
        split: ``all``, ``train`` or ``heldout`` (see the module docs).
        natural: trail only: just the unpaved surfaces (:data:`NATURAL_TRAIL_SOURCES`).
    """
    names = sorted(p.stem for p in (ASSETS / "ground").glob(f"{kind}_*.jpg"))
    out = tuple(n for n in names if _in_split(n, split))
    if natural:
        out = tuple(n for n in out if asset_source(n) in NATURAL_TRAIL_SOURCES)
    return out


@lru_cache(maxsize=64)
def ground_photo(name: str) -> U8:
    """A shipped ground photograph (RGB uint8, read-only) by name."""
    path = ASSETS / "ground" / f"{name}.jpg"
    if not path.is_file():
        raise SimError(f"{path}: no such ground photograph")
    return _read_rgb(path)
