"""Confusion-matrix metrics: per-class IoU, mIoU, pixel accuracy (numpy; no torch).

IoU of class c is TP / (TP + FP + FN) over all pixels whose label is not ignore (255). A class
that appears neither in the labels nor in the predictions has no IoU (NaN) and is left out of
the mean, as in the Cityscapes evaluation.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.io.sinks import json_safe
from trailnav.types import CLASS_NAMES, IGNORE

__all__ = [
    "ConfusionMatrix",
    "SegmentationMetrics",
    "confusion_matrix",
    "json_text",
    "metrics_from_confusion",
]


def confusion_matrix(
    pred: npt.NDArray[np.integer], target: npt.NDArray[np.integer], num_classes: int
) -> npt.NDArray[np.int64]:
    """(C, C) counts, rows = ground truth, columns = prediction; ignore-labelled pixels skipped.

    Example:
        >>> confusion_matrix(np.array([0, 1, 1]), np.array([0, 1, 255]), 2).tolist()
        [[1, 0], [0, 1]]
    """
    if pred.shape != target.shape:
        raise ValueError(f"prediction shape {pred.shape} != label shape {target.shape}")
    t = target.reshape(-1).astype(np.int64)
    p = pred.reshape(-1).astype(np.int64)
    keep = t != IGNORE
    t, p = t[keep], p[keep]
    if t.size and (t.max() >= num_classes or p.min() < 0 or p.max() >= num_classes):
        raise ValueError(f"class ids must be in [0, {num_classes}) (or {IGNORE} in labels)")
    cm = np.bincount(t * num_classes + p, minlength=num_classes * num_classes)
    return cm.reshape(num_classes, num_classes)  # (C_true, C_pred)


@dataclass(frozen=True)
class SegmentationMetrics:
    """Per-class IoU (NaN: class absent), mIoU over present classes, pixel accuracy."""

    iou: tuple[float, ...]
    miou: float
    pixel_accuracy: float
    class_names: tuple[str, ...] = field(default=CLASS_NAMES)
    pixels: int = 0

    def as_dict(self) -> dict[str, float | int | dict[str, float]]:
        """Plain data (an absent class's IoU is NaN; :func:`json_text` writes it as null)."""
        return {
            "miou": self.miou,
            "pixel_accuracy": self.pixel_accuracy,
            "iou": dict(zip(self.class_names, self.iou, strict=True)),
            "pixels": self.pixels,
        }


def metrics_from_confusion(
    cm: npt.NDArray[np.integer], class_names: Sequence[str] = CLASS_NAMES
) -> SegmentationMetrics:
    """IoU, mIoU and pixel accuracy from a (C, C) confusion matrix."""
    cm = np.asarray(cm, dtype=np.float64)
    tp = np.diag(cm)
    denom = cm.sum(axis=0) + cm.sum(axis=1) - tp  # TP + FP + FN
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(denom > 0, tp / denom, np.nan)
    total = cm.sum()
    present = ~np.isnan(iou)
    miou = float(iou[present].mean()) if present.any() else float("nan")
    acc = float(tp.sum() / total) if total > 0 else float("nan")
    names = (
        tuple(class_names)
        if len(class_names) == len(iou)
        else tuple(f"class{i}" for i in range(len(iou)))
    )
    return SegmentationMetrics(tuple(float(x) for x in iou), miou, acc, names, int(total))


class ConfusionMatrix:
    """Accumulates a confusion matrix over batches."""

    def __init__(self, num_classes: int = 3) -> None:
        self.num_classes = num_classes
        self.matrix = np.zeros((num_classes, num_classes), dtype=np.int64)

    def update(self, pred: npt.NDArray[np.integer], target: npt.NDArray[np.integer]) -> None:
        """Add the pixels of one prediction / label pair (any matching shapes)."""
        self.matrix += confusion_matrix(pred, target, self.num_classes)

    def reset(self) -> None:
        """Zero the counts."""
        self.matrix[:] = 0

    def compute(self, class_names: Sequence[str] = CLASS_NAMES) -> SegmentationMetrics:
        """The metrics so far."""
        return metrics_from_confusion(self.matrix, class_names)


def json_text(data: Any, *, default: Callable[[Any], Any] | None = None) -> str:
    """``data`` as strict JSON (indented): every NaN or infinite float is written as null.

    ``json.dumps`` writes ``NaN``, which most JSON parsers refuse.

    >>> json_text({"miou": float("nan"), "iou": [0.5, float("inf")]}).split()
    ['{', '"miou":', 'null,', '"iou":', '[', '0.5,', 'null', ']', '}']
    """
    return json.dumps(json_safe(data), indent=1, allow_nan=False, default=default)
