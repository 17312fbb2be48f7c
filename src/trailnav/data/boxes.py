"""Box-labelled site data: images plus rectangles in Pascal VOC XML, COCO JSON or YOLO txt.

These are the formats LabelImg, CVAT and Label Studio export. Pixels inside boxes of a path
category become traversable, everything else is ignore (255), as in the paper's garden set;
optional boxes of untraversable and sky categories are painted too. Pixels claimed by boxes of
two different classes become ignore (the labeller contradicted themself there).

Boxes are continuous pixel coordinates ``(x0, y0, x1, y1)``; a pixel is inside when its centre
is. A box may stick out of the image by at most ``tolerance_px`` (tools differ by a pixel in
their conventions); further out is an error.

Expected layouts:

- ``voc``: ``annotations`` is a folder of ``*.xml`` (one per image); the image is
  ``images/<filename>`` from the XML, or the XML's stem with an image extension.
- ``coco``: ``annotations`` is one JSON file (``images``, ``annotations``, ``categories``);
  images are ``images/<file_name>`` (or its base name).
- ``yolo``: ``annotations`` is a folder of ``<image stem>.txt`` with lines
  ``class x_center y_center width height`` (normalised to [0, 1]); class names from ``names``
  or a ``classes.txt`` / ``obj.names`` / ``data.yaml`` file next to the labels (or one level up).
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from trailnav.config.yamlfile import read_yaml
from trailnav.data.base import Sample, SegmentationDataset
from trailnav.data.errors import DatasetError
from trailnav.data.io import IMAGE_EXTENSIONS, read_rgb
from trailnav.errors import ConfigError
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE

__all__ = [
    "DEFAULT_CATEGORIES",
    "Box",
    "BoxDataset",
    "BoxFormat",
    "rasterize_boxes",
]

BoxFormat = Literal["voc", "coco", "yolo"]

DEFAULT_CATEGORIES: dict[str, int] = {
    "path": TRAVERSABLE,
    "trail": TRAVERSABLE,
    "traversable": TRAVERSABLE,
    "road": TRAVERSABLE,
    "untraversable": UNTRAVERSABLE,
    "obstacle": UNTRAVERSABLE,
    "grass": UNTRAVERSABLE,
    "sky": SKY,
}


@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle in continuous pixel coordinates, with its trailnav class."""

    x0: float
    y0: float
    x1: float
    y1: float
    class_id: int


@dataclass(frozen=True)
class _Item:
    image: Path
    boxes: tuple[Box, ...]
    size: tuple[int, int] | None  # (width, height) the annotation declares
    source: Path  # the annotation file
    normalized: bool = False  # YOLO: boxes in [0, 1], scaled once the image size is known


def rasterize_boxes(boxes: Iterable[Box], height: int, width: int) -> npt.NDArray[np.uint8]:
    """Paint boxes into an (H, W) label of their classes; the rest is ignore (255).

    Pixels inside boxes of two different classes become ignore too.

    Example:
        >>> lab = rasterize_boxes([Box(1, 0, 3, 2, 0)], 2, 4)
        >>> lab.tolist()
        [[255, 0, 0, 255], [255, 0, 0, 255]]
    """
    label = np.full((height, width), IGNORE, dtype=np.uint8)
    claimed = np.zeros((height, width), dtype=np.uint8)  # bit per class
    for b in boxes:
        # pixel centres u + 0.5 in [x0, x1)  <=>  u in [ceil(x0 - 0.5), ceil(x1 - 0.5))
        u0, u1 = int(np.ceil(b.x0 - 0.5)), int(np.ceil(b.x1 - 0.5))
        v0, v1 = int(np.ceil(b.y0 - 0.5)), int(np.ceil(b.y1 - 0.5))
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, width), min(v1, height)
        if u1 <= u0 or v1 <= v0:
            continue
        bit = 1 << min(b.class_id, 7)
        claimed[v0:v1, u0:u1] |= bit
        label[v0:v1, u0:u1] = b.class_id
    conflict = (claimed & (claimed - 1)) != 0  # more than one bit set
    label[conflict] = IGNORE
    return label


def _check_box(box: Box, width: int, height: int, tol: float, where: str) -> None:
    if not (box.x1 > box.x0 and box.y1 > box.y0):
        raise DatasetError(
            f"{where}: empty box ({box.x0}, {box.y0}, {box.x1}, {box.y1}); "
            "expected x1 > x0 and y1 > y0"
        )
    if box.x0 < -tol or box.y0 < -tol or box.x1 > width + tol or box.y1 > height + tol:
        raise DatasetError(
            f"{where}: box ({box.x0:g}, {box.y0:g}, {box.x1:g}, {box.y1:g}) is outside the "
            f"{width}x{height} image; expected 0 <= x <= {width}, 0 <= y <= {height}"
        )


def _find_image(images_dir: Path, name: str, stem: str) -> Path:
    candidates = []
    if name:
        candidates += [images_dir / name, images_dir / Path(name).name]
    candidates += [images_dir / f"{stem}{ext}" for ext in IMAGE_EXTENSIONS]
    candidates += [images_dir / f"{stem}{ext.upper()}" for ext in IMAGE_EXTENSIONS]
    for c in candidates:
        if c.is_file():
            return c
    return candidates[0]


def _category_class(name: str, categories: Mapping[str, int]) -> int | None:
    return categories.get(name.strip().lower())


class BoxDataset(SegmentationDataset):
    """Images with box labels, rasterised into trailnav labels.

    Args:
        images: folder of images.
        annotations: VOC folder, COCO JSON file or YOLO label folder (see the module docs).
        fmt: ``"voc"``, ``"coco"`` or ``"yolo"``.
        categories: category name (case-insensitive) -> trailnav class id; boxes of other
            categories are not painted. At least one category must map to traversable.
        names: YOLO class names by index (otherwise read from classes.txt / obj.names / data.yaml).
        tolerance_px: how far a box may stick out of the image.
        drop_unlabelled: leave out images without any painted box (they carry no label).
        skip_bad: report and skip bad items instead of raising.

    Raises:
        DatasetError: a missing or malformed annotation file, a box outside the image, no path
            category in a COCO file or YOLO names, or (without ``skip_bad``) a missing image.
    """

    def __init__(
        self,
        images: str | Path,
        annotations: str | Path,
        fmt: BoxFormat,
        *,
        categories: Mapping[str, int] | None = None,
        names: Sequence[str] | None = None,
        tolerance_px: float = 1.0,
        drop_unlabelled: bool = True,
        skip_bad: bool = False,
    ) -> None:
        super().__init__(skip_bad=skip_bad)
        self.images_dir = Path(images)
        self.annotations = Path(annotations)
        self.fmt = fmt
        cats = DEFAULT_CATEGORIES if categories is None else categories
        self.categories = {k.strip().lower(): int(v) for k, v in cats.items()}
        if TRAVERSABLE not in self.categories.values():
            raise DatasetError(
                f"categories {sorted(self.categories)}: none maps to traversable ({TRAVERSABLE})"
            )
        self.tolerance_px = tolerance_px
        if not self.images_dir.is_dir():
            raise DatasetError(f"{self.images_dir}: image folder not found")
        if fmt == "voc":
            raw = self._parse_voc()
        elif fmt == "coco":
            raw = self._parse_coco()
        elif fmt == "yolo":
            raw = self._parse_yolo(names)
        else:
            raise DatasetError(f"unknown box format {fmt!r}; expected 'voc', 'coco' or 'yolo'")
        self.items: list[_Item] = []
        for item in raw:
            try:
                self._check_item(item)
            except DatasetError as err:
                if not skip_bad:
                    raise
                self.report(str(item.source), err)
                continue
            if drop_unlabelled and not item.boxes:
                continue
            self.items.append(item)
        if not self.items:
            raise DatasetError(
                f"{self.annotations}: no labelled images found "
                f"(categories {sorted(self.categories)})"
            )

    # -- parsing ------------------------------------------------------------------------------

    def _check_item(self, item: _Item) -> None:
        if not item.image.is_file():
            raise DatasetError(f"{item.image}: image file not found (annotated in {item.source})")
        if item.size is not None and not item.normalized:
            for b in item.boxes:
                _check_box(b, item.size[0], item.size[1], self.tolerance_px, str(item.source))

    def _parse_voc(self) -> list[_Item]:
        ann_dir = self.annotations
        if not ann_dir.is_dir():
            raise DatasetError(f"{ann_dir}: VOC annotation folder not found")
        files = sorted(ann_dir.glob("*.xml"))
        if not files:
            raise DatasetError(f"{ann_dir}: no Pascal VOC *.xml files found")
        items = []
        for f in files:
            try:
                items.append(self._parse_voc_file(f))
            except DatasetError as err:
                if not self.skip_bad:
                    raise
                self.report(str(f), err)
        return items

    def _parse_voc_file(self, f: Path) -> _Item:
        try:
            root = ET.parse(f).getroot()
        except (ET.ParseError, OSError) as err:
            raise DatasetError(f"{f}: not a valid Pascal VOC XML file ({err})") from err
        if root.tag != "annotation":
            raise DatasetError(f"{f}: root element is <{root.tag}>; expected <annotation> (VOC)")
        size = None
        size_el = root.find("size")
        try:
            if size_el is not None:
                w, h = (
                    int(float(size_el.findtext("width", "0"))),
                    int(float(size_el.findtext("height", "0"))),
                )
                size = (w, h) if w > 0 and h > 0 else None
            boxes = []
            for obj in root.findall("object"):
                cls = _category_class(obj.findtext("name", ""), self.categories)
                bb = obj.find("bndbox")
                if cls is None or bb is None:
                    continue
                x0, y0, x1, y1 = (
                    float(bb.findtext(k, "nan")) for k in ("xmin", "ymin", "xmax", "ymax")
                )
                if not np.isfinite([x0, y0, x1, y1]).all():
                    raise ValueError("bndbox needs xmin, ymin, xmax, ymax")
                boxes.append(Box(x0, y0, x1, y1, cls))
        except ValueError as err:
            raise DatasetError(f"{f}: malformed VOC annotation ({err})") from err
        image = _find_image(self.images_dir, root.findtext("filename", "") or "", f.stem)
        return _Item(image, tuple(boxes), size, f)

    def _parse_coco(self) -> list[_Item]:
        f = self.annotations
        try:
            data = json.loads(f.read_text())
        except FileNotFoundError as err:
            raise DatasetError(f"{f}: COCO annotation file not found") from err
        except (OSError, ValueError) as err:
            raise DatasetError(f"{f}: not a valid COCO JSON file ({err})") from err
        if not isinstance(data, dict) or not all(
            isinstance(data.get(k), list) for k in ("images", "annotations", "categories")
        ):
            raise DatasetError(
                f"{f}: expected a COCO object with 'images', 'annotations' and 'categories' lists"
            )
        try:
            cat_names = {int(c["id"]): str(c["name"]) for c in data["categories"]}
            cat_class = {
                cid: cls
                for cid, name in cat_names.items()
                if (cls := _category_class(name, self.categories)) is not None
            }
            if TRAVERSABLE not in cat_class.values():
                raise DatasetError(
                    f"{f}: no path category; the file has {sorted(cat_names.values())}, expected "
                    f"one of {sorted(k for k, v in self.categories.items() if v == TRAVERSABLE)} "
                    "(set categories= to map yours)"
                )
            boxes: dict[int, list[Box]] = {}
            for a in data["annotations"]:
                cls = cat_class.get(int(a["category_id"]))
                if cls is None:
                    continue
                x, y, w, h = (float(v) for v in a["bbox"])
                boxes.setdefault(int(a["image_id"]), []).append(Box(x, y, x + w, y + h, cls))
            items = []
            for im in sorted(data["images"], key=lambda im: str(im["file_name"])):
                name = str(im["file_name"])
                w, h = int(im.get("width", 0) or 0), int(im.get("height", 0) or 0)
                path = _find_image(self.images_dir, name, Path(name).stem)
                size = (w, h) if w > 0 and h > 0 else None
                items.append(_Item(path, tuple(boxes.get(int(im["id"]), ())), size, f))
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, DatasetError):
                raise
            raise DatasetError(f"{f}: malformed COCO annotation ({err!r})") from err
        return items

    def _yolo_names(self, names: Sequence[str] | None) -> list[str]:
        if names:
            return list(names)
        for folder in (self.annotations, self.annotations.parent):
            for fname in ("classes.txt", "obj.names"):
                p = folder / fname
                if p.is_file():
                    return [ln.strip() for ln in p.read_text().splitlines() if ln.strip()]
            p = folder / "data.yaml"
            if p.is_file():
                try:
                    data: Any = read_yaml(p) or {}
                except ConfigError as err:
                    raise DatasetError(str(err)) from err
                if not isinstance(data, dict):
                    raise DatasetError(f"{p}: expected a mapping with a 'names' list or mapping")
                raw = data.get("names")
                if isinstance(raw, dict):
                    return [str(raw[k]) for k in sorted(raw, key=int)]
                if isinstance(raw, list):
                    return [str(n) for n in raw]
                raise DatasetError(f"{p}: expected a 'names' list or mapping")
        raise DatasetError(
            f"{self.annotations}: YOLO class names not found; pass names= or put a classes.txt, "
            "obj.names or data.yaml next to the labels"
        )

    def _parse_yolo(self, names: Sequence[str] | None) -> list[_Item]:
        ann_dir = self.annotations
        if not ann_dir.is_dir():
            raise DatasetError(f"{ann_dir}: YOLO label folder not found")
        class_names = self._yolo_names(names)
        idx_class = {
            i: cls
            for i, n in enumerate(class_names)
            if (cls := _category_class(n, self.categories)) is not None
        }
        if TRAVERSABLE not in idx_class.values():
            raise DatasetError(
                f"{ann_dir}: no path class among the YOLO names {class_names}; expected one of "
                f"{sorted(k for k, v in self.categories.items() if v == TRAVERSABLE)}"
            )
        images = sorted(
            p for p in self.images_dir.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS
        )
        items = []
        for img in images:
            txt = ann_dir / f"{img.stem}.txt"
            boxes: list[Box] = []
            try:
                if txt.is_file():
                    boxes = self._parse_yolo_file(txt, idx_class, len(class_names))
            except DatasetError as err:
                if not self.skip_bad:
                    raise
                self.report(str(txt), err)
                continue
            items.append(_Item(img, tuple(boxes), None, txt if txt.is_file() else img, True))
        return items

    def _parse_yolo_file(self, txt: Path, idx_class: dict[int, int], n_names: int) -> list[Box]:
        boxes = []
        for lineno, line in enumerate(txt.read_text().splitlines(), 1):
            parts = line.split()
            if not parts:
                continue
            try:
                if len(parts) != 5:
                    raise ValueError(f"{len(parts)} fields")
                k = int(parts[0])
                xc, yc, w, h = (float(v) for v in parts[1:])
            except ValueError as err:
                raise DatasetError(
                    f"{txt}:{lineno}: expected 'class x_center y_center width height', got {line!r}"
                ) from err
            if not 0 <= k < n_names:
                raise DatasetError(f"{txt}:{lineno}: class index {k} not in the {n_names} names")
            if k in idx_class:
                boxes.append(Box(xc - w / 2, yc - h / 2, xc + w / 2, yc + h / 2, idx_class[k]))
        return boxes

    # -- items --------------------------------------------------------------------------------

    def __len__(self) -> int:
        """Number of labelled images."""
        return len(self.items)

    def item_name(self, index: int) -> str:
        """The image path."""
        return str(self.items[index].image)

    def boxes(self, index: int) -> tuple[Box, ...]:
        """The boxes of item ``index`` as annotated (YOLO: normalised)."""
        return self.items[index].boxes

    def load(self, index: int) -> Sample:
        """Read image ``index`` and rasterise its boxes."""
        item = self.items[index]
        image = read_rgb(item.image)
        h, w = image.shape[:2]
        boxes: Sequence[Box] = item.boxes
        if item.normalized:
            boxes = [Box(b.x0 * w, b.y0 * h, b.x1 * w, b.y1 * h, b.class_id) for b in boxes]
        elif item.size is not None and item.size != (w, h):
            raise DatasetError(
                f"{item.source}: annotation says {item.size[0]}x{item.size[1]} but "
                f"{item.image} is {w}x{h}; expected the annotated image"
            )
        for b in boxes:
            _check_box(b, w, h, self.tolerance_px, str(item.source))
        return Sample(image, rasterize_boxes(boxes, h, w), str(item.image))
