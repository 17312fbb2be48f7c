"""Training: config, datasets, loop, metrics, checkpoints, evaluation.

Importing this package does not import torch; the names that need it (``train``,
``evaluate_checkpoint``, checkpoint helpers) are loaded on first access.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from trailnav.training.config import DataSourceConfig, TrainConfig, default_config, paper_config
from trailnav.training.metrics import (
    ConfusionMatrix,
    SegmentationMetrics,
    confusion_matrix,
    metrics_from_confusion,
)

if TYPE_CHECKING:
    from trailnav.training.checkpoint import load_checkpoint, model_from_checkpoint
    from trailnav.training.evaluate import EvalResult, evaluate, evaluate_checkpoint
    from trailnav.training.loop import train

__all__ = [
    "ConfusionMatrix",
    "DataSourceConfig",
    "EvalResult",
    "SegmentationMetrics",
    "TrainConfig",
    "confusion_matrix",
    "default_config",
    "evaluate",
    "evaluate_checkpoint",
    "load_checkpoint",
    "metrics_from_confusion",
    "model_from_checkpoint",
    "paper_config",
    "train",
]

_LAZY = {
    "train": "trailnav.training.loop",
    "load_checkpoint": "trailnav.training.checkpoint",
    "model_from_checkpoint": "trailnav.training.checkpoint",
    "EvalResult": "trailnav.training.evaluate",
    "evaluate": "trailnav.training.evaluate",
    "evaluate_checkpoint": "trailnav.training.evaluate",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'trailnav.training' has no attribute {name!r}")
