"""Relabelling public datasets into trailnav's classes (traversable / untraversable / sky / ignore).

Cityscapes uses the official label table of ``cityscapesscripts.helpers.labels`` (34 label ids,
0-33, in the ``*_gtFine_labelIds.png`` files). Every choice, by category:

- ``void`` (unlabeled, ego vehicle, rectification border, out of roi, static, dynamic, ground)
  -> ignore (255). "ground" is walkable but its annotation covers anything non-road underfoot,
  "static"/"dynamic" are unclassified objects: they teach nothing reliable.
- ``flat``: road, sidewalk -> traversable (the paper). **parking -> traversable**: a paved,
  walkable surface that looks like road. **rail track -> untraversable**: gravel between rails
  is a hazard for a small robot, and gravel garden paths are covered by the site data.
- ``construction``, ``object``, ``human``, ``vehicle`` -> untraversable (including guard rail,
  bridge, tunnel, polegroup, caravan, trailer, which Cityscapes ignores in its own evaluation).
- ``nature``: vegetation and **terrain -> untraversable** (the paper: "objects like person,
  vegetation and terrain are classified as untraversable"; terrain is grass and soil, which in a
  garden is exactly what the robot must keep off).
- ``sky`` -> sky.
- ``license plate`` (id -1) never appears in labelIds images.

Any of these can be changed by name with ``overrides``, e.g. ``{"parking": IGNORE}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt

from trailnav.data.errors import DatasetError
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE

__all__ = [
    "CITYSCAPES_SKY",
    "CITYSCAPES_TRAVERSABLE",
    "CLASS_BY_NAME",
    "INVALID",
    "apply_lut",
    "cityscapes_lut",
    "cityscapes_mapping",
    "class_id",
]

CITYSCAPES_TRAVERSABLE = ("road", "sidewalk", "parking")
CITYSCAPES_SKY = ("sky",)
CITYSCAPES_IGNORE_CATEGORIES = ("void",)
CLASS_BY_NAME = {
    "traversable": TRAVERSABLE,
    "untraversable": UNTRAVERSABLE,
    "sky": SKY,
    "ignore": IGNORE,
}
INVALID = -1  # lookup-table entry of a value that is not in the source label table


def class_id(value: int | str, where: str = "") -> int:
    """A trailnav class id from an id (0, 1, 2, 255) or a name ("traversable", ..., "ignore")."""
    if isinstance(value, str):
        key = value.strip().lower()
        if key not in CLASS_BY_NAME:
            raise DatasetError(
                f"{where}unknown class {value!r}; expected one of {list(CLASS_BY_NAME)}"
            )
        return CLASS_BY_NAME[key]
    if isinstance(value, bool) or value not in CLASS_BY_NAME.values():
        raise DatasetError(
            f"{where}class id {value!r} is not a trailnav class; expected 0, 1, 2 or 255"
        )
    return int(value)


def cityscapes_mapping(overrides: Mapping[str, int | str] | None = None) -> dict[int, int]:
    """Cityscapes label id -> trailnav class id, from the official label table.

    Args:
        overrides: label name -> class (id or name), applied after the defaults above.

    Raises:
        DatasetError: ``cityscapesscripts`` is not installed, or an override names no label.
    """
    try:
        from cityscapesscripts.helpers.labels import labels
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise DatasetError(
            "the Cityscapes label table needs the cityscapesscripts package: "
            "pip install cityscapesscripts"
        ) from err
    by_name = {lab.name: lab for lab in labels}
    out: dict[int, int] = {}
    for lab in labels:
        if lab.id < 0:
            continue
        if lab.category in CITYSCAPES_IGNORE_CATEGORIES:
            out[lab.id] = IGNORE
        elif lab.name in CITYSCAPES_TRAVERSABLE:
            out[lab.id] = TRAVERSABLE
        elif lab.name in CITYSCAPES_SKY:
            out[lab.id] = SKY
        else:
            out[lab.id] = UNTRAVERSABLE
    for name, cls in (overrides or {}).items():
        if name not in by_name:
            raise DatasetError(
                f"override: {name!r} is not a Cityscapes label; see {sorted(by_name)}"
            )
        out[by_name[name].id] = class_id(cls, "override: ")
    return out


def cityscapes_lut(overrides: Mapping[str, int | str] | None = None) -> npt.NDArray[np.int16]:
    """A 256-entry lookup table over label ids; values not in the table map to :data:`INVALID`."""
    lut = np.full(256, INVALID, dtype=np.int16)
    for src, dst in cityscapes_mapping(overrides).items():
        lut[src] = dst
    return lut


def apply_lut(
    label: npt.NDArray[np.uint8],
    lut: npt.NDArray[np.int16],
    path: str | Path,
    hint: str = "",
) -> npt.NDArray[np.uint8]:
    """Map a uint8 id image through ``lut``; values missing from the table raise DatasetError.

    Args:
        label: (H, W) uint8 source ids.
        lut: (256,) int16 table, :data:`INVALID` for ids not in the source table.
        path: the label file, for the error message.
        hint: appended to the error message (what the file may be instead).
    """
    out = lut[label]  # (H, W) int16
    bad = out == INVALID
    if bad.any():
        values = sorted({int(v) for v in np.unique(label[bad])})
        shown = ", ".join(str(v) for v in values[:8]) + (", ..." if len(values) > 8 else "")
        raise DatasetError(
            f"{path}: label value(s) {shown} not in the label table{'; ' + hint if hint else ''}"
        )
    return out.astype(np.uint8)
