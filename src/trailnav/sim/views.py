"""Labelled perspective views cut from real panoramas: real images for training.

Some of the shipped panoramas hold real paths seen from about 1.7 m (a forest trail of rock
slabs and steps, the pebble paths of a garden) or real meadows with no path at all. Each is
shipped whole in ``trailnav/sim/assets/views/`` (``NAME.jpg``, Poly Haven, CC0) with its labels
as LabelMe polygons drawn on the equirectangular image (``NAME.json``, the convention of the
real-photo development set: ``path``, ``untraversable``, ``ignore``; the tripod blur at the
nadir is ``ignore``). The sky comes from the computed sky mask of the panorama where the
simulator ships one (``assets/sky/NAME_mask.png``); panoramas without one mark their upper part
``ignore`` in the JSON.

:func:`perspective_view` looks every pixel of a pinhole camera up in the panorama by its ray,
for any heading, pitch and roll, so one labelled panorama gives views of its paths from every
direction, with labels exact to the polygons. :func:`write_views` writes a dataset of them in
the full-label layout of ``trailnav generate`` (``images/``, ``labels/``, ``mapping.yaml``),
which the ``masks`` loader reads.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.data.io import write_label, write_rgb
from trailnav.data.polygons import rasterize_labelme
from trailnav.errors import SimError
from trailnav.sim.photo import ASSETS, AssetSplit, asset_split, panorama, panorama_names
from trailnav.types import IGNORE, SKY, UNTRAVERSABLE

__all__ = [
    "ViewConfig",
    "labelled_panorama",
    "perspective_view",
    "view_names",
    "write_views",
]

VIEWS = ASSETS / "views"
_UNDRAWN = 254  # under no polygon: keeps the sky mask's class (no trailnav class has this id)
U8 = npt.NDArray[Any]

# the label PNGs hold trailnav class ids directly (the same file as `trailnav generate` writes)
MAPPING_YAML = """\
# trailnav generate --domain views: the label PNGs hold trailnav class ids directly
ids: {0: traversable, 1: untraversable, 2: sky, 255: ignore}
default: error
"""


@lru_cache(maxsize=4)
def view_names(split: AssetSplit = "all") -> tuple[str, ...]:
    """Names of the shipped labelled panoramas of one asset split (default all of them)."""
    names = sorted(p.stem for p in VIEWS.glob("*.json"))
    return tuple(n for n in names if split == "all" or asset_split(n) == split)


@lru_cache(maxsize=8)
def labelled_panorama(name: str) -> tuple[U8, U8]:
    """A shipped panorama and its (H, W) label of trailnav class ids, both read-only.

    Raises:
        SimError: an unknown name, or assets that are missing or disagree in size.
    """
    if name not in view_names():
        raise SimError(f"unknown labelled panorama {name!r}; choose one of {list(view_names())}")
    img = cv2.imread(str(VIEWS / f"{name}.jpg"), cv2.IMREAD_COLOR)
    if img is None:
        raise SimError(f"{VIEWS / name}.jpg: cannot read the panorama (is the install complete?)")
    rgb = np.ascontiguousarray(img[:, :, ::-1])
    h, w = rgb.shape[:2]
    label = np.full((h, w), UNTRAVERSABLE, np.uint8)
    if name in panorama_names():
        sky = cv2.resize(
            panorama(name).sky.astype(np.uint8), (w, h // 2), interpolation=cv2.INTER_NEAREST
        )
        label[: h // 2][sky > 0] = SKY
    doc = json.loads((VIEWS / f"{name}.json").read_text())
    painted = rasterize_labelme(doc, h, w, where=str(VIEWS / f"{name}.json"), background=_UNDRAWN)
    label = np.where(painted == _UNDRAWN, label, painted).astype(np.uint8)
    rgb.setflags(write=False)
    label.setflags(write=False)
    return rgb, label


def perspective_view(
    rgb: U8,
    label: U8,
    *,
    yaw_deg: float,
    pitch_deg: float,
    roll_deg: float,
    hfov_deg: float,
    width_px: int,
    height_px: int,
) -> tuple[U8, U8]:
    """A pinhole camera's image and label looked up in an equirectangular panorama.

    Args:
        rgb, label: the panorama (H, W, 3) and its (H, W) class ids; column 0 is azimuth 0,
            row 0 the zenith.
        yaw_deg: heading of the optical axis (azimuth, increasing with the column).
        pitch_deg: tilt of the optical axis below the horizon (positive looks down).
        roll_deg: rotation about the optical axis (positive turns the image clockwise).
        hfov_deg: horizontal field of view; the vertical one follows from the aspect ratio.
        width_px, height_px: the view's size.

    Returns:
        The view (height_px, width_px, 3), bilinear, and its label, nearest-neighbour.
    """
    if not 1.0 <= hfov_deg <= 170.0:
        raise SimError(f"perspective_view: hfov_deg must be in [1, 170], got {hfov_deg}")
    if width_px < 1 or height_px < 1:
        raise SimError(f"perspective_view: size must be positive, got {width_px}x{height_px}")
    ph, pw = label.shape
    f = 0.5 * width_px / math.tan(math.radians(hfov_deg) / 2.0)
    u, v = np.meshgrid(
        np.arange(width_px, dtype=np.float64) + 0.5 - width_px / 2.0,
        np.arange(height_px, dtype=np.float64) + 0.5 - height_px / 2.0,
    )
    # camera frame: x right, y down, z forward; roll about z, then pitch about x
    r = math.radians(roll_deg)
    x = u * math.cos(r) - v * math.sin(r)
    y = u * math.sin(r) + v * math.cos(r)
    z = np.full_like(x, f)
    p = math.radians(pitch_deg)
    y, z = y * math.cos(p) + z * math.sin(p), -y * math.sin(p) + z * math.cos(p)
    azimuth = math.radians(yaw_deg) + np.arctan2(x, z)
    elevation = np.arctan2(-y, np.hypot(x, z))
    map_x = ((azimuth / (2.0 * math.pi)) % 1.0 * pw - 0.5).astype(np.float32)
    map_y = np.clip((0.5 - elevation / math.pi) * ph - 0.5, 0, ph - 1).astype(np.float32)
    view: U8 = cv2.remap(rgb, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    lab: U8 = cv2.remap(label, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_WRAP)
    return view, lab


@dataclass(frozen=True)
class ViewConfig:
    """What :func:`write_views` draws: a robot-like camera's pose ranges (degrees)."""

    pitch_deg: tuple[float, float] = (12.0, 35.0)
    roll_deg: tuple[float, float] = (-5.0, 5.0)
    hfov_deg: tuple[float, float] = (55.0, 80.0)


def write_views(
    out: Path,
    n: int,
    *,
    seed: int = 0,
    width_px: int = 320,
    height_px: int = 240,
    names: tuple[str, ...] | None = None,
    assets: AssetSplit = "all",
) -> dict[str, Any]:
    """Write ``n`` labelled views (random panorama, heading, pitch, roll, field of view).

    ``names`` picks the panoramas, else ``assets`` their split (``sim/photo.py``). Views that
    are more than half ``ignore`` are drawn again. Returns the manifest, also written to
    ``out/manifest.json``.
    """
    if n < 1:
        raise SimError(f"write_views: n must be >= 1, got {n}")
    names = names or view_names(assets)
    if not names:
        raise SimError(f"write_views: no labelled panorama in the {assets!r} asset split")
    rng = np.random.default_rng(seed)
    cfg = ViewConfig()
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "labels").mkdir(parents=True, exist_ok=True)
    frames: list[dict[str, Any]] = []
    while len(frames) < n:
        name = names[int(rng.integers(len(names)))]
        pose = {
            "yaw_deg": float(rng.uniform(0.0, 360.0)),
            "pitch_deg": float(rng.uniform(*cfg.pitch_deg)),
            "roll_deg": float(rng.uniform(*cfg.roll_deg)),
            "hfov_deg": float(rng.uniform(*cfg.hfov_deg)),
        }
        pano_rgb, pano_label = labelled_panorama(name)
        rgb, lab = perspective_view(
            pano_rgb,
            pano_label,
            yaw_deg=pose["yaw_deg"],
            pitch_deg=pose["pitch_deg"],
            roll_deg=pose["roll_deg"],
            hfov_deg=pose["hfov_deg"],
            width_px=width_px,
            height_px=height_px,
        )
        if (lab == IGNORE).mean() > 0.5:
            continue
        stem = f"view_{len(frames):05d}"
        write_rgb(out / "images" / f"{stem}.png", rgb)
        write_label(out / "labels" / f"{stem}.png", lab)
        frames.append({"image": f"images/{stem}.png", "panorama": name, **pose})
    (out / "mapping.yaml").write_text(MAPPING_YAML)
    manifest = {"domain": "views", "seed": seed, "n": n, "assets": assets, "frames": frames}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return manifest
