"""Datasets in their real formats (Cityscapes, VOC/COCO/YOLO boxes, masks), mixing, augmentation."""

from trailnav.data.base import BadItem, Sample, SegmentationDataset, Subset
from trailnav.data.boxes import DEFAULT_CATEGORIES, Box, BoxDataset, rasterize_boxes
from trailnav.data.cityscapes import CityscapesDataset
from trailnav.data.errors import DatasetError
from trailnav.data.io import read_label, read_rgb, write_label, write_rgb
from trailnav.data.masks import MaskDataset, load_mapping
from trailnav.data.mixing import MixedDataset, split_first, weighted_indices
from trailnav.data.taxonomy import cityscapes_lut, cityscapes_mapping
from trailnav.data.transforms import AugmentConfig, augment, photometric, resize_pair, to_chw_float

__all__ = [
    "DEFAULT_CATEGORIES",
    "AugmentConfig",
    "BadItem",
    "Box",
    "BoxDataset",
    "CityscapesDataset",
    "DatasetError",
    "MaskDataset",
    "MixedDataset",
    "Sample",
    "SegmentationDataset",
    "Subset",
    "augment",
    "cityscapes_lut",
    "cityscapes_mapping",
    "load_mapping",
    "photometric",
    "rasterize_boxes",
    "read_label",
    "read_rgb",
    "resize_pair",
    "split_first",
    "to_chw_float",
    "weighted_indices",
    "write_label",
    "write_rgb",
]
