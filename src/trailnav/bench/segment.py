"""Benchmark of the segmenters: frames/s of ONNX Runtime fp32 / int8 and torch eager.

For every model and resolution, a model with random (seeded) weights is exported to a temporary
folder, quantised to static int8 on a few frames rendered by the simulator, and timed through
the full ``Segmenter.segment(frame)`` call (resize, normalisation, network, argmax, confidence)
on a rendered frame of that size. The baseline is the reference ``erfnet`` with ONNX Runtime
fp32 at the same resolution, measured in the same process: every figure comes with its ratio
to it. ONNX Runtime and torch use all cores (intra-op threads = ``os.cpu_count()``). Wired to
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

from trailnav.segmentation.backends import OnnxSegmenter, TorchSegmenter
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
    log: Callable[[str], None] | None = print,
) -> list[dict[str, Any]]:
    """Measure every (model, size, backend) in this process.

    Args:
        models: registry names; ``erfnet`` is always measured (the baseline).
        sizes: (width, height) input resolutions.
        frames: timed calls per measurement.
        threads: intra-op threads for ONNX Runtime and torch (default: all cores).
        calibration_frames: rendered frames for the int8 calibration.
        log: progress lines (None: quiet).

    Returns:
        ``[{"name", "value", "unit"}]``: ``segment_<model>_<backend>_<W>x<H>`` in frames/s,
        ``ratio_<model>_<backend>_<W>x<H>`` (x the baseline ``erfnet`` onnx_fp32 at that size),
        and ``threads`` (the intra-op thread count used).
    """
    import torch

    from trailnav.segmentation.export import export_onnx, quantize_int8

    n_threads = threads or os.cpu_count() or 1
    torch.set_num_threads(n_threads)
    names = ["erfnet", *[m for m in models if m != "erfnet"]]
    say = log or (lambda _msg: None)
    cores = os.cpu_count() or 1
    note = "all cores" if n_threads >= cores else f"of {cores} cores"
    say(f"bench segment: ONNX Runtime and torch with {n_threads} intra-op threads ({note})")
    big_w, big_h = max(sizes)
    calib_src = trail_images(max(calibration_frames, 1) + 1, (big_w, big_h), seed=0)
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
                quantize_int8(fp32, int8, calib, check=False)
                segs: dict[str, Any] = {
                    "onnx_fp32": OnnxSegmenter(fp32, num_threads=n_threads),
                    "onnx_int8": OnnxSegmenter(int8, num_threads=n_threads),
                    "torch": TorchSegmenter(model),
                }
                for backend in BACKENDS:
                    seg = segs[backend]
                    fps = _fps(partial(seg.segment, probe), frames)
                    if name == "erfnet" and backend == "onnx_fp32":
                        base = fps
                    assert base is not None
                    results.append(
                        {
                            "name": f"segment_{name}_{backend}_{tag}",
                            "value": fps,
                            "unit": "frames/s",
                        }
                    )
                    results.append(
                        {"name": f"ratio_{name}_{backend}_{tag}", "value": fps / base, "unit": "x"}
                    )
                    ratio = fps / base
                    say(f"  {name:<20} {backend:<9} {tag:>7}: {fps:7.1f} frames/s ({ratio:.2f}x)")
    return results
