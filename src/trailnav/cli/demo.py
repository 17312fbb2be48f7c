"""``trailnav demo``: the closed-loop garden demo (what ``make demo`` runs)."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from trailnav.config import FILTERS

__all__ = ["add_parser", "cmd_demo"]

EPILOG = """\
examples:
  trailnav demo                      # writes demo_out/demo.mp4, summary.md, summary.json
  trailnav demo --out /tmp/d --seed 4 --speed 0.8 --trails 4
  trailnav demo --perception oracle+faults --fault-rate 0.3   # ground truth with faults
  trailnav demo --perception oracle+faults --fault-rate 0.1 --fault-duration 1 2   # persistent ones
  trailnav demo --model runs/site/model_fp32.onnx             # your own model
"""


def add_parser(sub: Any) -> None:
    """Register ``demo``."""
    p = sub.add_parser(
        "demo",
        help="closed-loop garden demo: a recorded run plus a small filter comparison",
        description="Follow a procedural garden trail in closed loop with the improved filter "
        "at 0.6 m/s, the bundled segmentation model segmenting the rendered camera frames, and "
        "record demo.mp4 (camera view, class-map overlay, midpoints, fitted path, heading "
        "arrow, top-down inset); then compare learning-only, the paper's compensation and the "
        "improved filter on a few more trails.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder")
    p.add_argument("--seed", type=int, default=1, help="trail seed of the recorded run")
    p.add_argument("--speed", type=float, default=0.6, help="forward speed, m/s")
    p.add_argument("--length", type=float, default=40.0, help="trail length per run, m")
    p.add_argument("--trails", type=int, default=4, help="trails per filter in the comparison")
    p.add_argument(
        "--perception",
        choices=("model", "oracle", "oracle+faults"),
        default="model",
        help="model: the segmenter on rendered frames (default); oracle: rendered labels; "
        "oracle+faults: rendered labels with injected faults",
    )
    p.add_argument(
        "--model", type=Path, help="ONNX model for --perception model (default: bundled fp32)"
    )
    p.add_argument(
        "--fault-rate", type=float, default=0.25, help="fault rate of --perception oracle+faults"
    )
    p.add_argument(
        "--fault-duration",
        type=float,
        nargs=2,
        default=(0.0, 0.5),
        metavar=("MIN", "MAX"),
        help="length range of the false-trail and false-edge episodes, s (default 0 0.5)",
    )
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    """Record one run, run the small comparison, write a summary."""
    from trailnav.cli.sim import fault_duration
    from trailnav.errors import ConfigError
    from trailnav.experiments.grid import ExperimentConfig, markdown_table, run_grid, write_outputs
    from trailnav.experiments.video import record_run
    from trailnav.sim.world import ClosedLoopConfig

    if not args.speed > 0:
        raise ConfigError(f"--speed: expected a positive speed in m/s, got {args.speed}")
    if not args.length > 0:
        raise ConfigError(f"--length: expected a positive length in m, got {args.length}")
    if args.trails < 1:
        raise ConfigError(f"--trails: expected at least 1, got {args.trails}")
    lo, hi = fault_duration(args.fault_duration)
    t0 = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    base = ExperimentConfig(
        trails=args.trails,
        seed0=args.seed,
        speeds_m_s=(args.speed,),
        filters=("improved",),
        perceptions=(args.perception,),
        fault_rate=args.fault_rate,
        fault_duration_s=(lo, hi),
        model_path=str(args.model) if args.model else None,
        loop=replace(ClosedLoopConfig(), run_length_m=args.length),
    )
    if args.perception == "model":
        from trailnav.experiments.grid import model_segmenter

        model_segmenter(base.model_path)  # a missing or bad model fails before anything runs
    res = record_run(base, out / "demo.mp4")
    t_video = time.perf_counter() - t0
    grid = replace(base, filters=tuple(FILTERS))
    results = run_grid(grid)
    rows = write_outputs(grid, results, out / "comparison")
    summary = {
        "recorded_run": {
            "seed": args.seed,
            "speed_m_s": args.speed,
            "filter": "improved",
            "perception": args.perception,
            "model": str(args.model) if args.model else "bundled fp32",
            "fault_rate": args.fault_rate if args.perception == "oracle+faults" else 0.0,
            "fault_duration_s": [lo, hi],
            **res.row(),
        },
        "comparison": rows,
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "video_wall_time_s": round(t_video, 1),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    what = {
        "model": f"the {'model ' + str(args.model) if args.model else 'bundled model'}",
        "oracle": "ground-truth labels",
        "oracle+faults": f"ground-truth labels with faults at rate {args.fault_rate} "
        f"(episodes of {lo:g}-{hi:g} s)",
    }[args.perception]
    text = (
        "# trailnav demo\n\n"
        f"Recorded run (seed {args.seed}, {args.speed} m/s, improved filter, perception by "
        f"{what}): **{res.outcome}**, {res.distance_m:.1f} m, mean |lateral| "
        f"{res.mean_abs_lateral_m:.3f} m, max {res.max_abs_lateral_m:.3f} m, "
        f"{res.frames} frames ({res.frames / max(res.time_s, 1e-9):.1f} Hz perception).\n\n"
        "## Filter comparison\n\n" + markdown_table(rows)
    )
    (out / "summary.md").write_text(text)
    print(text)
    took = time.perf_counter() - t0
    print(f"wrote {out}/demo.mp4, summary.md, summary.json, comparison/ in {took:.0f} s")
    return 0
