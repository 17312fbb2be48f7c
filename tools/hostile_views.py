"""What the pipeline commands on hostile views of the committed trail photos.

The scene check's known limits in docs/navigation.md. Each trail photo of
``tests/data/real_photos`` (the forest floors and the city sidewalk left out) is rotated by 90,
180 and 270 deg and colour-inverted, then streamed to the bundled int8 model's pipeline for 3 s
at 4 Hz with one grey level of sensor noise. One line a view: the statuses (T tracking,
D degraded, S searching, X stopped) and the highest forward speed. Run from the repository
root::

    python tools/hostile_views.py
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path
from trailnav.types import Frame

PHOTOS = Path(__file__).resolve().parents[1] / "tests" / "data" / "real_photos" / "images"
LETTER = {"tracking": "T", "degraded": "D", "searching": "S", "stopped": "X", "fault": "F"}


def views(img: np.ndarray) -> dict[str, np.ndarray]:
    """The photo rotated by 90, 180 and 270 deg (resized back to its size) and inverted."""
    h, w = img.shape[:2]
    turned = {f"rotated {90 * k}": np.rot90(img, k) for k in (1, 2, 3)}
    out = {name: np.ascontiguousarray(cv2.resize(v, (w, h))) for name, v in turned.items()}
    out["inverted"] = 255 - img
    return out


def main() -> None:
    """Stream every view and print what the pipeline commanded."""
    seg = OnnxSegmenter(bundled_model_path("int8"))
    rng = np.random.default_rng(0)
    tracked = 0
    for path in sorted(PHOTOS.glob("*.jpg")):
        if "forest" in path.name or "bahnhof" in path.name:
            continue
        photo = np.ascontiguousarray(cv2.imread(str(path))[:, :, ::-1])
        for name, img in views(photo).items():
            pipe = NavigationPipeline(seg)
            cmds = []
            for k in range(12):
                noisy = np.clip(img + rng.normal(0.0, 1.0, img.shape), 0, 255).astype(np.uint8)
                cmds.append(pipe.step(Frame(noisy, 0.25 * k, k)).command)
            tracked += any(c.status.value == "tracking" for c in cmds)
            statuses = "".join(LETTER[c.status.value] for c in cmds)
            print(f"{path.stem:30s} {name:12s} {statuses}  max vx {max(c.vx for c in cmds):.2f}")
    print(f"views with a TRACKING command: {tracked}")


if __name__ == "__main__":
    main()
