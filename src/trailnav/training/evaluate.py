"""Evaluation of any segmenter on any dataset: per-class IoU, mIoU, pixel accuracy.

On box-labelled data only the labelled pixels count (the rest is ignore). This module does not
import torch; :func:`evaluate_checkpoint` does, through the torch backend.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.data.base import BadItem, SegmentationDataset
from trailnav.data.errors import DatasetError
from trailnav.io.images import SinkError
from trailnav.segmentation.backends import Segmenter
from trailnav.training.metrics import ConfusionMatrix, SegmentationMetrics, json_text
from trailnav.types import CLASS_COLORS_RGB, IGNORE, TRAVERSABLE, UNTRAVERSABLE

__all__ = [
    "EvalResult",
    "colour_class_map",
    "evaluate",
    "evaluate_checkpoint",
    "false_trail",
    "overlay_grid",
]

U8 = npt.NDArray[np.uint8]


@dataclass(frozen=True)
class EvalResult:
    """Metrics of one evaluation and what was evaluated."""

    metrics: SegmentationMetrics
    images: int
    model: str
    skipped: tuple[BadItem, ...] = ()
    per_image: tuple[dict[str, Any], ...] = ()

    @property
    def false_trail(self) -> float | None:
        """The false trail, pooled over the images whose labels show no path.

        The fraction of their labelled ground called traversable (None: every image shows a
        path).
        """
        rows = [r for r in self.per_image if r.get("false_trail") is not None]
        ground = sum(r["ground_px"] for r in rows)
        if not rows or ground == 0:
            return None
        return float(sum(r["false_trail"] * r["ground_px"] for r in rows) / ground)

    def mean_image_iou(self, class_name: str) -> float | None:
        """Mean over images of one class's IoU, over the images whose labels hold that class."""
        vals = [r["iou"][class_name] for r in self.per_image if r["iou"][class_name] is not None]
        return float(np.mean(vals)) if vals else None

    def as_dict(self) -> dict[str, Any]:
        """Plain data for ``--json``."""
        bad = [{"name": b.name, "reason": b.reason} for b in self.skipped]
        names = self.metrics.class_names
        return {
            "model": self.model,
            "images": self.images,
            **self.metrics.as_dict(),
            "mean_image_iou": {c: self.mean_image_iou(c) for c in names},
            "false_trail": self.false_trail,
            "images_without_path": sum(r.get("false_trail") is not None for r in self.per_image),
            "per_image": list(self.per_image),
            "skipped": bad,
        }


def image_iou(pred: U8, label: U8, names: Sequence[str]) -> dict[str, float | None]:
    """Per-class IoU of one image; None for a class absent from the (non-ignored) labels."""
    valid = label != IGNORE
    out: dict[str, float | None] = {}
    for k, name in enumerate(names):
        gt = (label == k) & valid
        if not gt.any():
            out[name] = None
            continue
        pr = (pred == k) & valid
        out[name] = float((gt & pr).sum() / (gt | pr).sum())
    return out


def false_trail(pred: U8, label: U8) -> tuple[float | None, int]:
    """``(fraction, ground pixels)`` of the false trail of one image.

    On an image whose labels show no path (no traversable pixel), the fraction of its labelled
    ground (untraversable) called traversable; None for an image that shows a path, or has no
    labelled ground.
    """
    if (label == TRAVERSABLE).any():
        return None, 0
    ground = label == UNTRAVERSABLE
    n = int(ground.sum())
    if n == 0:
        return None, 0
    return float(((pred == TRAVERSABLE) & ground).sum() / n), n


def evaluate(
    segmenter: Segmenter,
    dataset: SegmentationDataset,
    *,
    json_path: str | Path | None = None,
    limit: int | None = None,
    only: Collection[str] | None = None,
    overlay_path: str | Path | None = None,
    overlay_count: int = 6,
) -> EvalResult:
    """Segment every item of ``dataset`` and compare with its labels.

    With ``dataset.skip_bad``, an item that cannot be loaded is reported (``skipped``) and left
    out of the metrics; without it, it raises :class:`~trailnav.errors.DatasetError` naming the
    file.

    Args:
        segmenter: any backend (ONNX Runtime fp32 / int8, torch).
        dataset: any trailnav dataset; predictions are made at the label's size.
        json_path: also write the result as JSON there.
        limit: evaluate only the first ``limit`` items.
        only: evaluate only the items whose file stem (the name without folder and suffix)
            is in here, e.g. one half of a development set.
        overlay_path: also write :func:`overlay_grid` of ``overlay_count`` items (evenly
            spread over the evaluated ones) there (PNG).
        overlay_count: items in the overlay grid.
    """
    names = segmenter.class_names
    cm = ConfusionMatrix(len(names))
    indices = list(range(len(dataset)))
    if only is not None:
        wanted = set(only)
        indices = [i for i in indices if Path(dataset.item_name(i)).stem in wanted]
        missing = wanted - {Path(dataset.item_name(i)).stem for i in indices}
        if missing:
            raise DatasetError(f"evaluate: no item named {sorted(missing)[:5]} in the dataset")
    if limit is not None:
        indices = indices[:limit]
    n = len(indices)
    shown_at = np.linspace(0, n - 1, min(overlay_count, n)).round().astype(int).tolist()
    shown = {indices[k] for k in shown_at}
    panels: list[tuple[U8, U8, U8]] = []
    skipped: list[BadItem] = []
    per_image: list[dict[str, Any]] = []
    for i in indices:
        try:
            s = dataset.load(i)
        except DatasetError as err:
            if not dataset.skip_bad:
                raise
            dataset.report(dataset.item_name(i), err)
            skipped.append(dataset.bad[-1])
            continue
        pred = segmenter.segment(s.image).class_map
        cm.update(pred, s.label)
        row: dict[str, Any] = {"name": s.name, "iou": image_iou(pred, s.label, names)}
        if list(names[:2]) == ["traversable", "untraversable"]:
            row["false_trail"], row["ground_px"] = false_trail(pred, s.label)
        per_image.append(row)
        if overlay_path is not None and i in shown:
            panels.append((s.image, pred, s.label))
    if n and len(skipped) == n:
        raise DatasetError(f"evaluate: none of the {n} items could be loaded")
    result = EvalResult(
        cm.compute(names),
        n - len(skipped),
        segmenter.info.model_name,
        tuple(skipped),
        tuple(per_image),
    )
    if json_path is not None:
        path = Path(json_path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json_text(result.as_dict()))
        except OSError as err:
            raise SinkError(f"{path}: cannot write the metrics ({err.strerror or err})") from err
    if overlay_path is not None and panels:
        grid = overlay_grid([p[0] for p in panels], [p[1] for p in panels], [p[2] for p in panels])
        out = Path(overlay_path)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            ok = cv2.imwrite(str(out), np.ascontiguousarray(grid[:, :, ::-1]))
        except (OSError, cv2.error) as err:
            raise SinkError(f"{out}: cannot write the overlay image ({err})") from err
        if not ok:
            raise SinkError(
                f"{out}: OpenCV could not write the overlay image (a writable folder and an "
                "image extension such as .png?)"
            )
    return result


def colour_class_map(class_map: U8) -> U8:
    """RGB (H, W, 3) of a class map in the paper's colours (ignore and unknown ids black)."""
    lut = np.zeros((256, 3), np.uint8)  # ignore and unknown ids: black
    for i, c in enumerate(CLASS_COLORS_RGB):
        lut[i] = c
    lut[IGNORE] = (0, 0, 0)
    return lut[class_map]


def overlay_grid(
    images: Sequence[U8],
    predictions: Sequence[U8],
    labels: Sequence[U8] | None = None,
    *,
    panel_width_px: int = 320,
) -> U8:
    """The paper's qualitative figure: one row per frame, raw | prediction | label.

    Predictions and labels are drawn in the paper's colours (traversable blue, untraversable
    green, sky red; unlabelled pixels black), every panel resized to ``panel_width_px`` wide.

    Returns:
        RGB uint8 (rows * h, 2 or 3 * w, 3) with 2-pixel white gutters.
    """
    if not images or len(images) != len(predictions):
        raise ValueError("overlay_grid: expected as many predictions as images (at least one)")
    rows = []
    for k, img in enumerate(images):
        h = round(img.shape[0] * panel_width_px / img.shape[1])
        size = (panel_width_px, h)

        def fit(x: U8, nearest: bool, size: tuple[int, int] = size) -> U8:
            interp = cv2.INTER_NEAREST if nearest else cv2.INTER_AREA
            return np.asarray(cv2.resize(x, size, interpolation=interp), np.uint8)

        cells = [fit(img, False), fit(colour_class_map(predictions[k]), True)]
        if labels is not None:
            cells.append(fit(colour_class_map(labels[k]), True))
        gutter = np.full((h, 2, 3), 255, np.uint8)
        row = np.concatenate([c for cell in cells for c in (cell, gutter)][:-1], axis=1)
        rows.append(row)
    width = max(r.shape[1] for r in rows)
    out = []
    for r in rows:
        out.append(np.pad(r, ((0, 2), (0, width - r.shape[1]), (0, 0)), constant_values=255))
    return np.concatenate(out, axis=0)[:-2]


def evaluate_checkpoint(
    checkpoint: str | Path, dataset: SegmentationDataset, device: str = "cpu", **kwargs: Any
) -> EvalResult:
    """:func:`evaluate` for a training checkpoint (loaded with ``weights_only=True``)."""
    from trailnav.training.checkpoint import segmenter_from_checkpoint  # imports torch

    return evaluate(segmenter_from_checkpoint(checkpoint, device=device), dataset, **kwargs)
