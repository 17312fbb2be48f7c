"""Mixing datasets with weights, and validation splits.

The paper trains on its garden set and Cityscapes at once, weighted 2:1: with
``MixedDataset([garden, cityscapes], weights=[2, 1])`` a weighted sampler draws an item of the
garden set twice as often, as a set, as one of Cityscapes, whatever their sizes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from trailnav.data.base import Sample, SegmentationDataset, Subset
from trailnav.data.errors import DatasetError

__all__ = ["MixedDataset", "split_first", "weighted_indices"]


class MixedDataset(SegmentationDataset):
    """The concatenation of datasets, with a per-dataset sampling weight.

    Args:
        datasets: the parts.
        weights: one positive weight per part (default all 1: each *part* equally likely).
    """

    def __init__(
        self, datasets: Sequence[SegmentationDataset], weights: Sequence[float] | None = None
    ) -> None:
        super().__init__(skip_bad=any(d.skip_bad for d in datasets))
        if not datasets:
            raise DatasetError("MixedDataset needs at least one dataset")
        w = [1.0] * len(datasets) if weights is None else [float(x) for x in weights]
        if len(w) != len(datasets) or any(not np.isfinite(x) or x <= 0 for x in w):
            raise DatasetError(f"weights {list(w)}: expected {len(datasets)} positive numbers")
        self.datasets = list(datasets)
        self.weights = w
        self.offsets = np.cumsum([0] + [len(d) for d in datasets])  # (P + 1,)

    def __len__(self) -> int:
        """Total number of items."""
        return int(self.offsets[-1])

    def _locate(self, index: int) -> tuple[SegmentationDataset, int]:
        part = int(np.searchsorted(self.offsets, index, side="right")) - 1
        return self.datasets[part], index - int(self.offsets[part])

    def load(self, index: int) -> Sample:
        """Item ``index`` of the concatenation."""
        d, i = self._locate(index)
        return d.load(i)

    def item_name(self, index: int) -> str:
        """The underlying item's name."""
        d, i = self._locate(index)
        return d.item_name(i)

    def sample_weights(self) -> npt.NDArray[np.float64]:
        """(N,) per-item probabilities: part weight / part size, normalised to sum 1."""
        per = [
            np.full(len(d), wt / len(d)) for d, wt in zip(self.datasets, self.weights, strict=True)
        ]
        p = np.concatenate(per)
        return p / p.sum()


def weighted_indices(
    probabilities: npt.NDArray[np.float64], n: int, rng: np.random.Generator
) -> npt.NDArray[np.int64]:
    """``n`` item indices drawn with replacement from ``probabilities`` (seeded by ``rng``)."""
    return rng.choice(len(probabilities), size=n, replace=True, p=probabilities).astype(np.int64)


def split_first(dataset: SegmentationDataset, n_val: int) -> tuple[Subset, Subset]:
    """The paper's split: the first ``n_val`` items (in file order) validate, the rest train.

    Returns:
        (validation, training) subsets.

    Raises:
        DatasetError: when ``n_val`` leaves no training items.
    """
    n = len(dataset)
    if not 0 <= n_val < n:
        raise DatasetError(f"cannot take the first {n_val} of {n} items for validation")
    return Subset(dataset, range(n_val)), Subset(dataset, range(n_val, n))
