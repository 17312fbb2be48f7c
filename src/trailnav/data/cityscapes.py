"""Cityscapes in its real directory layout, relabelled into trailnav's classes.

Layout (as downloaded)::

    ROOT/leftImg8bit/{split}/{city}/{city}_{seq}_{frame}_leftImg8bit.png
    ROOT/gtFine/{split}/{city}/{city}_{seq}_{frame}_gtFine_labelIds.png

Only ``*_gtFine_labelIds.png`` is used (not ``_color``, ``_instanceIds`` or ``_labelTrainIds``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from trailnav.data.base import FilePairs, Sample, check_pair
from trailnav.data.errors import DatasetError
from trailnav.data.io import read_label, read_rgb
from trailnav.data.taxonomy import apply_lut, cityscapes_lut

__all__ = ["CityscapesDataset"]

_IMG_SUFFIX = "_leftImg8bit.png"
_LABEL_SUFFIX = "_gtFine_labelIds.png"
_HINT = "is this a labelIds image (not color or trainIds)?"


class CityscapesDataset(FilePairs):
    """Cityscapes fine annotations of one split, as trailnav classes.

    Args:
        root: the folder that holds ``leftImg8bit/`` and ``gtFine/``.
        split: ``train``, ``val`` or ``test`` (any folder name under ``leftImg8bit/``).
        overrides: Cityscapes label name -> trailnav class, see :mod:`trailnav.data.taxonomy`.
        skip_bad: report and skip images without a label file or with a bad label.

    Raises:
        DatasetError: the layout is not there, or (without ``skip_bad``) a label file is missing.
    """

    def __init__(
        self,
        root: str | Path,
        split: str = "train",
        *,
        overrides: Mapping[str, int | str] | None = None,
        skip_bad: bool = False,
    ) -> None:
        super().__init__(skip_bad=skip_bad)
        self.root = Path(root)
        self.split = split
        self.lut = cityscapes_lut(overrides)
        img_dir = self.root / "leftImg8bit" / split
        if not img_dir.is_dir():
            raise DatasetError(
                f"{img_dir}: not found; expected the Cityscapes layout "
                f"ROOT/leftImg8bit/{split}/CITY/*{_IMG_SUFFIX} with ROOT/gtFine/{split}/..."
            )
        labels = self.root / "gtFine" / split
        pairs = [
            (img, labels / img.parent.name / f"{img.name[: -len(_IMG_SUFFIX)]}{_LABEL_SUFFIX}")
            for img in sorted(img_dir.glob(f"*/*{_IMG_SUFFIX}"))
        ]
        self.items = self._labelled(pairs, "label")
        if not self.items:
            raise DatasetError(f"{img_dir}: no *{_IMG_SUFFIX} images with labels found")

    def load(self, index: int) -> Sample:
        """Read and relabel pair ``index``."""
        img_path, lab_path = self.items[index]
        image = read_rgb(img_path)
        raw = read_label(lab_path)
        label = apply_lut(raw, self.lut, lab_path, _HINT)
        check_pair(image, label, str(lab_path))
        return Sample(image, label, str(img_path))
