"""The dataset interface shared by every loader (plain numpy; no torch).

A dataset is a sequence of :class:`Sample` (RGB uint8 image + uint8 label of trailnav class ids,
255 ignore). Loaders check their files when built and when an item is read; with
``skip_bad=True`` a bad item is reported (logged and recorded in ``bad``) and skipped instead
of raising.
"""

from __future__ import annotations

import abc
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from trailnav.data.errors import DatasetError

__all__ = ["BadItem", "FilePairs", "Sample", "SegmentationDataset", "Subset"]

log = logging.getLogger("trailnav.data")


@dataclass(frozen=True)
class Sample:
    """One training or evaluation example.

    Attributes:
        image: RGB uint8 (H, W, 3).
        label: uint8 (H, W): 0 traversable, 1 untraversable, 2 sky, 255 ignore.
        name: a name for reports (usually the image path).
    """

    image: npt.NDArray[np.uint8]
    label: npt.NDArray[np.uint8]
    name: str


@dataclass(frozen=True)
class BadItem:
    """A file that was skipped and why."""

    name: str
    reason: str


class SegmentationDataset(abc.ABC):
    """Base class: subclasses implement ``__len__`` and ``load(index)``.

    Args:
        skip_bad: report and skip bad items instead of raising :class:`DatasetError`.
    """

    def __init__(self, *, skip_bad: bool = False) -> None:
        self.skip_bad = skip_bad
        self.bad: list[BadItem] = []

    @abc.abstractmethod
    def __len__(self) -> int:
        """Number of items."""

    @abc.abstractmethod
    def load(self, index: int) -> Sample:
        """Read item ``index``; raises :class:`DatasetError` on bad files."""

    def item_name(self, index: int) -> str:
        """A name for item ``index`` (for reports); subclasses override."""
        return f"{type(self).__name__}[{index}]"

    def report(self, name: str, err: Exception | str) -> None:
        """Record and log a skipped item."""
        self.bad.append(BadItem(name, str(err)))
        log.warning("skipping bad item %s: %s", name, err)

    def __getitem__(self, index: int) -> Sample:
        """Item ``index``; with ``skip_bad``, the next loadable item when this one is bad."""
        n = len(self)
        if not 0 <= index < n:
            raise IndexError(f"index {index} out of range for a dataset of {n} items")
        if not self.skip_bad:
            return self.load(index)
        for attempt in range(n):
            i = (index + attempt) % n
            try:
                return self.load(i)
            except DatasetError as err:
                self.report(self.item_name(i), err)
        raise DatasetError(f"{type(self).__name__}: none of its {n} items could be loaded")

    def check(self) -> list[BadItem]:
        """Read every item and return the bad ones (does not raise for bad items)."""
        bad = []
        for i in range(len(self)):
            try:
                self.load(i)
            except DatasetError as err:
                bad.append(BadItem(self.item_name(i), str(err)))
        return bad


class FilePairs(SegmentationDataset):
    """A dataset of (image file, label file) pairs in ``items``; subclasses fill it and load."""

    items: list[tuple[Path, Path]]

    def __len__(self) -> int:
        """Number of image/label pairs."""
        return len(self.items)

    def item_name(self, index: int) -> str:
        """The image path."""
        return str(self.items[index][0])

    def _labelled(self, pairs: Iterable[tuple[Path, Path]], what: str) -> list[tuple[Path, Path]]:
        """The (image, label file) pairs whose label file exists.

        A missing label file raises :class:`DatasetError` naming it (``what``: the kind of
        file, e.g. ``"mask"``), or, with ``skip_bad``, is reported and left out.
        """
        kept = []
        for img, lab in pairs:
            if lab.is_file():
                kept.append((img, lab))
                continue
            err = DatasetError(f"{lab}: {what} file not found for image {img}")
            if not self.skip_bad:
                raise err
            self.report(str(img), err)
        return kept


class Subset(SegmentationDataset):
    """A view of some items of another dataset, in the given order."""

    def __init__(self, dataset: SegmentationDataset, indices: Sequence[int]) -> None:
        super().__init__(skip_bad=dataset.skip_bad)
        n = len(dataset)
        for i in indices:
            if not 0 <= i < n:
                raise DatasetError(f"subset index {i} out of range for {n} items")
        self.dataset = dataset
        self.indices = list(indices)

    def __len__(self) -> int:
        """Number of items in the subset."""
        return len(self.indices)

    def load(self, index: int) -> Sample:
        """Item ``index`` of the subset."""
        return self.dataset.load(self.indices[index])

    def item_name(self, index: int) -> str:
        """The underlying item's name."""
        return self.dataset.item_name(self.indices[index])


def check_pair(image: npt.NDArray[np.uint8], label: npt.NDArray[np.uint8], name: str) -> None:
    """Raise :class:`DatasetError` when image and label sizes differ."""
    if image.shape[:2] != label.shape[:2]:
        raise DatasetError(
            f"{name}: label size {label.shape[1]}x{label.shape[0]} differs from the image's "
            f"{image.shape[1]}x{image.shape[0]}; expected a label of the same size"
        )
