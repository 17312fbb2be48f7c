"""``trailnav experiment paper|faults``: the paper's experiments as numbers; the fault map."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

from trailnav.config import FILTERS

__all__ = ["add_parser", "cmd_experiment"]

EPILOG = """\
examples:
  trailnav experiment paper --quick --out runs/paper_quick     # the small grid, minutes
  trailnav experiment paper --out runs/paper                   # the full grid, about 2 h
  trailnav experiment paper --out runs/paper --docs-copy r.md  # and a copy of the report
  trailnav experiment paper --out runs/paper                   # again: resumes, reruns nothing
  trailnav experiment faults --out runs/faults                 # rate x episode length map
  trailnav experiment faults --quick --out runs/faults_quick   # 2 x 2 cells, 4 trails
  trailnav experiment faults --rates 0.2 --durations 1:2 --speeds 0.4 0.6 1.0 --out runs/p

steps: data (generated garden / city / held-out sets) -> train (C, G, CG by one recipe, ONNX)
-> segmentation (IoU, qualitative grid, IoU vs trotting speed) -> navigation (CG model in closed
loop, learning only / paper / improved, 0.4-1.0 m/s, stress scenes) -> ablations (pixel vs
metric geometry, polynomial order, 2/4/8 Hz, 0/0.1/0.25 s latency) -> runtime. Each step's
result is kept under OUT/results/ and closed-loop runs under OUT/runs/, so an interrupted run
continues where it stopped. OUT/report.md holds the tables and figures.

faults: oracle+faults closed loops over fault rate x blob / false-edge episode length x filter
on the same trails; OUT/fault_map.md says, per cell, whether learning only is below 80 % and
whether each filter beats it by separated 95 % intervals (also fault_map.json, fault_map.png).
Runs are cached under OUT/runs/: an interrupted map resumes.
"""


def add_parser(sub: Any) -> None:
    """Register ``experiment``."""
    p = sub.add_parser(
        "experiment",
        help="the paper's experiments as numbers (paper); the fault map (faults)",
        description="paper: reproduce every experiment of the paper in the simulator (training "
        "C / G / CG, segmentation, navigation with and without trajectory compensation, "
        "ablations, runtime) and write DIR/report.md with its figures and tables. faults: map "
        "where each path filter beats learning only, over fault rate and episode length.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("which", choices=("paper", "faults"), help="the experiment")
    p.add_argument("--out", type=Path, required=True, help="output folder (resumable)")
    p.add_argument("--quick", action="store_true", help="the small grid (minutes, not hours)")
    p.add_argument("--workers", type=int, help="processes (default: all cores)")
    p.add_argument(
        "--docs-copy",
        type=Path,
        help="paper: also write report.md here, with its figures and results beside it",
    )
    g = p.add_argument_group("faults")
    g.add_argument("--config", type=Path, help="YAML filling ExperimentConfig (as trailnav sim)")
    g.add_argument("--trails", type=int, help="trails per cell (default 60)")
    g.add_argument("--seed", type=int, help="first trail seed (default 0)")
    g.add_argument("--speeds", type=float, nargs="+", help="speeds, m/s (default 0.6)")
    g.add_argument("--rates", type=float, nargs="+", help="fault rates (default 0.1 0.2 0.3 0.5)")
    g.add_argument(
        "--durations",
        nargs="+",
        metavar="MIN:MAX",
        help="blob / false-edge episode lengths, s (default 0:0.25 0.25:0.75 0.5:1 1:2)",
    )
    g.add_argument("--filters", nargs="+", choices=tuple(FILTERS), help="default: all three")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_experiment)


# The faults experiment's own flags, and the FaultMapGrid field each sets ("": set otherwise).
_FAULT_FLAGS = {
    "trails": "trails",
    "seed": "seed0",
    "speeds": "speeds_m_s",
    "rates": "rates",
    "filters": "filters",
    "durations": "",
    "config": "",
}


def _durations(values: list[str]) -> tuple[tuple[float, float], ...]:
    from trailnav.errors import ConfigError

    out = []
    for v in values:
        try:
            lo, hi = (float(x) for x in v.split(":"))
        except ValueError:
            raise ConfigError(f"--durations: expected MIN:MAX in seconds, got {v!r}") from None
        out.append((lo, hi))
    return tuple(out)


def cmd_faults(args: argparse.Namespace) -> int:
    """Run or resume the fault map; print its verdict."""
    import time

    from trailnav.config import load_yaml
    from trailnav.errors import ConfigError
    from trailnav.experiments.faults import QUICK_FAULT_MAP, FaultMapGrid, run_fault_map
    from trailnav.experiments.grid import ExperimentConfig

    if args.docs_copy is not None:
        raise ConfigError("experiment faults: --docs-copy only applies to 'paper'")
    grid = QUICK_FAULT_MAP if args.quick else FaultMapGrid()
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: expected at least 1, got {args.workers}")
    over: dict[str, Any] = {
        name: tuple(v) if isinstance(v, list) else v
        for flag, name in (*_FAULT_FLAGS.items(), ("workers", "workers"))
        if name and (v := getattr(args, flag)) is not None
    }
    if args.durations:
        over["durations_s"] = _durations(args.durations)
    grid = replace(grid, **over)
    base = load_yaml(ExperimentConfig, args.config) if args.config else ExperimentConfig()
    t0 = time.monotonic()
    run_fault_map(grid, args.out, base=base, progress=not args.quiet)
    text = (args.out / "fault_map.md").read_text()
    print(text[text.index("## Verdict") :].strip())
    took = time.monotonic() - t0
    print(f"wrote {args.out}/fault_map.md, fault_map.json, fault_map.png in {took:.0f} s")
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    """Run or resume the experiment; print where the report is."""
    import time

    from trailnav.errors import ConfigError
    from trailnav.experiments import FULL, QUICK, run_paper_experiment

    if args.which == "faults":
        return cmd_faults(args)
    extra = [f"--{k}" for k in _FAULT_FLAGS if getattr(args, k) is not None]
    if extra:
        raise ConfigError(f"experiment paper: {', '.join(extra)} only apply to 'faults'")

    grid = QUICK if args.quick else FULL
    if args.workers is not None:
        if args.workers < 1:
            raise ConfigError(f"--workers: expected at least 1, got {args.workers}")
        grid = replace(grid, workers=args.workers)
    t0 = time.monotonic()
    report = run_paper_experiment(grid, args.out, progress=not args.quiet, docs_copy=args.docs_copy)
    print(f"wrote {report} ({grid.name} grid) in {time.monotonic() - t0:.0f} s")
    return 0
