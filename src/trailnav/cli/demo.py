"""``trailnav demo``: the closed-loop garden demo (what ``make demo`` runs)."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import FieldFlag, FieldFlags
from trailnav.cli.sim import EXPERIMENT_CONFIG
from trailnav.config import FILTERS

__all__ = ["DEMO_FLAGS", "add_parser", "cmd_demo"]

EPILOG = """\
examples:
  trailnav demo                      # writes demo_out/demo.mp4, summary.md, summary.json
  trailnav demo --out /tmp/d --seed 4 --speed 0.8 --trails 4
  trailnav demo --perception oracle+faults --fault-rate 0.3   # ground truth with faults
  trailnav demo --perception oracle+faults --fault-rate 0.1 --fault-duration 1 2   # persistent ones
  trailnav demo --model runs/site/model_fp32.onnx             # your own model
"""


# The demo's settings (its defaults: a recorded run and a small comparison at 0.6 m/s).
DEMO_FLAGS = FieldFlags(
    EXPERIMENT_CONFIG,
    FieldFlag("--seed", "seed0", default=1, note="the recorded run's seed; "),
    FieldFlag("--speed", "speeds_m_s", one=True, default=0.6),
    FieldFlag("--length", "loop.run_length_m", default=40.0),
    FieldFlag("--trails", "trails", default=4),
    FieldFlag("--perception", "perceptions", one=True, default="model"),
    FieldFlag("--model", "model_path"),
    FieldFlag("--fault-rate", "fault_rate", default=0.25),
    FieldFlag(
        "--fault-duration", "fault_duration_s", nargs=2, default=(0.0, 0.5), metavar=("MIN", "MAX")
    ),
)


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
    DEMO_FLAGS.add_to(p)
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    """Record one run, run the small comparison, write a summary."""
    from trailnav.experiments.grid import ExperimentConfig, markdown_table, run_grid, write_outputs
    from trailnav.experiments.video import record_run

    base = DEMO_FLAGS.apply(ExperimentConfig(filters=("improved",)), args)
    lo, hi = base.fault_duration_s
    t0 = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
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
