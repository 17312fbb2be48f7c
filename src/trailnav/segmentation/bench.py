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
import numpy.typing as npt

__all__ = ["BACKENDS", "bench_segment", "rendered_frames"]

BACKENDS = ("onnx_fp32", "onnx_int8", "torch")
DEFAULT_MODELS = (
    "erfnet",
    "erfnet_pegasus",
    "erfnet_pegasus_fast",
    "erfnet_pegasus_lite",
    "efficientnet_lite0_fpn",
)
DEFAULT_SIZES = ((320, 240), (640, 480))  # (width, height)


def rendered_frames(n: int, width: int, height: int, seed: int = 0) -> list[npt.NDArray[np.uint8]]:
    """``n`` RGB garden frames from the simulator, along one seeded trail."""
    from trailnav.camera import Camera
    from trailnav.config import CameraConfig
    from trailnav.sim import RenderConfig, Renderer, SceneConfig, Trail, TrailConfig, build_scene

    trail = Trail(TrailConfig(length_m=20.0), seed=seed)
    scene = build_scene(trail, SceneConfig(), seed=seed, rgb=True)
    r = Renderer(scene, Camera.from_config(CameraConfig()), RenderConfig(width, height))
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        pose = trail.pose_at(float(rng.uniform(0.0, 15.0)), float(rng.uniform(-0.2, 0.2)))
        frame = r.render(pose, t_s=0.1 * i, speed_m_s=float(rng.uniform(0.2, 1.0)), rgb=True)
        assert frame.image is not None
        out.append(frame.image)
    return out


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

    from trailnav.segmentation.backends import OnnxSegmenter, TorchSegmenter
    from trailnav.segmentation.export import export_onnx, quantize_int8
    from trailnav.segmentation.registry import create_model

    n_threads = threads or os.cpu_count() or 1
    torch.set_num_threads(n_threads)
    names = ["erfnet", *[m for m in models if m != "erfnet"]]
    say = log or (lambda _msg: None)
    cores = os.cpu_count() or 1
    note = "all cores" if n_threads >= cores else f"of {cores} cores"
    say(f"bench segment: ONNX Runtime and torch with {n_threads} intra-op threads ({note})")
    big_w, big_h = max(sizes)
    calib_src = rendered_frames(max(calibration_frames, 1) + 1, big_w, big_h)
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
