"""Size and CPU speed of the three EfficientNet-Lite segmenters at the robot's 320x240 input.

For ``efficientnet_lite0_fpn``, ``efficientnet_lite1_fpn`` and ``efficientnet_lite2_fpn``:

- parameters, and multiply-adds of one 320x240 frame (every convolution and the linear layers;
  BatchNorm, activations and resampling not counted);
- frames/s of ONNX Runtime fp32 and static int8 (QDQ, ``quantize_int8``), each model built with
  seeded random weights, exported to a temporary folder and calibrated on photos (default:
  ``tests/data/real_photos/images``), timed through the whole ``Segmenter.segment(frame)`` call
  (resize, normalisation, network, argmax, confidence) with ``trailnav.bench.segment``: the
  median of ``--frames`` calls after 2 warm-up calls, 2 intra-op threads unless told otherwise.

Everything runs in one process, so the ratios to Lite0 fp32 are comparable; the absolute
figures hold for the host printed first (``lscpu``'s model name) and a quiet machine. Run from
the repository root::

    python tools/encoder_speed.py --json encoder_speed.json
    python tools/encoder_speed.py --counts-only       # parameters and multiply-adds alone
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

import torch
from torch import nn

from trailnav.bench.segment import bench_segment
from trailnav.data.io import read_spread
from trailnav.segmentation import create_model
from trailnav.segmentation.models import count_parameters

MODELS = ("efficientnet_lite0_fpn", "efficientnet_lite1_fpn", "efficientnet_lite2_fpn")
WIDTH, HEIGHT = 320, 240
PHOTOS = Path(__file__).resolve().parents[1] / "tests" / "data" / "real_photos" / "images"
CALIBRATION_FRAMES = 8


def cpu_model() -> str:
    """The CPU's model name from ``lscpu`` (the platform's processor string without it)."""
    try:
        out = subprocess.run(
            ["lscpu"], capture_output=True, text=True, check=True, env={**os.environ, "LC_ALL": "C"}
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or platform.machine()
    for line in out.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "Model name":
            return value.strip()
    return platform.processor() or platform.machine()


def multiply_adds(model: nn.Module, height: int, width: int) -> int:
    """Multiply-adds of one (1, 3, height, width) forward pass in convolutions and linears."""
    total = 0

    def conv(m: nn.Conv2d, _inp: Any, out: torch.Tensor) -> None:
        nonlocal total
        kh, kw = m.kernel_size
        total += out.numel() * (m.in_channels // m.groups) * kh * kw  # out: (1, C, H', W')

    def linear(m: nn.Linear, _inp: Any, out: torch.Tensor) -> None:
        nonlocal total
        total += out.numel() * m.in_features

    hooks = [
        m.register_forward_hook(conv if isinstance(m, nn.Conv2d) else linear)
        for m in model.modules()
        if isinstance(m, nn.Conv2d | nn.Linear)
    ]
    try:
        with torch.no_grad():
            model(torch.rand(1, 3, height, width))
    finally:
        for h in hooks:
            h.remove()
    return total


def main() -> None:
    """Print the host, the sizes and (unless --counts-only) the frames/s of each model."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=100, help="timed calls per figure (100)")
    p.add_argument("--threads", type=int, default=2, help="intra-op threads (2)")
    p.add_argument("--images", type=Path, default=PHOTOS, help="calibration photos folder")
    p.add_argument("--counts-only", action="store_true", help="skip the timing")
    p.add_argument("--json", type=Path, help="also write the figures here")
    args = p.parse_args()

    import onnxruntime

    host = {
        "cpu": cpu_model(),
        "cpus": os.cpu_count(),
        "threads": args.threads,
        "onnxruntime": onnxruntime.__version__,
        "torch": torch.__version__,
    }
    print(
        f"host: {host['cpu']} ({host['cpus']} logical CPUs); {args.threads} intra-op threads; "
        f"ONNX Runtime {host['onnxruntime']}"
    )
    torch.set_num_threads(args.threads)
    sizes: dict[str, dict[str, int]] = {}
    for name in MODELS:
        torch.manual_seed(0)
        model = create_model(name, input_size=(HEIGHT, WIDTH)).eval()
        sizes[name] = {
            "parameters": count_parameters(model),
            "multiply_adds": multiply_adds(model, HEIGHT, WIDTH),
        }
    fps: dict[str, float] = {}
    if not args.counts_only:
        results = bench_segment(
            models=MODELS,
            sizes=((WIDTH, HEIGHT),),
            frames=args.frames,
            threads=args.threads,
            calibration_frames=CALIBRATION_FRAMES,
            backends=("onnx_fp32", "onnx_int8"),
            baseline=MODELS[0],
            images=read_spread(args.images, CALIBRATION_FRAMES + 1),
        )
        fps = {r["name"]: r["value"] for r in results if r["unit"] == "frames/s"}

    print(f"\n{WIDTH}x{HEIGHT}, ONNX Runtime, frames/s (x {MODELS[0]} fp32):")
    print(f"{'model':<24} {'params':>8} {'mult-adds':>10} {'fp32':>15} {'int8':>15}")
    base = fps.get(f"segment_{MODELS[0]}_onnx_fp32_{WIDTH}x{HEIGHT}")
    rows = []
    for name in MODELS:
        row: dict[str, Any] = {"model": name, **sizes[name]}
        cells = []
        for precision in ("fp32", "int8"):
            value = fps.get(f"segment_{name}_onnx_{precision}_{WIDTH}x{HEIGHT}")
            row[f"{precision}_frames_s"] = value
            cells.append(f"{value:7.1f} ({value / base:.2f}x)" if value and base else "-")
        rows.append(row)
        print(
            f"{name:<24} {sizes[name]['parameters'] / 1e6:7.2f}M "
            f"{sizes[name]['multiply_adds'] / 1e9:9.3f}G {cells[0]:>15} {cells[1]:>15}"
        )
    if args.json:
        doc = {"host": host, "input": [WIDTH, HEIGHT], "frames": args.frames, "models": rows}
        args.json.write_text(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
