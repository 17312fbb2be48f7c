"""Runtime segmenters behind one interface: ``segment(image_rgb_uint8) -> SegmentationResult``.

- :class:`OnnxSegmenter` runs an exported model with ONNX Runtime; it imports onnxruntime (never
  torch), CPU by default, CUDA / TensorRT execution providers on request when installed.
- :class:`TorchSegmenter` runs a PyTorch model (imports torch when built).

Both resize the frame to the model's input size, normalise it the way the model was trained
(RGB / 255), and return the class map (argmax) and the confidence (max softmax probability)
at the frame's own size. The model's declared class names must be trailnav's three classes, in
any order: the output channels are reordered to trailnav's class ids (logged at load); other
names or counts are refused at load. An output with non-finite values (an fp16 overflow on a
GPU execution provider, a broken export) raises :class:`ModelError` instead of a class map.
"""

from __future__ import annotations

import abc
import json
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.segmentation.errors import ModelError
from trailnav.types import CLASS_NAMES, SegmentationResult

__all__ = [
    "METADATA_PREFIX",
    "ModelInfo",
    "OnnxSegmenter",
    "Segmenter",
    "TorchSegmenter",
    "bundled_model_path",
    "load_segmenter",
    "parse_providers",
    "postprocess",
    "preprocess",
]

log = logging.getLogger(__name__)

METADATA_PREFIX = "trailnav."
BUNDLED_MODELS_DIR = Path(__file__).resolve().parent.parent / "models"


def bundled_model_path(precision: str = "int8") -> Path:
    """The bundled model file (``trailnav/models/bundled_<precision>.onnx``).

    Args:
        precision: ``int8`` (the default for the robot loop) or ``fp32``.

    Raises:
        ModelError: unknown precision, or the file is not installed.
    """
    if precision not in ("int8", "fp32"):
        raise ModelError(f"bundled model precision {precision!r}: expected 'int8' or 'fp32'")
    path = BUNDLED_MODELS_DIR / f"bundled_{precision}.onnx"
    if not path.is_file():
        raise ModelError(
            f"{path}: the bundled {precision} model is not installed; pass --model FILE.onnx, or "
            "build it with the commands in trailnav/models/MODEL_CARD.md"
        )
    return path


@dataclass(frozen=True)
class ModelInfo:
    """What a segmenter needs to know about its model (stored in ONNX metadata)."""

    class_names: tuple[str, ...] = CLASS_NAMES
    input_size: tuple[int, int] = (240, 320)  # (height, width)
    scale: float = 1.0 / 255.0
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    std: tuple[float, float, float] = (1.0, 1.0, 1.0)
    model_name: str = ""
    precision: str = "fp32"

    def check(self, where: str) -> tuple[int, ...]:
        """Check the class names and input size; the output channel of each trailnav class id.

        Raises:
            ModelError: the names are not trailnav's three classes (in any order), or the input
                size is not positive.
        """
        h, w = self.input_size
        if h < 1 or w < 1:
            raise ModelError(
                f"{where}: input_size {h}x{w} (height x width): expected positive sizes"
            )
        names = tuple(str(n).strip().lower() for n in self.class_names)
        if len(names) != len(CLASS_NAMES) or set(names) != set(CLASS_NAMES):
            raise ModelError(
                f"{where}: the model's classes {list(self.class_names)} are not trailnav's "
                f"{list(CLASS_NAMES)}; expected these {len(CLASS_NAMES)} names, in any order "
                "(retrain or relabel a model made for other classes)"
            )
        return tuple(names.index(n) for n in CLASS_NAMES)

    def metadata(self) -> dict[str, str]:
        """ONNX ``metadata_props`` entries."""
        p = METADATA_PREFIX
        return {
            f"{p}format": "1",
            f"{p}class_names": json.dumps(list(self.class_names)),
            f"{p}input_size": json.dumps(list(self.input_size)),
            f"{p}normalization": json.dumps(
                {"scale": self.scale, "mean": list(self.mean), "std": list(self.std)}
            ),
            f"{p}model_name": self.model_name,
            f"{p}precision": self.precision,
        }

    @classmethod
    def from_metadata(cls, meta: dict[str, str], where: str) -> ModelInfo:
        """Parse ``metadata_props``; raises ModelError when the trailnav entries are missing."""
        p = METADATA_PREFIX
        if f"{p}format" not in meta:
            raise ModelError(
                f"{where}: no trailnav metadata; expected a model written by trailnav's "
                "export_onnx (with class names, input size and normalisation)"
            )
        try:
            norm = json.loads(meta[f"{p}normalization"])
            h, w = json.loads(meta[f"{p}input_size"])
            return cls(
                class_names=tuple(json.loads(meta[f"{p}class_names"])),
                input_size=(int(h), int(w)),
                scale=float(norm["scale"]),
                mean=tuple(float(x) for x in norm["mean"]),  # type: ignore[arg-type]
                std=tuple(float(x) for x in norm["std"]),  # type: ignore[arg-type]
                model_name=meta.get(f"{p}model_name", ""),
                precision=meta.get(f"{p}precision", "fp32"),
            )
        except (KeyError, ValueError, TypeError) as err:
            raise ModelError(f"{where}: malformed trailnav metadata ({err!r})") from err


def _check_image(image: Any) -> npt.NDArray[np.uint8]:
    if (
        not isinstance(image, np.ndarray)
        or image.dtype != np.uint8
        or image.ndim != 3
        or image.shape[2] != 3
    ):
        got = (
            f"{image.shape} {image.dtype}"
            if isinstance(image, np.ndarray)
            else type(image).__name__
        )
        raise ModelError(f"expected an RGB uint8 image (H, W, 3), got {got}")
    return image


def preprocess(image: npt.NDArray[np.uint8], info: ModelInfo) -> npt.NDArray[np.float32]:
    """RGB uint8 (H, W, 3) -> network input float32 (1, 3, h, w) at the model's input size."""
    h, w = info.input_size
    if image.shape[:2] != (h, w):
        shrink = h * w < image.shape[0] * image.shape[1]
        image = np.asarray(
            cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR),
            dtype=np.uint8,
        )
    x: npt.NDArray[np.float32] = image.astype(np.float32) * np.float32(info.scale)  # (h, w, 3)
    if info.mean != (0.0, 0.0, 0.0) or info.std != (1.0, 1.0, 1.0):
        mean, std = np.asarray(info.mean, np.float32), np.asarray(info.std, np.float32)
        x = ((x - mean) / std).astype(np.float32)
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None])  # (1, 3, h, w)


def postprocess(
    logits: npt.NDArray[np.float32], out_hw: tuple[int, int], stamp_s: float = 0.0
) -> SegmentationResult:
    """Logits (1, C, h, w) -> class map (argmax) and max softmax probability at ``out_hw``."""
    lg = np.asarray(logits[0], np.float32)  # (C, h, w)
    # One pass per class over (h, w) planes, in place: a few times faster than argmax / max /
    # exp over the class axis for the 3 classes here (ties go to the lower id, as argmax).
    top = lg[0].copy()
    class_map = np.zeros(top.shape, np.uint8)
    for k in range(1, lg.shape[0]):
        np.copyto(class_map, np.uint8(k), where=lg[k] > top)
        np.maximum(top, lg[k], out=top)
    conf = np.zeros_like(top)
    tmp = np.empty_like(top)
    for k in range(lg.shape[0]):
        np.subtract(lg[k], top, out=tmp)
        np.exp(tmp, out=tmp)
        conf += tmp
    np.reciprocal(conf, out=conf)  # max softmax probability
    oh, ow = out_hw
    if class_map.shape != (oh, ow):
        class_map = np.asarray(
            cv2.resize(class_map, (ow, oh), interpolation=cv2.INTER_NEAREST), dtype=np.uint8
        )
        conf = np.asarray(cv2.resize(conf, (ow, oh), interpolation=cv2.INTER_LINEAR), np.float32)
    return SegmentationResult(class_map=class_map, confidence=conf, stamp_s=stamp_s)


class Segmenter(abc.ABC):
    """Turns an RGB frame into a class map and a per-pixel confidence."""

    info: ModelInfo
    _channels: tuple[int, ...] | None = None  # output channel of each trailnav id; None: same

    @property
    def class_names(self) -> tuple[str, ...]:
        """Names of the class ids in :meth:`segment`'s class map (trailnav's classes)."""
        return CLASS_NAMES

    def _set_channel_order(self, where: str) -> None:
        order = self.info.check(where)
        self._channels = None if order == tuple(range(len(order))) else order
        if self._channels is not None:
            log.info(
                "%s: output channels %s mapped to trailnav's class ids %s",
                where,
                list(self.info.class_names),
                list(CLASS_NAMES),
            )

    @property
    def input_size(self) -> tuple[int, int]:
        """(height, width) the network runs at."""
        return self.info.input_size

    @abc.abstractmethod
    def logits(self, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Network output (1, C, h, w) for a preprocessed input (1, 3, h, w)."""

    def segment(
        self, image_rgb_uint8: npt.NDArray[np.uint8], stamp_s: float = 0.0
    ) -> SegmentationResult:
        """Segment one frame.

        Args:
            image_rgb_uint8: (H, W, 3) RGB uint8, any size (resized to the model's input).
            stamp_s: copied into the result.

        Returns:
            Class map (H, W) uint8 and confidence (H, W) float32 in [0, 1].

        Raises:
            ModelError: the image is not RGB uint8 (H, W, 3), or the model's output is not
                (1, C, h, w) with one channel per class, or holds non-finite values.
        """
        image = _check_image(image_rgb_uint8)
        out = self.logits(preprocess(image, self.info))
        n = len(self.info.class_names)
        if not (isinstance(out, np.ndarray) and out.ndim == 4 and out.shape[:2] == (1, n)):
            got = getattr(out, "shape", type(out).__name__)
            raise ModelError(
                f"{self.info.model_name or 'model'}: output {got}, expected (1, {n}, h, w)"
            )
        if not math.isfinite(float(out.sum(dtype=np.float64))):
            bad = int(np.count_nonzero(~np.isfinite(out)))
            if bad:
                raise ModelError(
                    f"{self.info.model_name or 'model'}: {bad} of {out.size} output values are "
                    "not finite (NaN or inf; an fp16 overflow on a GPU execution provider?); "
                    "no class map from this frame"
                )
        if self._channels is not None:
            out = out[:, self._channels]  # (1, C, h, w) in trailnav's class order
        return postprocess(out, image.shape[:2], stamp_s)


def _onnx_providers(providers: Sequence[str] | str | None, available: Sequence[str]) -> list[str]:
    if providers is None:
        return ["CPUExecutionProvider"]
    if providers == "auto":
        wanted = ["TensorrtExecutionProvider", "CUDAExecutionProvider", "CPUExecutionProvider"]
        return [p for p in wanted if p in available]
    chosen = [providers] if isinstance(providers, str) else list(providers)
    missing = [p for p in chosen if p not in available]
    if missing:
        raise ModelError(f"execution provider(s) {missing} not available; have {list(available)}")
    return chosen


class OnnxSegmenter(Segmenter):
    """An exported trailnav model run by ONNX Runtime (no torch).

    Args:
        path: the ``.onnx`` file written by :func:`trailnav.segmentation.export.export_onnx`
            or :func:`~trailnav.segmentation.export.quantize_int8`.
        providers: None (CPU), ``"auto"`` (TensorRT, CUDA, CPU: those installed), or a list of
            ONNX Runtime execution provider names.
        num_threads: intra-op threads (None: ONNX Runtime's default).

    Raises:
        ModelError: missing, truncated or non-ONNX file, a model not exported by trailnav, or
            inputs/outputs that do not match its metadata.
    """

    def __init__(
        self,
        path: str | Path,
        providers: Sequence[str] | str | None = None,
        num_threads: int | None = None,
    ) -> None:
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise ModelError(f"{self.path}: ONNX model file not found")
        opts = ort.SessionOptions()
        if num_threads is not None:
            opts.intra_op_num_threads = num_threads
        opts.log_severity_level = 3
        chosen = _onnx_providers(providers, ort.get_available_providers())
        try:
            self.session = ort.InferenceSession(str(self.path), opts, providers=chosen)
        except Exception as err:  # onnxruntime raises its own exception types
            raise ModelError(
                f"{self.path}: cannot load as an ONNX model ({type(err).__name__}); "
                "expected a model file from trailnav export (truncated or not ONNX?)"
            ) from err
        meta = self.session.get_modelmeta().custom_metadata_map
        self.info = ModelInfo.from_metadata(dict(meta), str(self.path))
        self._set_channel_order(str(self.path))
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        shape = inputs[0].shape if len(inputs) == 1 else None
        h, w = self.info.input_size
        if shape is None or len(shape) != 4 or shape[1] != 3 or tuple(shape[2:]) != (h, w):
            raise ModelError(
                f"{self.path}: expected one input (1, 3, {h}, {w}), got "
                f"{[tuple(i.shape) for i in inputs]}"
            )
        oshape = outputs[0].shape
        if len(oshape) != 4 or oshape[1] != len(self.info.class_names):
            raise ModelError(
                f"{self.path}: output {tuple(oshape)} does not have "
                f"{len(self.info.class_names)} class channels"
            )
        self.input_name = inputs[0].name
        self.providers = self.session.get_providers()
        self.num_threads = num_threads

    def logits(self, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Run the session on (1, 3, h, w)."""
        out = self.session.run(None, {self.input_name: batch})[0]
        return np.asarray(out, dtype=np.float32)


class TorchSegmenter(Segmenter):
    """A PyTorch segmentation model, from the registry or a training checkpoint.

    :func:`trailnav.training.checkpoint.segmenter_from_checkpoint` builds one from a checkpoint.

    Args:
        model: a ``torch.nn.Module`` mapping (B, 3, h, w) in [0, 1] to logits (B, C, h, w).
        input_size: (height, width); defaults to ``model.config.input_size``.
        class_names: defaults to trailnav's three classes.
        device: torch device string.
    """

    def __init__(
        self,
        model: Any,
        input_size: tuple[int, int] | None = None,
        class_names: Sequence[str] = CLASS_NAMES,
        device: str = "cpu",
    ) -> None:
        import torch

        self._torch = torch
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        cfg = getattr(model, "config", None)
        size = input_size or (tuple(cfg.input_size) if cfg is not None else None)
        if size is None:
            raise ModelError("TorchSegmenter: input_size is required for this model")
        self.info = ModelInfo(
            class_names=tuple(class_names),
            input_size=(int(size[0]), int(size[1])),
            model_name=getattr(cfg, "name", type(model).__name__),
        )
        self._set_channel_order(f"TorchSegmenter({self.info.model_name})")

    def logits(self, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Run the model on (1, 3, h, w)."""
        torch = self._torch
        with torch.inference_mode():
            out = self.model(torch.from_numpy(batch).to(self.device))
        return np.asarray(out.float().cpu().numpy(), dtype=np.float32)


def parse_providers(text: str) -> str | list[str] | None:
    """``--providers`` text as :class:`OnnxSegmenter` takes it: None (CPU), "auto" or a list."""
    text = text.strip()
    if text in ("", "cpu"):
        return None
    if text == "auto":
        return "auto"
    return [p.strip() for p in text.split(",") if p.strip()]


def load_segmenter(
    model: str | Path, providers: str = "cpu", num_threads: int | None = None
) -> OnnxSegmenter:
    """The ONNX Runtime segmenter for ``model`` (empty: the bundled int8 model).

    ``providers``: ``cpu``, ``auto`` (TensorRT, CUDA, CPU: those installed) or a comma-separated
    list of provider names. ``num_threads``: intra-op threads (None: ONNX Runtime's default).

    Raises:
        ModelError: the model file is missing, truncated or not a trailnav model, or a named
            execution provider is not installed.
    """
    path = Path(model) if str(model) else bundled_model_path("int8")
    return OnnxSegmenter(path, providers=parse_providers(providers), num_threads=num_threads)
