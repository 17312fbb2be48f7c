"""``trailnav sim``: closed-loop experiments in the procedural garden."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import FieldFlag, FieldFlags
from trailnav.errors import ConfigError

__all__ = ["EXPERIMENT_CONFIG", "SIM_FLAGS", "add_parser", "cmd_sim", "experiment_from_args"]

EPILOG = """\
examples:
  trailnav sim --trails 20 --out runs/sim
  trailnav sim --trails 200 --perception oracle oracle+faults --fault-rate 0.2 --json summary.json
  trailnav sim --perception oracle+faults --fault-rate 0.15 --fault-duration 1 2 --trails 100
  trailnav sim --speeds 0.6 --filters paper improved --trails 50 --out runs/filters
  trailnav sim --video run.mp4 --seed 3 --speeds 0.6 --filters improved --perception oracle+faults
  trailnav sim --look photo --assets heldout --trails 20 --out runs/heldout   # real photographs
  # trails that fork: the route takes the left branch at every fork, the right one a dead end
  trailnav sim --forks 2 --branch left --trails 20 --out runs/forks
  trailnav sim --forks 3 --branch route:left,straight,right --trails 20 --out runs/route
  # T-junctions, crossings and dead-end spurs as well as Y-forks, each junction's kind drawn
  trailnav sim --forks 2 --fork-kinds y t cross spur --branch left --trails 20 --out runs/junctions
  # one walk recorded as a robot records it (ROS 2 MCAP: camera, CameraInfo, odometry, TF),
  # driven weaving across the trail as a user drives the walk trailnav adapt learns from
  trailnav sim --perception oracle --look photo --assets heldout --seed 7 --trails 1 \\
      --speeds 0.6 --record walk.mcap
  trailnav sim --perception model --speeds 0.6 1.0 --trails 200 --out runs/model   # bundled model
  trailnav sim --perception model --model runs/site/model_fp32.onnx --trails 20
  trailnav sim --config experiment.yaml --out runs/custom
"""


# ExperimentConfig's module imports the simulator: imported when a flag needs it.
EXPERIMENT_CONFIG = "trailnav.experiments.grid:ExperimentConfig"
# The grid settings a flag sets, each with its field's help, unit and range.
SIM_FLAGS = FieldFlags(
    EXPERIMENT_CONFIG,
    FieldFlag("--trails", "trails"),
    FieldFlag("--seed", "seed0"),
    FieldFlag("--speeds", "speeds_m_s", nargs="+"),
    FieldFlag("--filters", "filters", nargs="+"),
    FieldFlag("--perception", "perceptions", nargs="+"),
    FieldFlag("--model", "model_path"),
    FieldFlag("--fault-rate", "fault_rate"),
    FieldFlag("--fault-duration", "fault_duration_s", nargs=2, metavar=("MIN", "MAX")),
    FieldFlag("--look", "scene.look"),
    FieldFlag("--assets", "scene.assets"),
    FieldFlag("--site", "scene.site", metavar="N"),
    FieldFlag("--forks", "scene.forks", metavar="N"),
    FieldFlag("--fork-kinds", "scene.fork_kinds", nargs="+", metavar="KIND"),
    FieldFlag(
        "--branch",
        "navigation.fork.branch",
        metavar="SPEC",
        note="the simulator: not heading:DEG; ",
    ),
    FieldFlag("--length", "loop.run_length_m"),
    FieldFlag("--hz", "loop.perception_hz"),
    FieldFlag("--latency", "loop.latency_s"),
    FieldFlag("--workers", "workers"),
)


def add_parser(sub: Any) -> None:
    """Register ``sim``."""
    p = sub.add_parser(
        "sim",
        help="closed-loop runs in the procedural garden (success rates, plots, videos)",
        description="Run seeded trails x speeds x filters x perception modes in closed loop; "
        "write runs.csv, summary.md (success with 95 % intervals), summary.json, plots and "
        "the configuration that ran (config.yaml, configs/) into --out.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--config", type=Path, help="YAML file filling ExperimentConfig (a grid's config.yaml)"
    )
    SIM_FLAGS.add_to(p)
    p.add_argument(
        "--geometry",
        choices=("metric", "pixel"),
        help="geometry space of the paper's filters: metric (the robot's) or the paper's pixel "
        "space (sets pixel_geometry)",
    )
    p.add_argument("--out", type=Path, default=Path("runs/sim"), help="output folder")
    p.add_argument("--json", type=Path, help="also write the summary JSON here")
    p.add_argument(
        "--video", type=Path, help="record ONE run (first seed/speed/filter/perception) to this mp4"
    )
    p.add_argument(
        "--record",
        type=Path,
        help="record ONE run (first seed/speed/filter/perception) as a ROS 2 bag: walk.mcap "
        "(MCAP) or walk.db3 (sqlite3), with /camera/image_raw, /camera/camera_info, /odom "
        "and /tf_static",
    )
    p.add_argument(
        "--weave",
        type=float,
        metavar="FRACTION",
        help="a --record walk is driven as a person drives one for trailnav adapt, weaving "
        "FRACTION of the trail's half width either side of its centreline, one swing each 6 m "
        "(0-0.9, default 0.5); 0: the robot follows the trail itself (--perception, --filters)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sim)


def experiment_from_args(args: argparse.Namespace) -> Any:
    """ExperimentConfig from --config and the flags (flags win), checked by its fields."""
    from trailnav.config import PixelGeometryConfig
    from trailnav.experiments.grid import ExperimentConfig, load_experiment
    from trailnav.sim.forks import check_sim_intent

    cfg = load_experiment(args.config) if args.config else ExperimentConfig()
    cfg = SIM_FLAGS.apply(cfg, args)
    check_sim_intent(cfg.navigation.fork.intent, "--branch (navigation.fork.branch)")
    if args.geometry == "pixel":
        cfg = replace(cfg, pixel_geometry=cfg.pixel_geometry or PixelGeometryConfig())
    elif args.geometry == "metric":
        cfg = replace(cfg, pixel_geometry=None)
    return cfg


def cmd_sim(args: argparse.Namespace) -> int:
    """Run the grid (or record one run with --video or --record) and print a summary."""
    from trailnav.experiments.grid import markdown_table, run_grid, write_outputs

    cfg = experiment_from_args(args)
    if args.video and args.record:
        raise ConfigError("--video and --record each record one run: give one of them")
    if args.weave is not None and not args.record:
        raise ConfigError("--weave: how a recorded walk is driven; give it with --record")
    if args.record:
        from dataclasses import replace

        from trailnav.experiments.walkbag import WEAVE, record_walk

        try:
            weave = WEAVE if args.weave is None else replace(WEAVE, amplitude=args.weave)
        except ConfigError as exc:
            raise ConfigError(exc.reason, path="--weave") from None
        res = record_walk(cfg, args.record, weave if weave.amplitude > 0 else None)
        size_mb = args.record.stat().st_size / 1e6
        print(
            f"wrote {args.record} ({size_mb:.1f} MB, {res.frames} frames, {res.time_s:.1f} s): "
            f"{res.outcome}, {res.distance_m:.1f} m, mean |lateral| {res.mean_abs_lateral_m:.3f} m"
        )
        return 0
    if args.video:
        from trailnav.experiments.video import record_run

        res = record_run(cfg, args.video)
        print(
            f"wrote {args.video}: {res.outcome}, {res.distance_m:.1f} m, "
            f"mean |lateral| {res.mean_abs_lateral_m:.3f} m"
        )
        return 0
    results = run_grid(cfg, progress=not args.quiet)
    rows = write_outputs(cfg, results, args.out)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"groups": rows}, indent=2))
    print(markdown_table(rows))
    print(
        f"wrote {args.out}/runs.csv, summary.md, summary.json, success_vs_speed.png, "
        "config.yaml, configs/"
    )
    return 0
