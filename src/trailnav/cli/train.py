"""``trailnav train``: train a segmentation model from a YAML config (TrainConfig)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import check_output_dir, check_output_file
from trailnav.errors import ConfigError

__all__ = ["add_parser", "cmd_train", "resolve_config_path"]

EPILOG = """\
examples:
  trailnav train --config bundled --out runs/bundled          # a preset by name
  trailnav train --config my_site.yaml --out runs/site
  trailnav train --config my_site.yaml --out runs/site --resume   # continue after a stop
  trailnav train --config paper --data-root /data --epochs 150 --device cuda
  torchrun --nproc-per-node 4 -m trailnav train --config my_site.yaml --out runs/ddp

presets (src/trailnav/training/configs/): default, paper, sim, bundled, bundled_stage2, site.
Relative dataset paths in a
config are taken from --data-root (default: the current folder). The run folder gets
config.yaml (the resolved config), last.pt / best.pt, history.json, loss.png, tensorboard/
(null in the JSON files where a metric is undefined). A training epoch or a validation set
without one labelled pixel (every label ignore) stops the run with an error.
"""


def add_parser(sub: Any) -> None:
    """Register ``train``."""
    p = sub.add_parser(
        "train",
        help="train a segmentation model from a YAML config",
        description="Cross-entropy training (ignore index 255) of an ERFNet variant on the "
        "config's weighted dataset mix, validating per-class IoU / mIoU every epoch, with "
        "atomic checkpoints, early stopping, TensorBoard scalars and a loss plot.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--config", required=True, help="YAML file filling TrainConfig, or a preset name"
    )
    p.add_argument("--out", type=Path, help="run folder (default runs/train/<config name>)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    p.add_argument(
        "--data-root", type=Path, help="relative dataset paths start here (default: cwd)"
    )
    p.add_argument("--epochs", type=int, help="override epochs")
    p.add_argument("--batch-size", type=int, help="override batch_size")
    p.add_argument("--samples-per-epoch", type=int, help="override samples_per_epoch")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="override device")
    p.add_argument(
        "--stop-after-epochs", type=int, help="end after this many epochs (resume later)"
    )
    p.add_argument(
        "--skip-bad",
        action="store_true",
        help="report and skip bad files in every data source (as skip_bad: true in each)",
    )
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", type=Path, help="write the run summary as JSON here")
    p.set_defaults(func=cmd_train)


def resolve_config_path(name: str) -> Path:
    """A config file path, or a preset name from ``trailnav/training/configs``."""
    path = Path(name)
    if path.is_file():
        return path
    import trailnav.training as tr

    preset = Path(tr.__file__).parent / "configs" / f"{name}.yaml"
    if preset.is_file() and path.suffix == "":
        return preset
    presets = sorted(p.stem for p in preset.parent.glob("*.yaml"))
    raise ConfigError(f"{name}: config file not found (nor a preset; presets are {presets})")


def cmd_train(args: argparse.Namespace) -> int:
    """Train and print a summary."""
    from trailnav.config import load_yaml
    from trailnav.training.config import TrainConfig

    path = resolve_config_path(args.config)
    cfg = load_yaml(TrainConfig, path)
    over: dict[str, Any] = {}
    for flag in ("epochs", "batch_size", "samples_per_epoch"):
        v = getattr(args, flag)
        if v is not None:
            if v < 1:
                raise ConfigError(f"--{flag.replace('_', '-')}: expected at least 1, got {v}")
            over[flag] = v
    if args.device:
        over["device"] = args.device
    if args.quiet:
        over["progress"] = False
    if args.skip_bad:
        over["data"] = tuple(dataclasses.replace(d, skip_bad=True) for d in cfg.data)
    cfg = dataclasses.replace(cfg, **over)
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    from trailnav.training.loop import train

    out = args.out or Path("runs/train") / path.stem
    check_output_dir(out, "--out")
    if args.json is not None:
        check_output_file(args.json, "--json")
    summary = train(
        cfg,
        out,
        resume=args.resume,
        base_dir=args.data_root,
        stop_after_epochs=args.stop_after_epochs,
    )
    last = summary["last"]
    metric = cfg.early_stopping_metric
    best = summary.get("best_" + metric)
    best_txt = f"{best:.4f}" if isinstance(best, float) else str(best)
    print(
        f"trained {cfg.model} for {summary['epochs_run']} epoch(s) in {summary['time_s']:.0f} s"
        + (
            f" ({summary['epochs_total']} in all, with the resumed ones)"
            if summary["epochs_total"] != summary["epochs_run"]
            else ""
        )
        + "; "
        f"best {metric} {best_txt} at epoch {summary['best_epoch']}"
        + (" (stopped early)" if summary["stopped_early"] else "")
    )
    if "miou" in last:
        trav = last.get("iou_traversable", float("nan"))
        print(
            f"last epoch: train loss {last['train_loss']:.4f}, val loss {last['val_loss']:.4f}, "
            f"mIoU {last['miou']:.3f}, traversable IoU {trav:.3f}"
        )
    if summary["best_checkpoint"] is not None:
        print(f"checkpoints: {summary['checkpoint']}, {summary['best_checkpoint']}")
    else:
        print(f"checkpoint: {summary['checkpoint']} (no epoch was best: no best.pt)")
    if args.json:
        from trailnav.training.metrics import json_text

        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json_text(summary, default=str))
    return 0
