"""``trailnav sim``: closed-loop experiments in the procedural garden."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from trailnav.config import FILTERS
from trailnav.errors import ConfigError

__all__ = ["add_parser", "cmd_sim", "fault_duration"]

EPILOG = """\
examples:
  trailnav sim --trails 20 --out runs/sim
  trailnav sim --trails 200 --perception oracle oracle+faults --fault-rate 0.2 --json summary.json
  trailnav sim --perception oracle+faults --fault-rate 0.15 --fault-duration 1 2 --trails 100
  trailnav sim --speeds 0.6 --filters paper improved --trails 50 --out runs/filters
  trailnav sim --video run.mp4 --seed 3 --speeds 0.6 --filters improved --perception oracle+faults
  trailnav sim --look photo --assets heldout --trails 20 --out runs/heldout   # real photographs
  # one walk recorded as a robot records it (ROS 2 MCAP: camera, CameraInfo, odometry, TF)
  trailnav sim --perception oracle --look photo --assets heldout --seed 7 --trails 1 \\
      --speeds 0.6 --record walk.mcap
  trailnav sim --perception model --speeds 0.6 1.0 --trails 200 --out runs/model   # bundled model
  trailnav sim --perception model --model runs/site/model_fp32.onnx --trails 20
  trailnav sim --config experiment.yaml --out runs/custom
"""

PERCEPTIONS = ("oracle", "oracle+faults", "model")


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def fault_duration(values: Any) -> tuple[float, float]:
    """``--fault-duration MIN MAX`` checked: 0 <= MIN <= MAX seconds."""
    lo, hi = (float(v) for v in values)
    if not 0.0 <= lo <= hi:
        raise ConfigError(f"--fault-duration: expected 0 <= MIN <= MAX, got {lo:g} {hi:g}")
    return lo, hi


def add_parser(sub: Any) -> None:
    """Register ``sim``."""
    p = sub.add_parser(
        "sim",
        help="closed-loop runs in the procedural garden (success rates, plots, videos)",
        description="Run seeded trails x speeds x filters x perception modes in closed loop; "
        "write runs.csv, summary.md (success with 95 %% intervals), summary.json, plots and "
        "the resolved config into --out.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", type=Path, help="YAML file filling ExperimentConfig")
    p.add_argument("--trails", type=int, help="seeded trails per cell (default 20)")
    p.add_argument("--seed", type=int, help="first trail seed (default 0)")
    p.add_argument("--speeds", type=_positive_float, nargs="+", help="forward speeds, m/s")
    p.add_argument("--filters", nargs="+", choices=FILTERS, help="path filters to compare")
    p.add_argument(
        "--perception",
        nargs="+",
        choices=PERCEPTIONS,
        help="perception modes: oracle (rendered labels), oracle+faults, model (a segmenter on "
        "the rendered RGB frames)",
    )
    p.add_argument(
        "--model",
        type=Path,
        help="ONNX model of the model perception mode (default: the bundled fp32 model)",
    )
    p.add_argument("--fault-rate", type=float, help="rate of each fault in oracle+faults")
    p.add_argument(
        "--fault-duration",
        type=float,
        nargs=2,
        metavar=("MIN", "MAX"),
        help="length range of the false-trail and false-edge episodes, s (default 0 0.5)",
    )
    p.add_argument(
        "--look",
        choices=("procedural", "photo"),
        help="garden look: procedural textures, or real ground photographs and panorama skies "
        "(default procedural)",
    )
    p.add_argument(
        "--assets",
        choices=("all", "train", "heldout"),
        help="photo look: the split of the shipped panoramas and ground photographs, fixed by "
        "name (default all; see docs/simulator.md)",
    )
    p.add_argument(
        "--site",
        type=int,
        metavar="N",
        help="photo look: every trail is at one place, site N (the same panorama and ground "
        "photographs; the same N as trailnav generate --site; default: each trail its own)",
    )
    p.add_argument("--length", type=_positive_float, help="trail length per run, m (default 40)")
    p.add_argument("--hz", type=_positive_float, help="perception rate (default 4)")
    p.add_argument("--latency", type=float, help="perception-to-command latency, s (default 0.1)")
    p.add_argument("--geometry", choices=("metric", "pixel"), help="geometry space")
    p.add_argument("--workers", type=int, help="processes (default: all cores)")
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
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sim)


def experiment_from_args(args: argparse.Namespace) -> Any:
    """ExperimentConfig from --config and the flags (flags win)."""
    from trailnav.config import load_yaml
    from trailnav.experiments.grid import ExperimentConfig

    cfg = load_yaml(ExperimentConfig, args.config) if args.config else ExperimentConfig()
    top: dict[str, Any] = {}
    if args.trails is not None:
        if args.trails < 1:
            raise ConfigError(f"--trails: expected at least 1, got {args.trails}")
        top["trails"] = args.trails
    if args.seed is not None:
        top["seed0"] = args.seed
    if args.speeds:
        top["speeds_m_s"] = tuple(args.speeds)
    if args.filters:
        top["filters"] = tuple(args.filters)
    if args.perception:
        top["perceptions"] = tuple(args.perception)
    if args.fault_rate is not None:
        if not 0.0 <= args.fault_rate <= 1.0:
            raise ConfigError(f"--fault-rate: expected 0..1, got {args.fault_rate}")
        top["fault_rate"] = args.fault_rate
    if args.fault_duration is not None:
        top["fault_duration_s"] = fault_duration(args.fault_duration)
    if args.workers is not None:
        top["workers"] = args.workers
    if args.model is not None:
        top["model_path"] = str(args.model)
    loop = cfg.loop
    if args.length is not None:
        loop = replace(loop, run_length_m=args.length)
    if args.hz is not None:
        loop = replace(loop, perception_hz=args.hz)
    if args.latency is not None:
        if args.latency < 0:
            raise ConfigError(f"--latency: expected >= 0, got {args.latency}")
        loop = replace(loop, latency_s=args.latency)
    scene = cfg.scene
    if args.look is not None:
        scene = replace(scene, look=args.look)
    if args.assets is not None:
        scene = replace(scene, assets=args.assets)
    if args.site is not None:
        scene = replace(scene, site=args.site)
    nav = cfg.navigation
    if args.geometry:
        nav = replace(nav, filter=replace(nav.filter, geometry_space=args.geometry))
    return replace(cfg, loop=loop, scene=scene, navigation=nav, **top)


def cmd_sim(args: argparse.Namespace) -> int:
    """Run the grid (or record one run with --video or --record) and print a summary."""
    from trailnav.experiments.grid import markdown_table, run_grid, write_outputs

    cfg = experiment_from_args(args)
    if args.video and args.record:
        raise ConfigError("--video and --record each record one run: give one of them")
    if args.record:
        from trailnav.experiments.walkbag import record_walk

        res = record_walk(cfg, args.record)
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
    print(f"wrote {args.out}/runs.csv, summary.md, summary.json, success_vs_speed.png, config.yaml")
    return 0
