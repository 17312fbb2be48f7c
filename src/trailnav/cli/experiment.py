"""``trailnav experiment paper``: the paper's experiments as numbers, with a report."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "cmd_experiment"]

EPILOG = """\
examples:
  trailnav experiment paper --quick --out runs/paper_quick     # the small grid, minutes
  trailnav experiment paper --out runs/paper --docs-copy docs/results/paper/report.md  # full
  trailnav experiment paper --out runs/paper                   # again: resumes, reruns nothing

steps: data (generated garden / city / held-out sets) -> train (C, G, CG by one recipe, ONNX)
-> segmentation (IoU, qualitative grid, IoU vs trotting speed) -> navigation (CG model in closed
loop, learning only / paper / improved, 0.4-1.0 m/s, stress scenes) -> ablations (pixel vs
metric geometry, polynomial order, 2/4/8 Hz, 0/0.1/0.25 s latency) -> runtime. Each step's
result is kept under OUT/results/ and closed-loop runs under OUT/runs/, so an interrupted run
continues where it stopped. OUT/report.md holds the tables and figures.
"""


def add_parser(sub: Any) -> None:
    """Register ``experiment``."""
    p = sub.add_parser(
        "experiment",
        help="the paper's experiments as numbers: trailnav experiment paper --out DIR",
        description="Reproduce every experiment of the paper in the simulator (training C / G "
        "/ CG, segmentation, navigation with and without trajectory compensation, ablations, "
        "runtime) and write DIR/report.md with its figures and tables.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("which", choices=("paper",), help="the experiment")
    p.add_argument("--out", type=Path, required=True, help="output folder (resumable)")
    p.add_argument("--quick", action="store_true", help="the small grid (minutes, not hours)")
    p.add_argument("--workers", type=int, help="processes (default: all cores)")
    p.add_argument(
        "--docs-copy",
        type=Path,
        help="also write report.md here, with its figures and results beside it (to commit)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_experiment)


def cmd_experiment(args: argparse.Namespace) -> int:
    """Run or resume the experiment; print where the report is."""
    import time

    from trailnav.errors import ConfigError
    from trailnav.experiments import FULL, QUICK, run_paper_experiment

    grid = QUICK if args.quick else FULL
    if args.workers is not None:
        if args.workers < 1:
            raise ConfigError(f"--workers: expected at least 1, got {args.workers}")
        grid = replace(grid, workers=args.workers)
    t0 = time.monotonic()
    report = run_paper_experiment(grid, args.out, progress=not args.quiet, docs_copy=args.docs_copy)
    print(f"wrote {report} ({grid.name} grid) in {time.monotonic() - t0:.0f} s")
    return 0
