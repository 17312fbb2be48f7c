r"""A robot learning its own trail from one walk, site by site, on the ``heldout`` look.

For each site N (``--site N``: one place, the same panorama and ground photographs in every
scene, all from the ``heldout`` split the bundled model never saw), the tool runs what a user
runs, as commands:

1. one walk recorded along trail seed ``500 + N`` with perfect perception::

       trailnav sim --perception oracle --look photo --assets heldout --site N --seed 500+N \
           --trails 1 --speeds 0.6 --length L --record DIR/siteN/walk.mcap

   (``--length L``, default 40 m; the issue allows a walk of up to 200 m);

2. ``trailnav adapt --bag DIR/siteN/walk.mcap --out DIR/siteN/adapt`` (plus ``--camvid`` where
   given);
3. 100 fresh frames of that site, on trails and from camera poses the walk never saw, two
   ways: ``fresh``, generate's randomised scenes (trail widths, light, shadows, objects) and
   cameras (0.25-1.5 m up, 0-25 deg down, 58-90 deg wide)::

       trailnav generate --domain garden --look photo --assets heldout --site N --n 100 \
           --seed 9000+N --out DIR/siteN/fresh

   and ``robot``, the site's own scenes as the closed loop meets them, seen through the robot's
   camera (the walk's: 0.30 m up, 20 deg down, 69 deg wide), ten frames a scene::

       trailnav generate --domain garden --look photo --assets heldout --site N --n 100 \
           --seed 9000+N --no-randomize --frames-per-scene 10 --out DIR/siteN/robot

4. ``trailnav eval`` of the bundled int8 model and the adapted int8 model on both sets and
   on the development photos (``tests/data/real_photos``: what the site's model still knows of
   other ground, and its false trail on ground without a path);
5. with ``--closed-loop T``: ``trailnav sim --perception model --model M --look photo --assets
   heldout --site N --trails T --seed 600 --speeds 0.6`` for both models.

With ``--exact-labels``, a third model is fine-tuned the same way on the walk's frames with the
simulator's exact labels instead of the walk's (``DIR/siteN/exact``, the truth rendered by
``tools/adapt_labels_quality.py``): what perfect labels of the same frames would give, the
ceiling of any labelling of one walk.

Printed: one row per site and the mean; written: ``DIR/sites.json``. Run from the repository
root with the project's environment (about 5 minutes a site on 2 cores, 4 more with
``--closed-loop 20``)::

    .venv/bin/python tools/adapt_sites.py --sites 0 1 2 3 4 --out runs/adapt_sites \
        --closed-loop 20 --camvid ../shared/data/camvid
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
BUNDLED = REPO / "src" / "trailnav" / "models" / "bundled_int8.onnx"
PHOTOS = REPO / "tests" / "data" / "real_photos"


def trailnav(*args: str | Path, log: Path) -> None:
    """Run one trailnav command, its output appended to ``log``; stop on failure."""
    cmd = [sys.executable, "-m", "trailnav", *map(str, args)]
    with log.open("a") as f:
        f.write("$ " + " ".join(cmd[2:]) + "\n")
        f.flush()
        rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT)
    if rc != 0:
        raise SystemExit(f"{' '.join(cmd[2:])} failed (exit {rc}); see {log}")


def evaluate(model: Path, data: Path, out: Path, log: Path) -> dict[str, Any]:
    """``trailnav eval --json``: traversable IoU (pooled and per image) and false trail."""
    if not out.exists():  # a folder's results are kept: a rerun adds sites, redoes nothing
        trailnav("eval", "--model", model, "--data", data, "--json", out, log=log)
    d = json.loads(out.read_text())
    ft = d.get("false_trail")
    return {
        "traversable_iou": d["iou"].get("traversable"),
        "per_image_traversable_iou": (d.get("mean_image_iou") or {}).get("traversable"),
        "false_trail": ft.get("pooled") if isinstance(ft, dict) else ft,
    }


def closed_loop(model: Path, site: int, trails: int, out: Path, log: Path) -> dict[str, Any]:
    """Success and failures of ``trails`` runs at the site, 0.6 m/s, the improved filter."""
    if not (out / "summary.json").exists():
        trailnav(
            "sim", "--perception", "model", "--model", model, "--look", "photo",
            "--assets", "heldout", "--site", site, "--trails", trails, "--seed", 600,
            "--speeds", 0.6, "--filters", "improved", "--workers", 2, "--quiet",
            "--out", out, "--json", out / "summary.json", log=log,
        )  # fmt: skip
    groups = json.loads((out / "summary.json").read_text())["groups"]
    g = groups[0]
    return {k: g.get(k) for k in ("trails", "successes", "success_rate", "outcomes")}


def exact_labels_model(site: int, d: Path, args: argparse.Namespace) -> Path:
    """The model fine-tuned on the walk's kept frames with the simulator's exact labels."""
    out = d / "exact"
    model = out / "model_int8.onnx"
    if model.exists():
        return model
    sys.path.insert(0, str(REPO / "tools"))
    from adapt_labels_quality import check_frame, truth

    from trailnav.adapt.finetune import FinetuneConfig, finetune_and_export
    from trailnav.adapt.walk import MAPPING_YAML, WalkConfig, frame_period_s, skip_reason
    from trailnav.data.io import write_label, write_rgb
    from trailnav.io.walk import read_walk

    ref = truth(500 + site, d, site, args.length)  # cached beside the walk
    bag = read_walk(d / "walk.mcap")
    cfg = WalkConfig()
    arc = bag.odometry.arc_length_m()
    for sub in ("images", "labels"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    (out / "mapping.yaml").write_text(MAPPING_YAML)
    n = 0
    for i, frame in enumerate(bag.images(frame_period_s(bag, cfg))):  # the frames adapt keeps
        t = frame.stamp_s
        if skip_reason(bag, arc, t, cfg) is not None:
            continue
        k = check_frame(d / "walk.mcap", i, frame, ref)
        write_rgb(out / "images" / f"{n:05d}.png", frame.image)
        write_label(out / "labels" / f"{n:05d}.png", ref["labels"][k].astype(np.uint8))
        n += 1
    ft = FinetuneConfig(camvid=args.camvid, sim_photo=d / "adapt" / "sim")
    finetune_and_export(out, ft, progress=False)
    return model


def adapt_seconds(summary: Path) -> float:
    """The seconds ``trailnav adapt`` took, from its ``adapt.json``.

    Labels, simulator frames, fine-tune and exports: a rerun that finds the model made
    reports them too.
    """
    d = json.loads(summary.read_text())
    ft = d.get("finetune") or {}
    parts = [d["seconds"]["total_s"], *(ft.get(k, 0.0) for k in ("sim_s", "train_s", "export_s"))]
    return round(float(sum(parts)), 1)


def run_site(site: int, root: Path, args: argparse.Namespace) -> dict[str, Any]:
    """Walk, adapt, generate, evaluate (and drive) at one site."""
    d = root / f"site{site}"
    d.mkdir(parents=True, exist_ok=True)
    log = d / "commands.log"
    t0 = time.perf_counter()
    walk = d / "walk.mcap"
    if not walk.exists():
        trailnav(
            "sim", "--perception", "oracle", "--look", "photo", "--assets", "heldout",
            "--site", site, "--seed", 500 + site, "--trails", 1, "--speeds", 0.6,
            "--length", args.length, "--quiet", "--out", d / "walk_run", "--record", walk,
            log=log,
        )  # fmt: skip
    adapted = d / "adapt" / "model_int8.onnx"
    t1 = time.perf_counter()
    if not adapted.exists():
        extra = ["--camvid", args.camvid] if args.camvid else []
        trailnav("adapt", "--bag", walk, "--out", d / "adapt", "--quiet", *extra, log=log)
    t2 = time.perf_counter()
    fresh = d / "fresh"
    if not fresh.exists():
        trailnav(
            "generate", "--domain", "garden", "--look", "photo", "--assets", "heldout",
            "--site", site, "--n", 100, "--seed", 9000 + site, "--out", fresh, "--quiet",
            log=log,
        )  # fmt: skip
    robot = d / "robot"
    if not robot.exists():
        trailnav(
            "generate", "--domain", "garden", "--look", "photo", "--assets", "heldout",
            "--site", site, "--n", 100, "--seed", 9000 + site, "--no-randomize",
            "--frames-per-scene", 10, "--out", robot, "--quiet", log=log,
        )  # fmt: skip
    row: dict[str, Any] = {"site": site, "adapt_s": adapt_seconds(d / "adapt" / "adapt.json")}
    if t2 - t1 > 1.0:
        row["adapt_wall_s"] = round(t2 - t1, 1)
    models = [("bundled", BUNDLED), ("adapted", adapted)]
    if args.exact_labels:
        models.append(("exact", exact_labels_model(site, d, args)))
    for name, model in models:
        row[name] = {
            "fresh": evaluate(model, fresh, d / f"eval_fresh_{name}.json", log),
            "robot": evaluate(model, robot, d / f"eval_robot_{name}.json", log),
            "dev_photos": evaluate(model, PHOTOS, d / f"eval_dev_{name}.json", log),
        }
        if args.closed_loop:
            row[name]["closed_loop"] = closed_loop(
                model, site, args.closed_loop, d / f"loop_{name}", log
            )
    row["seconds"] = round(time.perf_counter() - t0, 1)
    return row


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def main() -> None:
    """Run the sites, print the table, write ``OUT/sites.json``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sites", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--out", type=Path, default=Path("runs/adapt_sites"))
    p.add_argument("--length", type=float, default=40.0, help="the walk's length, m")
    p.add_argument("--closed-loop", type=int, default=0, metavar="T", help="trails a model")
    p.add_argument("--camvid", type=Path, help="CamVid root mixed into the fine-tune")
    p.add_argument("--exact-labels", action="store_true", help="also fine-tune on the exact labels")
    args = p.parse_args()
    rows = [run_site(s, args.out, args) for s in args.sites]
    (args.out / "sites.json").write_text(json.dumps(rows, indent=1))
    print(
        "| site | robot-camera IoU bundled / adapted | gain | fresh IoU bundled / adapted | gain "
        "| dev pooled bundled / adapted | dev false trail bundled / adapted "
        "| closed loop bundled / adapted | adapt s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        b, a = r["bundled"], r["adapted"]
        gain = a["fresh"]["traversable_iou"] - b["fresh"]["traversable_iou"]
        gain_r = a["robot"]["traversable_iou"] - b["robot"]["traversable_iou"]
        loop = "-"
        if "closed_loop" in b:
            loop = (
                f"{b['closed_loop']['success_rate']:.0%} / {a['closed_loop']['success_rate']:.0%}"
            )
        print(
            f"| {r['site']} | {_f(b['robot']['traversable_iou'])} / "
            f"{_f(a['robot']['traversable_iou'])} | {gain_r:+.3f} "
            f"| {_f(b['fresh']['traversable_iou'])} / "
            f"{_f(a['fresh']['traversable_iou'])} | {gain:+.3f} | "
            f"{_f(b['dev_photos']['traversable_iou'])} / {_f(a['dev_photos']['traversable_iou'])} "
            f"| {_f(b['dev_photos']['false_trail'])} / {_f(a['dev_photos']['false_trail'])} "
            f"| {loop} | {r['adapt_s']:.0f} |"
        )
    for r in rows:
        if "exact" in r:
            e = r["exact"]
            loop = e["closed_loop"]["success_rate"] if "closed_loop" in e else None
            print(
                f"site {r['site']}, exact labels: robot-camera {_f(e['robot']['traversable_iou'])}"
                f", fresh {_f(e['fresh']['traversable_iou'])}"
                + ("" if loop is None else f", closed loop {loop:.0%}")
            )
    n = len(rows)
    for key in ("robot", "fresh"):
        mb = sum(r["bundled"][key]["traversable_iou"] for r in rows) / n
        ma = sum(r["adapted"][key]["traversable_iou"] for r in rows) / n
        print(f"mean {key} IoU over {n} sites: bundled {mb:.3f}, adapted {ma:.3f} ({ma - mb:+.3f})")


if __name__ == "__main__":
    main()
