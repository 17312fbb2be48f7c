r"""What the planner said on simulated closed-loop trails: statuses, reasons and walking speed.

Runs ``trailnav sim``'s closed loop (the shipped navigation defaults) on a few trail seeds and
prints, over all their perception frames, how often each command status and each reason came,
the mean forward speed as a fraction of the commanded one (distance over time of each run),
and the last commands of every run that failed. It answers "why is the robot slow here" and
"why did this run get stuck" without a video::

    PYTHONPATH=src python tools/closed_loop_reasons.py --perception oracle --seeds 0 1 2
    PYTHONPATH=src python tools/closed_loop_reasons.py --perception model --look photo --seeds 604
    (and `--assets heldout`, `--site N`, `--model FILE.onnx` for the split, site and model the
    grid used)

Reasons are cut at their first number, so "low confidence 0.25" and "low confidence 0.27"
count together.
"""

from __future__ import annotations

import argparse
import collections
import re
from dataclasses import replace

from trailnav.experiments.grid import ExperimentConfig, cell_setup, model_segmenter
from trailnav.sim.world import FrameRecord, run_closed_loop


def main() -> None:
    """Parse the arguments, run the seeds, print the counts."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--perception", choices=("oracle", "model"), default="oracle")
    p.add_argument("--model", help="ONNX model of the model perception (default: bundled int8)")
    p.add_argument("--look", choices=("procedural", "photo"), default="procedural")
    p.add_argument("--assets", choices=("all", "train", "heldout"), default="all")
    p.add_argument("--site", type=int, help="photo look: one place (trailnav sim --site)")
    p.add_argument("--speed", type=float, default=0.6, help="commanded speed, m/s")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = p.parse_args()

    cfg = ExperimentConfig(model_path=args.model)
    scene = replace(cfg.scene, look=args.look, assets=args.assets, site=args.site)
    cfg = replace(cfg, scene=scene)
    setup = cell_setup(cfg, args.perception, "improved", args.speed)
    segmenter = model_segmenter(cfg.model_path) if args.perception == "model" else None
    statuses: collections.Counter[str] = collections.Counter()
    reasons: collections.Counter[str] = collections.Counter()
    distance = duration = 0.0
    last: list[tuple[float, str, float, str]] = []  # the current run's last commands

    def record(fr: FrameRecord) -> None:
        if fr.output is None:
            return
        c = fr.output.command
        statuses[c.status.name] += 1
        reasons[re.split(r"[\d(]", c.reason, maxsplit=1)[0].strip() or "-"] += 1
        last.append((fr.t_s, c.status.name, c.vx, c.reason))
        del last[:-6]

    for seed in args.seeds:
        last.clear()

        res = run_closed_loop(
            seed,
            setup.loop,
            setup.navigation,
            scene_cfg=cfg.scene,
            robot_cfg=cfg.robot,
            segmenter=segmenter,
            record=record,
        )
        distance, duration = distance + res.distance_m, duration + res.time_s
        print(f"seed {seed}: {res.outcome}, {res.distance_m:.1f} m in {res.time_s:.1f} s")
        if not res.success:
            for t, status, vx, why in last:
                print(f"    t {t:6.2f} s  {status:9s} vx {vx:.2f}  {why[:100]}")
    frames = sum(statuses.values())
    share = distance / max(duration, 1e-9) / args.speed
    print(f"mean forward speed {share:.1%} of {args.speed} m/s")
    print("statuses: " + ", ".join(f"{k} {v / frames:.0%}" for k, v in statuses.most_common()))
    for why, n in reasons.most_common(6):
        print(f"  {n / frames:4.0%}  {why}")


if __name__ == "__main__":
    main()
