"""What the training loop draws: the epoch sample and the items as tensors.

:class:`EpochSampler` yields (item index, augmentation seed) pairs, a pure function of (seed,
epoch, rank), so that a resumed or distributed run draws exactly what an uninterrupted one
would; :class:`TrainItems` augments each drawn item with its seed and :class:`ValItems` only
resizes.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import torch
from torch.utils.data import Dataset, Sampler

from trailnav.data.base import SegmentationDataset
from trailnav.data.mixing import MixedDataset, weighted_indices
from trailnav.data.transforms import augment, resize_pair, to_chw_float
from trailnav.training.config import TrainConfig

__all__ = ["EpochSampler", "TrainItems", "ValItems"]


class EpochSampler(Sampler[tuple[int, int]]):
    """Yields (item index, augmentation seed) pairs; a pure function of (seed, epoch, rank).

    One training part: a permutation per epoch. Several parts: weighted draws with replacement
    (:meth:`MixedDataset.sample_weights`). The epoch sample is padded to a multiple of the world
    size and shard ``rank`` takes every ``world``-th draw.
    """

    def __init__(
        self, dataset: MixedDataset, n: int, seed: int, rank: int = 0, world: int = 1
    ) -> None:
        self.dataset, self.n, self.seed, self.rank, self.world = dataset, n, seed, rank, world
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Select the epoch whose sample is drawn."""
        self.epoch = epoch

    def __len__(self) -> int:
        """Draws of this shard."""
        return math.ceil(self.n / self.world)

    def __iter__(self) -> Iterator[tuple[int, int]]:
        """The shard's (index, seed) pairs."""
        rng = np.random.default_rng([self.seed, self.epoch, 0x5EED])
        total = len(self) * self.world
        if len(self.dataset.datasets) == 1:
            reps = math.ceil(total / len(self.dataset))
            idx = np.concatenate([rng.permutation(len(self.dataset)) for _ in range(reps)])[:total]
        else:
            idx = weighted_indices(self.dataset.sample_weights(), total, rng)
        seeds = rng.integers(0, 2**62, size=total)
        for i in range(self.rank, total, self.world):
            yield int(idx[i]), int(seeds[i])


class TrainItems(Dataset[tuple[torch.Tensor, torch.Tensor]]):
    """Training items by (index, augmentation seed): augmented, resized, as tensors."""

    def __init__(self, ds: SegmentationDataset, cfg: TrainConfig) -> None:
        self.ds, self.cfg = ds, cfg

    def __len__(self) -> int:
        return len(self.ds)

    def __getitem__(self, key: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
        index, seed = key
        s = self.ds[index]
        size = (self.cfg.input_height_px, self.cfg.input_width_px)
        img, lab = augment(s.image, s.label, size, self.cfg.augment, np.random.default_rng(seed))
        return torch.from_numpy(to_chw_float(img)), torch.from_numpy(lab.astype(np.int64))


class ValItems(Dataset[tuple[torch.Tensor, torch.Tensor]]):
    """Validation items by index: resized to the input size, as tensors."""

    def __init__(self, ds: SegmentationDataset, cfg: TrainConfig) -> None:
        self.ds, self.cfg = ds, cfg

    def __len__(self) -> int:
        return len(self.ds)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        s = self.ds[index]
        img, lab = resize_pair(s.image, s.label, self.cfg.input_height_px, self.cfg.input_width_px)
        return torch.from_numpy(to_chw_float(img)), torch.from_numpy(lab.astype(np.int64))
