"""Segmentation models (registry), export to ONNX, and runtime segmenters (ONNX Runtime, torch).

Importing this package does not import torch or onnxruntime: :func:`create_model` and
:func:`list_models` import the model module (and torch) on first use, ``OnnxSegmenter`` imports
onnxruntime when built, ``TorchSegmenter`` torch.
"""

from trailnav.segmentation.backends import (
    OnnxSegmenter,
    Segmenter,
    bundled_model_path,
    load_segmenter,
    parse_providers,
)
from trailnav.segmentation.errors import ModelError
from trailnav.segmentation.registry import create_model, list_models, register_model

__all__ = [
    "ModelError",
    "OnnxSegmenter",
    "Segmenter",
    "bundled_model_path",
    "create_model",
    "list_models",
    "load_segmenter",
    "parse_providers",
    "register_model",
]
