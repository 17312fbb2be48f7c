"""Writing data in the real formats the loaders read (for generated data and tests).

The simulator's dataset generator and the tests use these, so synthetic data goes through the
same loaders as real data: Cityscapes layout with labelIds PNGs, Pascal VOC XML (as LabelImg
writes it), COCO JSON (as CVAT and Label Studio export it) and YOLO txt (+ classes.txt).
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.data.io import write_label, write_rgb

__all__ = ["NamedBox", "write_cityscapes_pair", "write_coco", "write_voc", "write_yolo"]

# (category name, x0, y0, x1, y1) in continuous pixel coordinates
NamedBox = tuple[str, float, float, float, float]


def write_cityscapes_pair(
    root: str | Path,
    split: str,
    city: str,
    frame: str,
    image: npt.NDArray[np.uint8],
    label_ids: npt.NDArray[np.uint8],
) -> tuple[Path, Path]:
    """Write ``{city}_{frame}_leftImg8bit.png`` and ``..._gtFine_labelIds.png`` under ``root``.

    Args:
        root: dataset root (gets ``leftImg8bit/`` and ``gtFine/``).
        split: ``train``, ``val`` or ``test``.
        city: city folder name.
        frame: the ``{seq}_{frame}`` part, e.g. ``"000000_000019"``.
        image: RGB uint8 (H, W, 3).
        label_ids: uint8 (H, W) Cityscapes label ids (0-33).

    Returns:
        (image path, label path).
    """
    root = Path(root)
    stem = f"{city}_{frame}"
    img = root / "leftImg8bit" / split / city / f"{stem}_leftImg8bit.png"
    lab = root / "gtFine" / split / city / f"{stem}_gtFine_labelIds.png"
    write_rgb(img, image)
    write_label(lab, label_ids)
    return img, lab


def write_voc(
    path: str | Path, filename: str, width: int, height: int, boxes: Sequence[NamedBox]
) -> None:
    """Write one Pascal VOC XML annotation (LabelImg's layout)."""
    root = ET.Element("annotation")
    ET.SubElement(root, "folder").text = "images"
    ET.SubElement(root, "filename").text = filename
    size = ET.SubElement(root, "size")
    for k, v in (("width", width), ("height", height), ("depth", 3)):
        ET.SubElement(size, k).text = str(v)
    ET.SubElement(root, "segmented").text = "0"
    for name, x0, y0, x1, y1 in boxes:
        obj = ET.SubElement(root, "object")
        ET.SubElement(obj, "name").text = name
        ET.SubElement(obj, "pose").text = "Unspecified"
        ET.SubElement(obj, "truncated").text = "0"
        ET.SubElement(obj, "difficult").text = "0"
        bb = ET.SubElement(obj, "bndbox")
        for key, coord in (("xmin", x0), ("ymin", y0), ("xmax", x1), ("ymax", y1)):
            ET.SubElement(bb, key).text = f"{coord:g}"
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=False)


def write_coco(
    path: str | Path,
    images: Sequence[tuple[str, int, int, Sequence[NamedBox]]],
    categories: Sequence[str],
) -> None:
    """Write a COCO detection JSON.

    Args:
        path: output file.
        images: (file_name, width, height, boxes) per image.
        categories: category names (ids 1..n in this order, as CVAT numbers them).
    """
    cat_id = {n: i + 1 for i, n in enumerate(categories)}
    out_images: list[dict[str, Any]] = []
    anns: list[dict[str, Any]] = []
    for i, (fname, w, h, boxes) in enumerate(images, 1):
        out_images.append({"id": i, "file_name": fname, "width": w, "height": h})
        for name, x0, y0, x1, y1 in boxes:
            bw, bh = x1 - x0, y1 - y0
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": i,
                    "category_id": cat_id[name],
                    "bbox": [x0, y0, bw, bh],
                    "area": bw * bh,
                    "iscrowd": 0,
                    "segmentation": [],
                }
            )
    data = {
        "info": {"description": "trailnav"},
        "licenses": [],
        "images": out_images,
        "annotations": anns,
        "categories": [{"id": cat_id[n], "name": n, "supercategory": ""} for n in categories],
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))


def write_yolo(
    path: str | Path, width: int, height: int, boxes: Sequence[NamedBox], names: Sequence[str]
) -> None:
    """Write one YOLO label file and ``classes.txt`` beside it (LabelImg's YOLO layout)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    for name, x0, y0, x1, y1 in boxes:
        xc, yc = (x0 + x1) / 2 / width, (y0 + y1) / 2 / height
        lines.append(
            f"{list(names).index(name)} {xc:.6f} {yc:.6f} {(x1 - x0) / width:.6f} "
            f"{(y1 - y0) / height:.6f}"
        )
    path.write_text("\n".join(lines) + ("\n" if lines else ""))
    (path.parent / "classes.txt").write_text("\n".join(names) + "\n")
