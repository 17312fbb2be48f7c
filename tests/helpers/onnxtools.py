"""Tiny hand-built ONNX segmenters (one 1x1 convolution) with trailnav metadata, for tests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def conv_model(
    path: Path,
    weight: np.ndarray,
    class_names: list[str] | None = None,
    input_size: tuple[int, int] = (24, 32),
    meta_input_size: list[int] | None = None,
) -> Path:
    """An ONNX model whose logits are ``weight (C, 3) @ rgb`` per pixel, with trailnav metadata.

    ``class_names`` defaults to trailnav's three classes; ``meta_input_size`` overrides the
    input size written in the metadata (the graph's height and width are then dynamic).
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from trailnav.segmentation.backends import METADATA_PREFIX, ModelInfo

    w = np.asarray(weight, np.float32)
    c = w.shape[0]
    h, wd = input_size
    dims: list[int | str] = [1, 3, h, wd] if meta_input_size is None else [1, 3, "h", "w"]
    graph = helper.make_graph(
        [helper.make_node("Conv", ["x", "w"], ["y"], kernel_shape=[1, 1])],
        "conv1x1",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, dims)],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, c, *dims[2:]])],
        [numpy_helper.from_array(w.reshape(c, 3, 1, 1), "w")],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    names = class_names or ["traversable", "untraversable", "sky"]
    meta = ModelInfo(class_names=tuple(names), input_size=input_size, model_name="conv").metadata()
    if meta_input_size is not None:
        meta[f"{METADATA_PREFIX}input_size"] = json.dumps(meta_input_size)
    helper.set_model_props(model, meta)
    onnx.save(model, str(path))
    return path
