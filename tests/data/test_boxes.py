import json

import numpy as np
import pytest

from trailnav.data import Box, BoxDataset, DatasetError, rasterize_boxes, write_rgb
from trailnav.data.writers import write_coco, write_voc, write_yolo
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE

H, W = 48, 64
NAMES = ["path", "obstacle", "sky"]
BOXES = {
    "f000.png": [("path", 20, 30, 44, 48), ("sky", 0, 0, 64, 8)],
    "f001.png": [("path", 0, 24, 32, 48), ("obstacle", 40, 10, 60, 30)],
    "f002.png": [],  # nothing labelled
}


def _images(root):
    rng = np.random.default_rng(1)
    for name in BOXES:
        write_rgb(root / "images" / name, rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
    return root / "images"


def _voc(root):
    for name, boxes in BOXES.items():
        write_voc(root / "voc" / name.replace(".png", ".xml"), name, W, H, boxes)
    return root / "voc"


def _coco(root, categories=NAMES):
    write_coco(root / "coco.json", [(n, W, H, b) for n, b in BOXES.items()], categories)
    return root / "coco.json"


def _yolo(root):
    for name, boxes in BOXES.items():
        write_yolo(root / "labels" / name.replace(".png", ".txt"), W, H, boxes, NAMES)
    return root / "labels"


def _expected(name):
    lab = np.full((H, W), IGNORE, np.uint8)
    for cat, x0, y0, x1, y1 in BOXES[name]:
        lab[y0:y1, x0:x1] = {"path": TRAVERSABLE, "obstacle": UNTRAVERSABLE, "sky": SKY}[cat]
    return lab


@pytest.mark.parametrize("fmt", ["voc", "coco", "yolo"])
def test_smoke(tmp_path, fmt):
    images = _images(tmp_path)
    ann = {"voc": _voc, "coco": _coco, "yolo": _yolo}[fmt](tmp_path)
    ds = BoxDataset(images, ann, fmt)
    assert len(ds) == 2  # the unlabelled image is dropped
    for i, name in enumerate(["f000.png", "f001.png"]):
        s = ds[i]
        assert s.name.endswith(name)
        assert s.image.shape == (H, W, 3)
        np.testing.assert_array_equal(s.label, _expected(name))
    assert len(BoxDataset(images, ann, fmt, drop_unlabelled=False)) == 3


def test_handwritten_formats(tmp_path):
    """Files as the tools write them, not by our writers: LabelImg VOC, CVAT COCO, YOLO."""
    images = _images(tmp_path)
    (tmp_path / "voc").mkdir()
    (tmp_path / "voc/f000.xml").write_text(
        "<annotation><folder>images</folder><filename>f000.png</filename>"
        "<path>/home/me/images/f000.png</path><source><database>Unknown</database></source>"
        "<size><width>64</width><height>48</height><depth>3</depth></size>"
        "<segmented>0</segmented><object><name>Trail</name><pose>Unspecified</pose>"
        "<truncated>0</truncated><difficult>0</difficult>"
        "<bndbox><xmin>10</xmin><ymin>20</ymin><xmax>30</xmax><ymax>48</ymax></bndbox>"
        "</object></annotation>"
    )
    lab = BoxDataset(images, tmp_path / "voc", "voc")[0].label
    assert (lab[20:48, 10:30] == TRAVERSABLE).all()
    assert (lab == TRAVERSABLE).sum() == 20 * 28
    coco = {
        "licenses": [{"name": "", "id": 0, "url": ""}],
        "info": {"contributor": "", "year": ""},
        "categories": [{"id": 1, "name": "trail", "supercategory": ""}],
        "images": [{"id": 7, "width": 64, "height": 48, "file_name": "images/f001.png"}],
        "annotations": [
            {
                "id": 1,
                "image_id": 7,
                "category_id": 1,
                "segmentation": [],
                "area": 200.0,
                "bbox": [2.5, 3.5, 20.0, 10.0],
                "iscrowd": 0,
                "attributes": {"occluded": False},
            }
        ],
    }
    (tmp_path / "c.json").write_text(json.dumps(coco))
    lab = BoxDataset(images, tmp_path / "c.json", "coco")[0].label
    assert (lab == TRAVERSABLE).sum() == 20 * 10
    # pixel centres inside [2.5, 22.5) x [3.5, 13.5): u 2..21, v 3..12
    assert lab[3, 2] == TRAVERSABLE and lab[12, 21] == TRAVERSABLE
    assert lab[2, 2] == IGNORE and lab[13, 21] == IGNORE and lab[3, 22] == IGNORE
    (tmp_path / "y").mkdir()
    (tmp_path / "y/f002.txt").write_text("0 0.5 0.5 0.25 0.5\n")
    lab = BoxDataset(images, tmp_path / "y", "yolo", names=["path"])[0].label
    assert (lab[12:36, 24:40] == TRAVERSABLE).all() and (lab == TRAVERSABLE).sum() == 16 * 24


def test_rasterize_overlap_is_ignore():
    lab = rasterize_boxes([Box(0, 0, 4, 4, TRAVERSABLE), Box(2, 2, 6, 6, UNTRAVERSABLE)], 6, 6)
    assert lab[0, 0] == TRAVERSABLE and lab[5, 5] == UNTRAVERSABLE
    assert (lab[2:4, 2:4] == IGNORE).all()
    # same class overlapping is fine
    lab = rasterize_boxes([Box(0, 0, 4, 4, TRAVERSABLE), Box(2, 2, 6, 6, TRAVERSABLE)], 6, 6)
    assert (lab[2:4, 2:4] == TRAVERSABLE).all()


def test_custom_categories(tmp_path):
    images = _images(tmp_path)
    ann = _coco(tmp_path, categories=NAMES)
    ds = BoxDataset(images, ann, "coco", categories={"path": TRAVERSABLE})
    assert not (ds[1].label == UNTRAVERSABLE).any()  # obstacle not mapped -> not painted


def test_exception_box_outside(tmp_path):
    images = _images(tmp_path)
    write_voc(tmp_path / "voc/f000.xml", "f000.png", W, H, [("path", 20, 30, 70, 48)])
    with pytest.raises(DatasetError, match=r"f000\.xml: box .* outside the 64x48 image"):
        BoxDataset(images, tmp_path / "voc", "voc")
    (tmp_path / "y").mkdir()
    (tmp_path / "y/f000.txt").write_text("0 0.9 0.5 0.5 0.5\n")
    ds = BoxDataset(images, tmp_path / "y", "yolo", names=["path"])
    with pytest.raises(DatasetError, match=r"f000\.txt: box .* outside"):
        ds[0]


def test_exception_coco_without_path_category(tmp_path):
    images = _images(tmp_path)
    ann = _coco(tmp_path, categories=["path", "obstacle", "sky"])
    data = json.loads(ann.read_text())
    data["categories"] = [
        {"id": 1, "name": "person"},
        {"id": 2, "name": "obstacle"},
        {"id": 3, "name": "sky"},
    ]
    ann.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=r"coco\.json: no path category.*'person'.*'trail'"):
        BoxDataset(images, ann, "coco")


def test_exception_bad_files(tmp_path):
    images = _images(tmp_path)
    (tmp_path / "voc").mkdir()
    (tmp_path / "voc/f000.xml").write_text("<annotation><object>")
    with pytest.raises(DatasetError, match=r"f000\.xml: not a valid Pascal VOC"):
        BoxDataset(images, tmp_path / "voc", "voc")
    (tmp_path / "c.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"c\.json: not a valid COCO"):
        BoxDataset(images, tmp_path / "c.json", "coco")
    with pytest.raises(DatasetError, match="not found"):
        BoxDataset(images, tmp_path / "missing.json", "coco")
    (tmp_path / "y").mkdir()
    (tmp_path / "y/f000.txt").write_text("0 0.5 0.5\n")
    with pytest.raises(DatasetError, match=r"f000\.txt:1: expected 'class x_center"):
        BoxDataset(images, tmp_path / "y", "yolo", names=["path"])
    with pytest.raises(DatasetError, match="class names not found"):
        BoxDataset(images, tmp_path / "y", "yolo")


def test_exception_missing_image_and_skip_bad(tmp_path):
    images = _images(tmp_path)
    ann = _voc(tmp_path)
    (images / "f001.png").unlink()
    with pytest.raises(DatasetError, match=r"f001\.png: image file not found"):
        BoxDataset(images, ann, "voc")
    ds = BoxDataset(images, ann, "voc", skip_bad=True)
    assert len(ds) == 1 and len(ds.bad) == 1 and "f001" in ds.bad[0].name
    (images / "f000.png").write_bytes(b"garbage")
    with pytest.raises(DatasetError, match=r"f000\.png: cannot decode"):
        ds.load(0)
