"""Benchmark of the segmenters: frames/s of ONNX Runtime fp32 / int8 and torch eager.

For every model and resolution, a model with random (seeded) weights is exported to a temporary
folder, quantised to static int8 on a few frames (rendered by the simulator, or given images),
and timed through the full ``Segmenter.segment(frame)`` call (resize, normalisation, network,
argmax, confidence) on a frame of that size. The baseline (the reference ``erfnet`` unless
another model is named) with ONNX Runtime fp32 at the same resolution is measured in the same
process: every figure comes with its ratio to it. ONNX Runtime and torch use all cores
(intra-op threads = ``os.cpu_count()``) unless told otherwise. Wired to
``trailnav bench segment --json``; imports torch and onnxruntime.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import ConfigError
from trailnav.segmentation.backends import OnnxSegmenter, Segmenter, TorchSegmenter
from trailnav.segmentation.registry import create_model
from trailnav.sim.frames import trail_images

__all__ = ["BACKENDS", "bench_segment"]

BACKENDS = ("onnx_fp32", "onnx_int8", "torch")
DEFAULT_MODELS = (
    "erfnet",
    "erfnet_pegasus",
    "erfnet_pegasus_fast",
    "erfnet_pegasus_lite",
    "efficientnet_lite0_fpn",
    "efficientnet_lite1_fpn",
    "efficientnet_lite2_fpn",
)
DEFAULT_SIZES = ((320, 240), (640, 480))  # (width, height)


def _fps(fn: Callable[[], Any], frames: int) -> float:
    """Frames per second from the median of ``frames`` timed calls (after 2 warm-up calls)."""
    fn()
    fn()
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1.0 / float(np.median(times))


def bench_segment(
    *,
    models: Sequence[str] = DEFAULT_MODELS,
    sizes: Sequence[tuple[int, int]] = DEFAULT_SIZES,
    frames: int = 20,
    threads: int | None = None,
    calibration_frames: int = 8,
    backends: Sequence[str] = BACKENDS,
    baseline: str = "erfnet",
    images: Sequence[npt.NDArray[np.uint8]] | None = None,
    log: Callable[[str], None] | None = print,
) -> list[dict[str, Any]]:
    """Measure every (model, size, backend) in this process.

    Args:
        models: registry names; the baseline is always measured, first.
        sizes: (width, height) input resolutions.
        frames: timed calls per measurement.
        threads: intra-op threads for ONNX Runtime and torch (default: all cores).
        calibration_frames: frames for the int8 calibration.
        backends: a subset of :data:`BACKENDS`; the baseline's ``onnx_fp32`` is always timed.
        baseline: the registry name every ratio refers to (its ONNX Runtime fp32 figure).
        images: RGB uint8 images (any sizes; resized to each size): the first is the timed
            frame, the next ``calibration_frames`` calibrate int8. Default: rendered trails.
        log: progress lines (None: quiet).

    Returns:
        ``[{"name", "value", "unit"}]``: ``segment_<model>_<backend>_<W>x<H>`` in frames/s,
        ``ratio_<model>_<backend>_<W>x<H>`` (x the baseline's onnx_fp32 at that size),
        and ``threads`` (the intra-op thread count used).

    Raises:
        ConfigError: an unknown backend, or fewer than 2 images.
    """
    import torch

    from trailnav.segmentation.export import export_onnx, quantize_int8

    unknown = sorted(set(backends) - set(BACKENDS))
    if unknown:
        raise ConfigError(f"backends: {unknown} are not among {list(BACKENDS)}")
    if images is not None and len(images) < 2:
        raise ConfigError("images: expected a timed frame and at least one calibration frame")
    n_threads = threads or os.cpu_count() or 1
    torch.set_num_threads(n_threads)
    names = [baseline, *[m for m in models if m != baseline]]
    say = log or (lambda _msg: None)
    cores = os.cpu_count() or 1
    note = "all cores" if n_threads >= cores else f"of {cores} cores"
    say(f"bench segment: ONNX Runtime and torch with {n_threads} intra-op threads ({note})")
    big_w, big_h = max(sizes)
    n_calib = max(calibration_frames, 1)
    if images is None:
        calib_src = trail_images(n_calib + 1, (big_w, big_h), seed=0)
    else:
        calib_src = list(images[: n_calib + 1])
    results: list[dict[str, Any]] = [{"name": "threads", "value": n_threads, "unit": "threads"}]
    with tempfile.TemporaryDirectory(prefix="trailnav-bench-") as tmp:
        for w, h in sizes:
            tag = f"{w}x{h}"
            frames_wh = [
                np.asarray(cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA), np.uint8)
                for f in calib_src
            ]
            probe, calib = frames_wh[0], frames_wh[1:]
            base = None
            for name in names:
                torch.manual_seed(0)
                model = create_model(name, input_size=(h, w)).eval()
                fp32 = Path(tmp) / f"{name}_{tag}.onnx"
                int8 = Path(tmp) / f"{name}_{tag}_int8.onnx"
                export_onnx(model, fp32, check_images=[probe])
                timed = [
                    b for b in BACKENDS if b in backends or (name == baseline and b == "onnx_fp32")
                ]
                if "onnx_int8" in timed:
                    quantize_int8(fp32, int8, calib, check=False)
                for backend in timed:
                    seg: Segmenter = (
                        TorchSegmenter(model)
                        if backend == "torch"
                        else OnnxSegmenter(
                            int8 if backend == "onnx_int8" else fp32, num_threads=n_threads
                        )
                    )
                    fps = _fps(partial(seg.segment, probe), frames)
                    if name == baseline and backend == "onnx_fp32":
                        base = fps
                    assert base is not None
                    ratio = fps / base
                    results.append(
                        {
                            "name": f"segment_{name}_{backend}_{tag}",
                            "value": fps,
                            "unit": "frames/s",
                        }
                    )
                    results.append(
                        {"name": f"ratio_{name}_{backend}_{tag}", "value": ratio, "unit": "x"}
                    )
                    say(f"  {name:<22} {backend:<9} {tag:>7}: {fps:7.1f} frames/s ({ratio:.2f}x)")
    return results
