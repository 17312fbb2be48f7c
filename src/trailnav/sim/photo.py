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

Everything is read once and cached read-only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError

__all__ = ["PanoramaSky", "ground_names", "ground_photo", "panorama", "panorama_names"]

ASSETS = Path(__file__).with_name("assets")
U8 = npt.NDArray[Any]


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


@lru_cache(maxsize=1)
def panorama_names() -> tuple[str, ...]:
    """Names of the shipped panorama skies."""
    return tuple(sorted(p.stem for p in (ASSETS / "sky").glob("*.jpg")))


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


@lru_cache(maxsize=2)
def ground_names(kind: Literal["grass", "trail"]) -> tuple[str, ...]:
    """Names of the shipped ground photographs of one kind."""
    return tuple(sorted(p.stem for p in (ASSETS / "ground").glob(f"{kind}_*.jpg")))


@lru_cache(maxsize=64)
def ground_photo(name: str) -> U8:
    """A shipped ground photograph (RGB uint8, read-only) by name."""
    path = ASSETS / "ground" / f"{name}.jpg"
    if not path.is_file():
        raise SimError(f"{path}: no such ground photograph")
    return _read_rgb(path)
