"""Build the photographic simulator's assets (``src/trailnav/sim/assets/``) from the source files.

Run once, from the repository root, with the Poly Haven panoramas (CC0) and the ground textures
(CC0 / MIT) in a folder laid out as ``panoramas/NAME.jpg`` and ``textures/NAME.jpg``::

    python tools/build_sim_assets.py SOURCE_DIR

It writes, for the panoramas with open sky, the upper half (sky and distant scenery, 768x192,
elevation 0-90 deg) and its sky mask (sky: smooth, bright, blue or grey pixels connected to the
zenith row); for every panorama listed in GROUND, four top-down ground patches (2 x 2 m, 256 px)
reprojected from its lower half as seen from 1.7 m; and the textures resized to 512 px.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

SKY = (
    "aristea_wreck_puresky",
    "chinese_garden",
    "dikhololo_night",
    "hilly_terrain_01",
    "immenstadter_horn",
    "kiara_1_dawn",
    "kloppenheim_05",
    "narrow_moonlit_road",
    "noon_grass",
    "potsdamer_platz",
    "rooitou_park",
)
# panorama -> what its ground is in the simulator: "grass" (untraversable) or "trail"
GROUND = {
    "dikhololo_night": "grass",
    "hilly_terrain_01": "grass",
    "immenstadter_horn": "grass",
    "kloppenheim_05": "grass",
    "noon_grass": "grass",
    "rooitou_park": "grass",
    "forest_slope": "grass",
    "phalzer_forest_01": "grass",
    "rainforest_trail": "grass",
    "kiara_1_dawn": "trail",
    "narrow_moonlit_road": "trail",
    "chinese_garden": "trail",
    "potsdamer_platz": "trail",
    "venice_sunset": "trail",
}
TEXTURES = {
    "ambientcg_ground037": "grass",
    "godot_grass": "grass",
    "godot_sand": "trail",
    "ambientcg_rock023": "trail",
    "godot_rock": "trail",
}
# patches that hold something other than ground (a pond, a bench, the sea, a bush)
EXCLUDE = {
    ("chinese_garden", 0),
    ("chinese_garden", 1),
    ("chinese_garden", 2),
    ("potsdamer_platz", 1),
    ("potsdamer_platz", 2),
    ("venice_sunset", 2),
    ("narrow_moonlit_road", 3),
}
CAMERA_HEIGHT_M = 1.7


def sky_mask(up: np.ndarray) -> np.ndarray:
    """uint8 mask (255 sky) of an RGB float image of the upper hemisphere."""
    hsv = cv2.cvtColor(up, cv2.COLOR_RGB2HSV)
    g = up.mean(2)
    mu = cv2.blur(g, (7, 7))
    sd = np.sqrt(np.maximum(cv2.blur(g * g, (7, 7)) - mu * mu, 0))
    skyish = (
        (sd < 0.035)
        & (hsv[..., 2] > 0.45)
        & ((up[..., 2] >= up[..., 1] - 0.02) | (hsv[..., 1] < 0.18))
    )
    skyish = cv2.morphologyEx(skyish.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    _, lab = cv2.connectedComponents(skyish)
    top = sorted(set(np.unique(lab[0])) - {0})
    mask = np.isin(lab, top).astype(np.uint8)
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) * 255


def ground_patch(pano: np.ndarray, az0: float, size_px: int = 256) -> np.ndarray:
    """A 2 x 2 m top-down patch, 1.2-3.2 m from the panorama's camera towards azimuth az0."""
    hp, wp = pano.shape[:2]
    s = (np.arange(size_px) + 0.5) / size_px * 2.0
    fwd, side = np.meshgrid(1.2 + s, s - 1.0, indexing="ij")  # (N, N) metres
    x = fwd * math.cos(az0) - side * math.sin(az0)
    y = fwd * math.sin(az0) + side * math.cos(az0)
    az = np.arctan2(y, x)
    el = -np.arctan2(CAMERA_HEIGHT_M, np.hypot(x, y))
    mx = ((az / (2 * math.pi)) % 1.0 * wp).astype(np.float32)
    my = ((0.5 - el / math.pi) * hp).astype(np.float32)
    return cv2.remap(pano, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_WRAP)


def main(src: Path, out: Path) -> None:
    """Write every asset from the source folder `src` into `out`."""
    (out / "sky").mkdir(parents=True, exist_ok=True)
    (out / "ground").mkdir(parents=True, exist_ok=True)
    q = [cv2.IMWRITE_JPEG_QUALITY, 88]
    for name in SKY:
        bgr = cv2.imread(str(src / "panoramas" / f"{name}.jpg"))
        up = bgr[: bgr.shape[0] // 2]
        mask = sky_mask(up[:, :, ::-1].astype(np.float32) / 255.0)
        cv2.imwrite(str(out / "sky" / f"{name}.jpg"), cv2.resize(up, (768, 192), cv2.INTER_AREA), q)
        small = cv2.resize(mask, (768, 192), interpolation=cv2.INTER_NEAREST)
        cv2.imwrite(str(out / "sky" / f"{name}_mask.png"), small)
    for name, kind in GROUND.items():
        bgr = cv2.imread(str(src / "panoramas" / f"{name}.jpg"))
        for k in range(4):
            if (name, k) in EXCLUDE:
                continue
            patch = ground_patch(bgr, az0=(k + 0.125) * math.pi / 2)
            cv2.imwrite(str(out / "ground" / f"{kind}_{name}_{k}.jpg"), patch, q)
    for name, kind in TEXTURES.items():
        bgr = cv2.imread(str(src / "textures" / f"{name}.jpg"))
        small = cv2.resize(bgr, (512, 512), interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(out / "ground" / f"{kind}_{name}.jpg"), small, q)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(__file__).resolve().parents[1] / "src/trailnav/sim/assets")
