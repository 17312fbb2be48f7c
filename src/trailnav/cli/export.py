"""``trailnav export``: a checkpoint to self-describing ONNX (fp32, and static int8)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import check_output_file, input_side_px, positive_int
from trailnav.errors import ConfigError

__all__ = ["add_parser", "calibration_frames", "cmd_export"]

EPILOG = """\
examples:
  trailnav export --checkpoint runs/bundled/best.pt --out model.onnx
  # + static int8 (model_int8.onnx), calibrated on frames like the robot's
  trailnav export --checkpoint runs/bundled/best.pt --out model.onnx --int8 \\
      --calibration data/garden_val
  # the same weights at another input size (the network is fully convolutional)
  trailnav export --checkpoint runs/bundled/best.pt --out model_640.onnx --height 480 --width 640

The ONNX file holds class names, input size and normalisation in its metadata and is checked
against PyTorch with ONNX Runtime after writing; the int8 file is checked against the fp32 one.
--calibration takes a folder of images (a generated garden set's images/, a Cityscapes tree's
leftImg8bit/, or any folder, searched recursively); without it, frames are rendered by the
simulator's garden.
"""


def add_parser(sub: Any) -> None:
    """Register ``export``."""
    p = sub.add_parser(
        "export",
        help="export a checkpoint to ONNX (fp32, optional static int8)",
        description="Write an ONNX model with its metadata, check it against PyTorch, and "
        "optionally quantise it to static int8 with calibration frames.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="a training checkpoint (.pt)")
    p.add_argument("--out", type=Path, required=True, help="the fp32 .onnx file")
    p.add_argument(
        "--height",
        type=input_side_px,
        help="input height, a multiple of 8 up to 2048 (default: the checkpoint's)",
    )
    p.add_argument(
        "--width",
        type=input_side_px,
        help="input width, a multiple of 8 up to 2048 (default: the checkpoint's)",
    )
    p.add_argument("--int8", action="store_true", help="also write a static int8 model")
    p.add_argument("--int8-out", type=Path, help="the int8 file (default OUT stem + _int8)")
    p.add_argument("--calibration", type=Path, help="folder of calibration images")
    p.add_argument(
        "--weights-out",
        type=Path,
        help="also write the model weights alone (float16 .pt) to start fine-tuning from "
        "(TrainConfig.init); the bundled model's are trailnav/models/bundled_weights.pt",
    )
    p.add_argument(
        "--calibration-frames",
        type=positive_int,
        default=64,
        help="calibration images used (default 64)",
    )
    p.set_defaults(func=cmd_export)


def calibration_frames(folder: Path | None, n: int, size_hw: tuple[int, int]) -> list[Any]:
    """``n`` RGB frames evenly spread over the images under ``folder`` (or rendered ones)."""
    from trailnav.data.io import read_spread

    if folder is None:
        from trailnav.sim.frames import trail_images

        return trail_images(n, (size_hw[1], size_hw[0]), seed=0)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: calibration folder not found")
    for sub in ("images", "leftImg8bit"):
        if (folder / sub).is_dir():
            folder = folder / sub
            break
    return list(read_spread(folder, n))  # DatasetError naming the folder when it holds none


def cmd_export(args: argparse.Namespace) -> int:
    """Export (and quantise) and print the checks."""
    from trailnav.segmentation.export import export_onnx, quantize_int8
    from trailnav.training.checkpoint import model_from_checkpoint

    if args.calibration is not None and not args.int8:
        raise ConfigError("--calibration is only used with --int8")
    out8 = args.int8_out or args.out.with_name(f"{args.out.stem}_int8{args.out.suffix}")
    check_output_file(args.out, "--out")
    if args.int8:
        check_output_file(out8, "--int8-out")
    if args.weights_out is not None:
        check_output_file(args.weights_out, "--weights-out")
    model: Any = model_from_checkpoint(args.checkpoint)
    h0, w0 = model.config.input_size
    size = (args.height or h0, args.width or w0)
    frames = None
    if args.int8:
        frames = calibration_frames(args.calibration, args.calibration_frames, size)
    rep = export_onnx(model, args.out, input_size=size, check_images=frames[:4] if frames else None)
    print(
        f"wrote {rep.path} ({rep.size_bytes / 1e6:.1f} MB, {model.config.name}, "
        f"{size[1]}x{size[0]}): max |ONNX - torch| {rep.max_abs_diff:.2e}, "
        f"class agreement {rep.argmax_agreement:.2%}"
    )
    if args.int8:
        assert frames is not None
        q = quantize_int8(args.out, out8, frames)
        src = args.calibration or "rendered garden frames"
        print(
            f"wrote {q.path} ({q.size_bytes / 1e6:.1f} MB, static int8, {len(frames)} "
            f"calibration frames from {src}): class agreement with fp32 {q.argmax_agreement:.2%}"
        )
    if args.weights_out is not None:
        from trailnav.training.checkpoint import save_weights

        w = save_weights(args.checkpoint, args.weights_out)
        print(f"wrote {w} ({w.stat().st_size / 1e6:.1f} MB, float16 weights for fine-tuning)")
    return 0
