"""``trailnav bench``: benchmarks, each with its baseline measured in the same process."""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "cmd_bench"]

EPILOG = """\
examples:
  trailnav bench sim --json sim.json
  trailnav bench planner --json planner.json
  trailnav bench segment --json segment.json               # all models, 320x240 and 640x480
  trailnav bench segment --models erfnet_pegasus_fast --sizes 320x240 --frames 50
"""


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w <= 0 or h <= 0 or w % 8 or h % 8:
        raise argparse.ArgumentTypeError(f"{text}: expected positive multiples of 8")
    return w, h


def add_parser(sub: Any) -> None:
    """Register ``bench``."""
    p = sub.add_parser(
        "bench",
        help="benchmarks (renderer, planner, segmenters); ratios against a same-process baseline",
        description="Measure a component; print a table and, with --json, write "
        '{"results": [{"name", "value", "unit"}], "machine": ...}.',
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("target", choices=("sim", "planner", "segment"), help="what to measure")
    p.add_argument("--frames", type=int, default=0, help="frames per measurement (0: default)")
    p.add_argument(
        "--models", nargs="+", help="segment: registry names (default: all; erfnet always)"
    )
    p.add_argument(
        "--sizes", type=_size, nargs="+", help="segment: WxH sizes (default 320x240 640x480)"
    )
    p.add_argument("--threads", type=int, help="segment: intra-op threads (default: all cores)")
    p.add_argument("--json", type=Path, help="write the results as JSON here")
    p.set_defaults(func=cmd_bench)


def machine() -> dict[str, Any]:
    """A description of the machine the numbers come from."""
    import os

    return {
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def cmd_bench(args: argparse.Namespace) -> int:
    """Run one benchmark and report it."""
    if args.target == "sim":
        from trailnav.sim.bench import bench_sim

        results = bench_sim(frames=args.frames) if args.frames else bench_sim()
    elif args.target == "segment":
        from trailnav.segmentation.bench import DEFAULT_MODELS, DEFAULT_SIZES, bench_segment

        results = bench_segment(
            models=args.models or DEFAULT_MODELS,
            sizes=args.sizes or DEFAULT_SIZES,
            frames=args.frames or 20,
            threads=args.threads,
        )
    else:
        from trailnav.navigation.bench import bench_planner

        results = bench_planner(n=args.frames) if args.frames else bench_planner()
    width = max(len(r["name"]) for r in results)
    for r in results:
        print(f"{r['name']:<{width}}  {r['value']:>12.4g} {r['unit']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"results": results, "machine": machine()}, indent=2))
    return 0
