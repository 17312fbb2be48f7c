r"""How a grid with trail networks fared at each kind of junction.

Reads a ``trailnav sim --forks N --fork-kinds ...`` output folder (its ``config.yaml`` and
``runs.csv``), rebuilds each run's network as the closed loop drove it
(:func:`~trailnav.sim.world.run_network`, with the cell's navigation settings) and counts, per
junction kind, the junctions passed, and where a run failed, the junction it ended at (the
first one at most 3 m behind the robot or ahead of it) as ``wrong_branch`` or other (stuck, off
the trail)::

    PYTHONPATH=src python tools/junction_outcomes.py runs/junctions_left

A run that fails away from any junction counts at the next one ahead, or the last.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from trailnav.experiments.grid import cell_setup, load_experiment
from trailnav.sim.world import run_network

_NEAR_M = 3.0  # a failure this far past a junction is counted at that junction


def main() -> None:
    """Parse the arguments, rebuild the networks, print the counts."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="a trailnav sim --out folder (config.yaml, runs.csv)")
    args = ap.parse_args()
    cfg = load_experiment(args.out / "config.yaml")
    counts: dict[str, list[int]] = {}
    with (args.out / "runs.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        setup = cell_setup(cfg, r["perception"], r["filter"], float(r["speed_m_s"]))
        net = run_network(int(r["seed"]), setup.loop, setup.navigation, setup.trail, setup.scene)
        if not net.forks:
            continue
        end = None
        if r["outcome"] != "success":
            ahead = [j for j in net.forks if j.s_m >= float(r["distance_m"]) - _NEAR_M]
            end = ahead[0] if ahead else net.forks[-1]
        for j in net.forks:
            c = counts.setdefault(j.kind, [0, 0, 0])
            if end is None or j.s_m < end.s_m:
                c[0] += 1
            elif j is end:
                c[1 if r["outcome"] == "wrong_branch" else 2] += 1
    print(f"{args.out}: {len(rows)} runs")
    print("| junction | passed | wrong branch | stuck or off the trail |")
    print("| --- | --- | --- | --- |")
    for kind, (ok, wrong, other) in sorted(counts.items()):
        print(f"| {kind} | {ok} | {wrong} | {other} |")


if __name__ == "__main__":
    main()
