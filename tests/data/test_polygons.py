"""LabelMe polygon labels and the committed real-photo development set."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from trailnav.data.errors import DatasetError
from trailnav.data.polygons import PolygonDataset, rasterize_labelme
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE

REAL = Path(__file__).parent / "real_photos"


def _doc(shapes, h=40, w=60):
    return {"imageHeight": h, "imageWidth": w, "shapes": shapes}


def test_shapes_paint_in_order_over_the_background():
    doc = _doc(
        [
            {"label": "sky", "points": [[0, 0], [59, 0], [59, 9], [0, 9]]},
            {"label": "path", "points": [[20, 39], [30, 20], [40, 39]]},
            {"label": "ignore", "shape_type": "rectangle", "points": [[28, 30], [32, 34]]},
        ]
    )
    lab = rasterize_labelme(doc, 40, 60)
    assert lab[0, 0] == SKY and lab[9, 59] == SKY and lab[10, 0] == UNTRAVERSABLE
    assert lab[38, 30] == TRAVERSABLE and lab[38, 5] == UNTRAVERSABLE
    assert lab[32, 30] == IGNORE  # painted last, over the path


def test_exception(tmp_path):
    with pytest.raises(DatasetError, match="unknown label 'lava'"):
        rasterize_labelme(_doc([{"label": "lava", "points": [[0, 0], [5, 0], [5, 5]]}]), 40, 60)
    with pytest.raises(DatasetError, match="at least 3 points"):
        rasterize_labelme(_doc([{"label": "path", "points": [[0, 0], [5, 0]]}]), 40, 60)
    with pytest.raises(DatasetError, match="the JSON says 60x40 but the image is 64x48"):
        rasterize_labelme(_doc([]), 48, 64)
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((40, 60, 3), np.uint8))
    (tmp_path / "a.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"a\.json: cannot read the LabelMe JSON"):
        PolygonDataset(tmp_path).load(0)
    (tmp_path / "a.json").write_text(json.dumps(_doc([{"label": "path", "points": [[0, 0]]}])))
    ds = PolygonDataset(tmp_path, skip_bad=True)
    with pytest.raises(DatasetError, match="at least 3 points"):
        ds.load(0)


def test_images_without_a_json_are_left_out_and_a_missing_folder_is_named(tmp_path):
    for stem in ("a", "b"):
        cv2.imwrite(str(tmp_path / f"{stem}.png"), np.zeros((40, 60, 3), np.uint8))
    (tmp_path / "b.json").write_text(json.dumps(_doc([])))
    ds = PolygonDataset(tmp_path)
    assert [(i.name, a.name) for i, a in ds.items] == [("b.png", "b.json")]
    assert (ds[0].label == UNTRAVERSABLE).all()
    with pytest.raises(DatasetError, match=r"labels: folder not found"):
        PolygonDataset(tmp_path, tmp_path / "labels")
    (tmp_path / "b.json").unlink()
    with pytest.raises(DatasetError, match=r"no image has a LabelMe JSON file"):
        PolygonDataset(tmp_path)


def test_real_photo_development_set_is_labelled():
    """Every committed photo has a label; each trail photo labels a trail in its lower half."""
    ds = PolygonDataset(REAL / "images", REAL / "labels")
    assert len(ds) == len(list((REAL / "images").glob("*.jpg"))) == 10
    for i in range(len(ds)):
        s = ds[i]
        assert s.label.shape == s.image.shape[:2]
        if "forest" not in s.name:  # the two forest-floor photos have no path
            h = s.label.shape[0]
            assert (s.label[h // 2 :] == TRAVERSABLE).mean() > 0.15, s.name
