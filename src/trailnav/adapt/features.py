"""The segmenter's own features, for growing a walk's labels (the idea of Wild Visual Navigation).

Colour and lightness spread (:func:`~trailnav.adapt.labels.appearance_distance`) cannot tell
ground in shadow beside a trail from the trail in shadow, nor dry gravel from a gravel track:
the growth then spreads the footprint's labels over them. What a segmentation network computes
before its classifier describes texture and context as well. :class:`ModelFeatures` runs an
ONNX model exported by trailnav (the bundled one by default) and returns, with its class map,
the tensor its last convolution classifies: for the EfficientNet-Lite models, the FPN head's
64 channels at a quarter of the input size. Each pixel's feature vector is scaled to unit
length, so that two looks compare by their cosine.

The tensor is found from the graph, not by name: walking back from the logits through resizes
and (de)quantisation to the classifier's convolution, whose input it is. An fp32 export and
its int8 version both qualify.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from trailnav.segmentation.backends import (
    ModelInfo,
    SegmentationResult,
    Segmenter,
    bundled_model_path,
    load_segmenter,
    postprocess,
    preprocess,
)
from trailnav.segmentation.errors import ModelError

__all__ = ["ModelFeatures", "feature_tensor", "labelling_model"]

F32 = npt.NDArray[np.float32]
# Operators between the classifier's convolution and the logits that keep its meaning.
_PASS_THROUGH = {"Resize", "DequantizeLinear", "QuantizeLinear", "Identity", "Cast"}


def feature_tensor(graph: object, path: Path) -> str:
    """The name of the tensor the classifier's convolution takes (see the module docs).

    Raises:
        ModelError: no convolution feeds the first output through the operators above.
    """
    producer = {out: node for node in graph.node for out in node.output}  # type: ignore[attr-defined]
    name = graph.output[0].name  # type: ignore[attr-defined]
    for _ in range(16):
        node = producer.get(name)
        if node is None:
            break
        if node.op_type == "Conv":
            return str(node.input[0])
        if node.op_type not in _PASS_THROUGH:
            break
        name = node.input[0]
    raise ModelError(
        f"{path}: no convolution feeds the output {graph.output[0].name!r} (through resizes "  # type: ignore[attr-defined]
        "and quantisation only); the feature test of trailnav adapt needs a segmentation "
        "model exported by trailnav (or feature_ratio 0 to label by colour alone)"
    )


class ModelFeatures:
    """An ONNX segmenter that also returns its classifier's input features.

    Args:
        path: an ONNX model exported by trailnav; "" is the bundled int8 model.
        num_threads: ONNX Runtime intra-op threads (None: its default).

    Raises:
        ModelError: a file that is not such a model (see :func:`feature_tensor`).
    """

    def __init__(self, path: str | Path = "", num_threads: int | None = None) -> None:
        import onnx
        import onnxruntime as ort

        self.path = Path(path) if path else bundled_model_path("int8")
        if not self.path.is_file():
            raise ModelError(f"{self.path}: ONNX model file not found")
        try:
            model = onnx.load(str(self.path))
        except Exception as err:  # onnx raises its own exception types
            raise ModelError(f"{self.path}: cannot load as an ONNX model ({err})") from err
        self.tensor = feature_tensor(model.graph, self.path)
        model.graph.output.append(
            onnx.helper.make_tensor_value_info(self.tensor, onnx.TensorProto.FLOAT, None)
        )
        opts = ort.SessionOptions()
        if num_threads is not None:
            opts.intra_op_num_threads = num_threads
        opts.log_severity_level = 3
        self.session = ort.InferenceSession(
            model.SerializeToString(), opts, providers=["CPUExecutionProvider"]
        )
        meta = {p.key: p.value for p in model.metadata_props}
        self.info = ModelInfo.from_metadata(meta, str(self.path))
        order = self.info.check(str(self.path))
        self._channels = None if order == tuple(range(len(order))) else order
        self._input = self.session.get_inputs()[0].name

    def run(
        self, image: npt.NDArray[np.uint8], stamp_s: float = 0.0
    ) -> tuple[SegmentationResult, F32]:
        """The class map and confidence at the image's size, and (h, w, C) unit features.

        The features keep the network's own resolution (a quarter of its input size for the
        EfficientNet-Lite models).
        """
        logits, feats = self.session.run(None, {self._input: preprocess(image, self.info)})[:2]
        if self._channels is not None:
            logits = logits[:, self._channels]
        seg = postprocess(np.asarray(logits, np.float32), image.shape[:2], stamp_s)
        f = np.asarray(feats[0], np.float32).transpose(1, 2, 0)  # (h, w, C)
        norm = np.linalg.norm(f, axis=2, keepdims=True)
        return seg, np.ascontiguousarray(f / np.maximum(norm, 1e-6))


def labelling_model(path: str | Path, feature_ratio: float) -> Segmenter | ModelFeatures:
    """The model a walk is labelled with: with its features when the feature test is on.

    Args:
        path: an ONNX model exported by trailnav; "" is the bundled int8 model.
        feature_ratio: :attr:`LabelConfig.feature_ratio <trailnav.adapt.labels.LabelConfig>`
            (0: the feature test is off, a plain segmenter serves).
    """
    return ModelFeatures(path) if feature_ratio > 0 else load_segmenter(path)
