"""``trailnav demo``: the closed-loop garden demo (what ``make demo`` runs)."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "cmd_demo"]

EPILOG = """\
examples:
  trailnav demo                      # writes demo_out/demo.mp4, summary.md, summary.json
  trailnav demo --out /tmp/d --seed 4 --speed 0.8 --trails 4
"""


def add_parser(sub: Any) -> None:
    """Register ``demo``."""
    p = sub.add_parser(
        "demo",
        help="closed-loop garden demo: a recorded run plus a small filter comparison",
        description="Follow a procedural garden trail in closed loop with the improved filter "
        "at 0.6 m/s and record demo.mp4 (camera view, class-map overlay, midpoints, fitted "
        "path, heading arrow, top-down inset); then compare learning-only, the paper's "
        "compensation and the improved filter on a few trails with injected perception "
        "faults. Perception is the rendered ground truth with injected faults until the "
        "bundled segmentation model ships.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder")
    p.add_argument("--seed", type=int, default=1, help="trail seed of the recorded run")
    p.add_argument("--speed", type=float, default=0.6, help="forward speed, m/s")
    p.add_argument("--trails", type=int, default=6, help="trails per filter in the comparison")
    p.add_argument("--fault-rate", type=float, default=0.25, help="injected fault rate")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    """Record one run, run the small comparison, write a summary."""
    from trailnav.errors import ConfigError
    from trailnav.sim.experiment import ExperimentConfig, markdown_table, run_grid, write_outputs
    from trailnav.sim.video import record_run

    if not args.speed > 0:
        raise ConfigError(f"--speed: expected a positive speed in m/s, got {args.speed}")
    t0 = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    base = ExperimentConfig(
        trails=args.trails,
        seed0=args.seed,
        speeds_m_s=(args.speed,),
        filters=("improved",),
        perceptions=("oracle+faults",),
        fault_rate=args.fault_rate,
    )
    res = record_run(base, out / "demo.mp4")
    t_video = time.perf_counter() - t0
    grid = replace(base, filters=("none", "paper", "improved"))
    results = run_grid(grid)
    rows = write_outputs(grid, results, out / "comparison")
    summary = {
        "recorded_run": {
            "seed": args.seed,
            "speed_m_s": args.speed,
            "filter": "improved",
            "perception": "oracle+faults",
            "fault_rate": args.fault_rate,
            **res.row(),
        },
        "comparison": rows,
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "video_wall_time_s": round(t_video, 1),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    text = (
        "# trailnav demo\n\n"
        f"Recorded run (seed {args.seed}, {args.speed} m/s, improved filter, oracle+faults at "
        f"rate {args.fault_rate}): **{res.outcome}**, {res.distance_m:.1f} m, mean |lateral| "
        f"{res.mean_abs_lateral_m:.3f} m, max {res.max_abs_lateral_m:.3f} m, "
        f"{res.frames} frames ({res.frames / max(res.time_s, 1e-9):.1f} Hz perception).\n\n"
        "## Filter comparison\n\n" + markdown_table(rows)
    )
    (out / "summary.md").write_text(text)
    print(text)
    took = time.perf_counter() - t0
    print(f"wrote {out}/demo.mp4, summary.md, summary.json, comparison/ in {took:.0f} s")
    return 0
