"""Polygon-labelled photos in LabelMe JSON (what LabelMe, and CVAT's LabelMe 3.0 export, write).

One JSON file per image (same stem; the image named by its ``imagePath`` or found beside it):

.. code-block:: json

    {"imagePath": "trail.jpg", "imageHeight": 480, "imageWidth": 640,
     "shapes": [{"label": "sky", "shape_type": "polygon", "points": [[0, 0], [640, 0], ...]},
                {"label": "path", "shape_type": "polygon", "points": [[210, 479], ...]}]}

The labelling convention (``docs/models.md``): draw the walkable path (``path``), the sky
(``sky``) and, where it matters, obstacles (``untraversable``) and unsure areas (``ignore``);
shapes are painted in file order, later over earlier, and pixels under no shape take
``background`` (untraversable unless the dataset says otherwise). Labels are the class names of
:data:`~trailnav.data.boxes.DEFAULT_CATEGORIES` (``path``, ``trail``, ``road``, ``grass``,
``obstacle``, ``sky``, ...) or ``ignore``; rectangles (``shape_type: rectangle``) work too.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.data.base import FilePairs, Sample, check_pair
from trailnav.data.boxes import DEFAULT_CATEGORIES
from trailnav.data.errors import DatasetError
from trailnav.data.io import image_label_paths, read_rgb
from trailnav.types import IGNORE, UNTRAVERSABLE

__all__ = ["PolygonDataset", "rasterize_labelme"]

_CATEGORIES: dict[str, int] = {**DEFAULT_CATEGORIES, "ignore": IGNORE}


def _points(shape: Mapping[str, Any], where: str) -> npt.NDArray[np.float64]:
    pts = np.asarray(shape.get("points", []), dtype=np.float64)
    kind = shape.get("shape_type", "polygon")
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise DatasetError(f"{where}: 'points' must be a list of [x, y] pairs")
    if kind == "rectangle":
        if len(pts) != 2:
            raise DatasetError(f"{where}: a rectangle needs 2 points, got {len(pts)}")
        (x0, y0), (x1, y1) = pts
        pts = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    elif kind == "polygon":
        if len(pts) < 3:
            raise DatasetError(f"{where}: a polygon needs at least 3 points, got {len(pts)}")
    else:
        raise DatasetError(f"{where}: shape_type {kind!r} is not supported (polygon, rectangle)")
    return pts


def rasterize_labelme(
    doc: Mapping[str, Any],
    height: int,
    width: int,
    *,
    where: str = "labelme",
    categories: Mapping[str, int] | None = None,
    background: int = UNTRAVERSABLE,
) -> npt.NDArray[np.uint8]:
    """Paint a LabelMe document's shapes into a (height, width) label of trailnav class ids.

    Raises:
        DatasetError: an unknown label, a malformed shape, or an image size that contradicts
            the document's ``imageHeight`` / ``imageWidth``.
    """
    cats = {k.lower(): v for k, v in (categories or _CATEGORIES).items()}
    dh, dw = doc.get("imageHeight"), doc.get("imageWidth")
    if (dh is not None and dh != height) or (dw is not None and dw != width):
        raise DatasetError(f"{where}: the JSON says {dw}x{dh} but the image is {width}x{height}")
    shapes = doc.get("shapes")
    if not isinstance(shapes, list):
        raise DatasetError(f"{where}: expected a 'shapes' list (a LabelMe JSON file)")
    label = np.full((height, width), background, dtype=np.uint8)
    for i, shape in enumerate(shapes):
        at = f"{where}: shapes[{i}]"
        name = str(shape.get("label", "")).strip().lower()
        if name not in cats:
            raise DatasetError(f"{at}: unknown label {name!r}; expected one of {sorted(cats)}")
        pts = _points(shape, at)
        # Pixel centres sit at integer coordinates (as in LabelMe's own rasteriser);
        # fillPoly takes fixed-point vertices with 4 fractional bits.
        poly = np.round(pts * 16).astype(np.int32)  # (N, 2)
        cv2.fillPoly(label, [poly], int(cats[name]), lineType=cv2.LINE_8, shift=4)
    return label


class PolygonDataset(FilePairs):
    """Images with LabelMe JSON polygons, rasterised into trailnav classes.

    Args:
        images: image folder.
        annotations: folder of ``<image stem>.json`` (default: the image folder).
        background: class of pixels under no shape.
        skip_bad: report and skip bad items instead of raising.
    """

    def __init__(
        self,
        images: str | Path,
        annotations: str | Path | None = None,
        *,
        background: int = UNTRAVERSABLE,
        skip_bad: bool = False,
    ) -> None:
        super().__init__(skip_bad=skip_bad)
        self.images_dir = Path(images)
        self.ann_dir = Path(annotations) if annotations else self.images_dir
        self.background = background
        self.items = [
            (img, ann)
            for img, ann in image_label_paths(self.images_dir, self.ann_dir, ".json")
            if ann.is_file()
        ]
        if not self.items:
            raise DatasetError(
                f"{self.images_dir}: no image has a LabelMe JSON file (<stem>.json) "
                f"in {self.ann_dir}"
            )

    def load(self, index: int) -> Sample:
        """Read image ``index`` and rasterise its polygons."""
        img_path, ann_path = self.items[index]
        image = read_rgb(img_path)
        try:
            doc = json.loads(ann_path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise DatasetError(f"{ann_path}: cannot read the LabelMe JSON ({err})") from err
        if not isinstance(doc, dict):
            raise DatasetError(f"{ann_path}: expected a JSON object with 'shapes'")
        h, w = image.shape[:2]
        label = rasterize_labelme(doc, h, w, where=str(ann_path), background=self.background)
        check_pair(image, label, str(ann_path))
        return Sample(image, label, str(img_path))
