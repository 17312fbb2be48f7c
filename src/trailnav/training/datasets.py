"""Building the training and validation sets of a :class:`TrainConfig` (no torch)."""

from __future__ import annotations

from pathlib import Path

from trailnav.data.base import Sample, SegmentationDataset
from trailnav.data.boxes import BoxDataset
from trailnav.data.cityscapes import CityscapesDataset
from trailnav.data.errors import DatasetError
from trailnav.data.masks import MaskDataset, packaged_mappings
from trailnav.data.mixing import MixedDataset, split_first
from trailnav.data.polygons import PolygonDataset
from trailnav.data.transforms import resize_pair
from trailnav.training.config import DataSourceConfig, TrainConfig

__all__ = ["Rescaled", "build_datasets", "open_source"]


class Rescaled(SegmentationDataset):
    """Another dataset with images and labels resized by a constant factor."""

    def __init__(self, dataset: SegmentationDataset, scale: float) -> None:
        super().__init__(skip_bad=dataset.skip_bad)
        if not scale > 0:
            raise DatasetError(f"pre_scale must be > 0, got {scale}")
        self.dataset, self.scale = dataset, scale

    def __len__(self) -> int:
        """Number of items."""
        return len(self.dataset)

    def item_name(self, index: int) -> str:
        """The underlying item's name."""
        return self.dataset.item_name(index)

    def load(self, index: int) -> Sample:
        """The item, resized."""
        s = self.dataset.load(index)
        h, w = s.image.shape[:2]
        img, lab = resize_pair(
            s.image, s.label, max(1, round(h * self.scale)), max(1, round(w * self.scale))
        )
        return Sample(img, lab, s.name)


def _resolve(path: str, base: Path | None) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() or base is None else base / p


def open_source(src: DataSourceConfig, base_dir: Path | None = None) -> SegmentationDataset:
    """Open one configured dataset (relative paths are taken from ``base_dir``)."""
    root = _resolve(src.root, base_dir)
    ann = _resolve(src.annotations, base_dir) if src.annotations else None
    ds: SegmentationDataset
    if src.kind == "cityscapes":
        ds = CityscapesDataset(root, src.split, skip_bad=src.skip_bad)
    elif src.kind in ("voc", "coco", "yolo"):
        assert ann is not None  # DataSourceConfig requires annotations for this kind
        ds = BoxDataset(root, ann, src.kind, names=src.names or None, skip_bad=src.skip_bad)
    elif src.kind == "masks":
        assert ann is not None  # and a mapping (DataSourceConfig checks both)
        mapping = (
            src.mapping if src.mapping in packaged_mappings() else _resolve(src.mapping, base_dir)
        )
        ds = MaskDataset(root, ann, mapping, skip_bad=src.skip_bad)
    elif src.kind == "labelme":
        ds = PolygonDataset(root, ann, skip_bad=src.skip_bad)
    else:  # pragma: no cover - Literal checked by the config loader
        raise DatasetError(f"unknown dataset kind {src.kind!r}")
    return ds if src.pre_scale == 1.0 else Rescaled(ds, src.pre_scale)


def build_datasets(
    cfg: TrainConfig, base_dir: Path | None = None
) -> tuple[MixedDataset, SegmentationDataset | None]:
    """The weighted training mixture and the validation set (None when nothing validates).

    Raises:
        DatasetError: no training data, or a dataset cannot be opened.
    """
    train_parts: list[SegmentationDataset] = []
    weights: list[float] = []
    val_parts: list[SegmentationDataset] = []
    for src in cfg.data:
        ds = open_source(src, base_dir)
        if src.use == "train":
            train_parts.append(ds)
            weights.append(src.weight)
        elif src.use == "val":
            val_parts.append(ds)
        else:
            val, train = split_first(ds, src.val_first)
            if len(val):
                val_parts.append(val)
            train_parts.append(train)
            weights.append(src.weight)
    if not train_parts:
        raise DatasetError("the config has no training data (data: entries with use: train/split)")
    val_set = MixedDataset(val_parts) if val_parts else None
    return MixedDataset(train_parts, weights), val_set
