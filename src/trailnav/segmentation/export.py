"""Export to ONNX (self-describing, parity-checked) and static int8 quantisation.

``export_onnx`` writes the model with its class names, input size and normalisation in the
ONNX metadata, then runs the file with ONNX Runtime and compares it with PyTorch.
``quantize_int8`` makes a static int8 model (QDQ format, per-channel weights, activations
calibrated on real frames) with ONNX Runtime's ``quantize_static``; dynamic quantisation is
not offered: on this kind of network it is several times slower than fp32 on a CPU.
"""

from __future__ import annotations

import logging
import tempfile
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch

from trailnav.segmentation.backends import ModelInfo, OnnxSegmenter, preprocess
from trailnav.segmentation.deploy import deployable
from trailnav.segmentation.errors import ModelError
from trailnav.types import CLASS_NAMES

__all__ = ["ExportReport", "export_onnx", "quantize_int8", "set_metadata"]


@dataclass(frozen=True)
class ExportReport:
    """The result of an export or quantisation and its check against the reference.

    Attributes:
        path: the written file.
        max_abs_diff: largest absolute logit difference to the reference on the check inputs.
        argmax_agreement: fraction of pixels whose class agrees with the reference.
        size_bytes: file size.
    """

    path: Path
    max_abs_diff: float
    argmax_agreement: float
    size_bytes: int


def set_metadata(path: str | Path, entries: dict[str, str]) -> None:
    """Write ``entries`` into the ONNX file's ``metadata_props`` (replacing same keys)."""
    import onnx

    model = onnx.load(str(path))
    keep = [p for p in model.metadata_props if p.key not in entries]
    del model.metadata_props[:]
    model.metadata_props.extend(keep)
    for k, v in entries.items():
        model.metadata_props.add(key=k, value=v)
    onnx.save(model, str(path))


def _compare(ref: npt.NDArray[np.float32], got: npt.NDArray[np.float32]) -> tuple[float, float]:
    diff = float(np.abs(ref - got).max())
    agree = float((ref.argmax(1) == got.argmax(1)).mean())
    return diff, agree


def export_onnx(
    model: torch.nn.Module,
    path: str | Path,
    *,
    input_size: tuple[int, int] | None = None,
    class_names: Sequence[str] = CLASS_NAMES,
    opset: int = 17,
    check: bool = True,
    atol: float = 1e-3,
    check_images: Iterable[npt.NDArray[np.uint8]] | None = None,
) -> ExportReport:
    """Write ``model`` as ONNX (input ``image`` (1, 3, H, W) float in [0, 1], output ``logits``).

    The graph is that of :func:`~trailnav.segmentation.deploy.deployable` (the downsamplers'
    batch norms folded, which int8 quantisation needs); the parity check compares it with
    ``model`` itself.

    Args:
        model: an ERFNet (its ``config.input_size`` is the default input size).
        path: output ``.onnx`` file.
        input_size: (height, width), overriding the model's.
        class_names: stored in the metadata; must match the model's output channels.
        opset: ONNX opset.
        check: run the file with ONNX Runtime and compare with PyTorch.
        atol: largest allowed absolute logit difference in the check.
        check_images: RGB uint8 frames for the check (default: two random images).

    Raises:
        ModelError: invalid sizes, or the parity check fails.
    """
    path = Path(path)
    cfg = getattr(model, "config", None)
    size = input_size or (tuple(cfg.input_size) if cfg is not None else None)
    if size is None:
        raise ModelError("export_onnx: input_size is required for this model")
    h, w = int(size[0]), int(size[1])
    if h % 8 or w % 8:
        raise ModelError(f"export_onnx: input size {(h, w)} must be multiples of 8")
    info = ModelInfo(
        class_names=tuple(class_names),
        input_size=(h, w),
        model_name=getattr(cfg, "name", type(model).__name__),
    )
    was_training = model.training
    model = model.eval().cpu()
    dummy = torch.zeros(1, 3, h, w)
    with torch.no_grad():
        n_out = model(dummy).shape[1]
    if n_out != len(class_names):
        raise ModelError(f"export_onnx: model has {n_out} outputs but {len(class_names)} names")
    path.parent.mkdir(parents=True, exist_ok=True)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notices
        torch.onnx.export(
            deployable(model),  # the same function, in a graph that quantises well
            (dummy,),
            str(path),
            input_names=["image"],
            output_names=["logits"],
            opset_version=opset,
            do_constant_folding=True,
            dynamo=False,
        )
    meta = info.metadata()
    if cfg is not None and hasattr(cfg, "to_dict"):
        import json

        meta["trailnav.model_config"] = json.dumps(cfg.to_dict())
    set_metadata(path, meta)
    diff, agree = 0.0, 1.0
    if check:
        seg = OnnxSegmenter(path)
        images = list(check_images) if check_images is not None else _random_frames(2, h, w)
        diffs, agrees = [], []
        for img in images:
            x = preprocess(img, info)
            with torch.no_grad():
                ref = model(torch.from_numpy(x)).numpy()
            d, a = _compare(ref, seg.logits(x))
            diffs.append(d)
            agrees.append(a)
        diff, agree = max(diffs), float(np.mean(agrees))
        if diff > atol:
            raise ModelError(
                f"{path}: ONNX Runtime output differs from PyTorch by {diff:.3g} (> atol {atol})"
            )
    model.train(was_training)
    return ExportReport(path, diff, agree, path.stat().st_size)


def _random_frames(n: int, h: int, w: int) -> list[npt.NDArray[np.uint8]]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(n)]


def _float_nodes(path: Path) -> list[str]:
    """Nodes left in float by :func:`quantize_int8`: the first downsampler's.

    It reads the 3-channel image, where an int8 convolution gains nothing, and its max-pool
    would run as ONNX Runtime's uint8 NCHW MaxPool, its slowest kernel here: kept in float, the
    int8 ``erfnet_pegasus_lite`` runs at 75 instead of 64 frames/s (320x240, this machine).
    """
    import onnx

    graph = onnx.load(str(path), load_external_data=False).graph
    return [n.name for n in graph.node if n.name.startswith("/initial_block/")]


class _Calibration:
    """onnxruntime CalibrationDataReader over RGB frames."""

    def __init__(self, frames: Sequence[npt.NDArray[np.uint8]], info: ModelInfo, name: str):
        self._it = iter([{name: preprocess(f, info)} for f in frames])

    def get_next(self) -> dict[str, Any] | None:
        return next(self._it, None)

    def rewind(self) -> None:  # pragma: no cover - used by some calibrators only
        pass


def quantize_int8(
    fp32_path: str | Path,
    out_path: str | Path,
    calibration_frames: Iterable[npt.NDArray[np.uint8]],
    *,
    per_channel: bool = True,
    check: bool = True,
    min_agreement: float = 0.9,
) -> ExportReport:
    """Static int8 quantisation (QDQ, uint8 activations, int8 per-channel weights, MinMax).

    The first downsampler stays in float (:func:`_float_nodes`).

    Args:
        fp32_path: a model written by :func:`export_onnx`.
        out_path: the int8 model (same metadata, ``trailnav.precision`` = ``int8``).
        calibration_frames: RGB uint8 frames like those the robot will see (tens to hundreds).
        per_channel: per-output-channel weight scales.
        check: compare the int8 model's classes with the fp32 model's on the frames.
        min_agreement: smallest allowed fraction of agreeing pixels in the check.

    Raises:
        ModelError: the input is not a trailnav ONNX model, no frames, or the check fails.
    """
    from onnxruntime.quantization import (
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )

    fp32_path, out_path = Path(fp32_path), Path(out_path)
    ref = OnnxSegmenter(fp32_path)
    frames = list(calibration_frames)
    if not frames:
        raise ModelError("quantize_int8: calibration_frames is empty; give tens of real frames")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        src = fp32_path
        try:
            from onnxruntime.quantization.shape_inference import quant_pre_process

            pre = Path(tmp) / "pre.onnx"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                quant_pre_process(str(fp32_path), str(pre), skip_symbolic_shape=True)
            src = pre
        except Exception:  # pre-processing is an optimisation only
            src = fp32_path
        root_log = logging.getLogger()
        level = root_log.level
        root_log.setLevel(logging.ERROR)  # onnxruntime logs per-tensor notices to the root logger
        try:
            quantize_static(
                str(src),
                str(out_path),
                _Calibration(frames, ref.info, ref.input_name),
                quant_format=QuantFormat.QDQ,
                # uint8 activations with int8 weights (U8S8): on x86 ONNX Runtime's int8
                # convolutions use the u8 x s8 dot-product instructions (VNNI); with int8
                # activations (S8S8) it is 25 % slower than U8S8 here (erfnet, 320x240).
                activation_type=QuantType.QUInt8,
                weight_type=QuantType.QInt8,
                per_channel=per_channel,
                calibrate_method=CalibrationMethod.MinMax,
                nodes_to_exclude=_float_nodes(src),
            )
        finally:
            root_log.setLevel(level)
    meta = ref.info.metadata()
    meta["trailnav.precision"] = "int8"
    set_metadata(out_path, meta)
    diff, agree = 0.0, 1.0
    if check:
        q = OnnxSegmenter(out_path)
        diffs, agrees = [], []
        for f in frames:
            x = preprocess(f, ref.info)
            d, a = _compare(ref.logits(x), q.logits(x))
            diffs.append(d)
            agrees.append(a)
        diff, agree = max(diffs), float(np.mean(agrees))
        if agree < min_agreement:
            raise ModelError(
                f"{out_path}: int8 classes agree with fp32 on only {agree:.1%} of the pixels "
                f"(< {min_agreement:.0%}); use more / more typical calibration frames"
            )
    return ExportReport(out_path, diff, agree, out_path.stat().st_size)
