r"""How right ``trailnav adapt``'s labels are on simulated walks, against the simulator's truth.

For each seed, the walk ``DATA/walk<seed>.mcap`` (recorded with ``trailnav sim --perception
oracle --look photo --assets heldout --seed <seed> --trails 1 --speeds 0.6 --record ...``; the
tool records it the same way when it is missing) is labelled as ``trailnav adapt --labels-only``
labels it (default settings, the bundled int8 model and its features; ``--feature-ratio 0``:
growth by colour alone). The same closed-loop run is simulated
again (it is deterministic; the tool checks that its frames are the bag's) for the exact labels
of every frame and, for each ground pixel, its distance outside the trail's ragged edge; both
are cached in ``DATA/walk<seed>.truth.npz``.

Printed per walk (shares among the labelled pixels, everything else is ignore):

- ``trav``, ``untrav``, ``sky``: the share of labelled pixels of each class;
- ``trav P`` / ``trav R``: traversable precision (labelled traversable that is trail) and recall
  (trail pixels labelled traversable);
- ``untrav P``: untraversable precision (labelled untraversable that is untraversable: not trail
  and not sky);
- ``near P``: the same for untraversable labels on the ground within 1 m of the trail's edge
  (the trail itself included), where labels are hardest;
- ``near R``: the share of untraversable ground 0-1 m outside the trail's edge labelled
  untraversable.

Run from the repository root (a few minutes a walk on 2 cores)::

    PYTHONPATH=src python tools/adapt_labels_quality.py --data /work/wt-adapt-data \\
        --seeds 500 501 502
"""

from __future__ import annotations

import argparse
import math
import tempfile
import zlib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from trailnav.adapt.features import labelling_model
from trailnav.adapt.labels import LabelConfig
from trailnav.adapt.walk import WalkConfig, label_walk, walk_camera
from trailnav.config import CameraConfig
from trailnav.experiments.grid import ExperimentConfig, cell_setup
from trailnav.experiments.walkbag import MIN_RECORD_SIZE_PX, WEAVE, record_walk
from trailnav.io.walk import read_walk
from trailnav.sim.world import FrameRecord, run_closed_loop

NEAR_M = 1.0


def experiment(seed: int, site: int | None = None, length_m: float = 0.0) -> ExperimentConfig:
    """The walk ``trailnav sim --perception oracle --look photo --assets heldout`` records.

    ``length_m``: its ``--length`` (0: sim's default).
    """
    cfg = ExperimentConfig(trails=1, seed0=seed, speeds_m_s=(0.6,), perceptions=("oracle",))
    scene = replace(cfg.scene, look="photo", assets="heldout", site=site)
    cfg = replace(cfg, scene=scene, workers=1)
    if length_m > 0:
        cfg = replace(cfg, loop=replace(cfg.loop, run_length_m=length_m))
    return cfg


def _outside_m(fr: FrameRecord) -> np.ndarray:
    """(H, W) each ground pixel's distance outside the trail's edge (< 0 inside, inf: no ground)."""
    cam = fr.rendered.camera
    h, w = fr.rendered.labels.shape
    v, u = np.mgrid[0:h, 0:w]
    pts, valid = cam.pixel_to_ground(u.ravel(), v.ravel())
    out = np.full(h * w, np.inf)
    x, y, yaw = fr.rendered.pose_xy_yaw
    c, s = math.cos(yaw), math.sin(yaw)
    p = pts[valid]
    wx, wy = x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]
    pr = fr.trail.project(wx, wy)
    out[valid] = np.maximum(
        pr.lateral_m - pr.half_width_left_m, -pr.half_width_right_m - pr.lateral_m
    )
    return out.reshape(h, w)


def truth(
    seed: int, data: Path, site: int | None = None, length_m: float = 0.0
) -> dict[str, np.ndarray]:
    """The exact labels and edge distances of every frame of the walk (cached)."""
    cache = data / f"walk{seed}.truth.npz"
    if cache.exists():
        with np.load(cache) as z:
            return dict(z)
    cfg = experiment(seed, site, length_m)
    setup = cell_setup(cfg, "oracle", cfg.filters[0], cfg.speeds_m_s[0])
    loop = replace(
        setup.loop, render_width_px=MIN_RECORD_SIZE_PX[0], render_height_px=MIN_RECORD_SIZE_PX[1]
    )
    stamps, labels, outside, crc = [], [], [], []

    def keep(fr: FrameRecord) -> None:
        assert fr.rendered.image is not None
        stamps.append(fr.t_s)
        labels.append(fr.rendered.labels)
        outside.append(np.minimum(_outside_m(fr), 1e4).astype(np.float16))
        crc.append(zlib.crc32(np.ascontiguousarray(fr.rendered.image).tobytes()))

    run_closed_loop(
        cfg.seed0,
        loop,
        setup.navigation,
        scene_cfg=cfg.scene,
        robot_cfg=cfg.robot,
        faults=setup.faults,
        record=keep,
        operator=WEAVE,  # driven as record_walk drives it
    )
    out = {
        "stamps_s": np.array(stamps),
        "labels": np.stack(labels),
        "outside_m": np.stack(outside),
        "crc": np.array(crc, np.int64),
    }
    np.savez_compressed(cache, allow_pickle=False, **out)
    return out


def check_frame(bag_path: Path, i: int, frame: Any, ref: dict[str, np.ndarray]) -> int:
    """The index in :func:`truth` of the bag's frame ``i``; stop unless it is the same image."""
    k = int(np.argmin(np.abs(ref["stamps_s"] - frame.stamp_s)))
    if zlib.crc32(np.ascontiguousarray(frame.image).tobytes()) != ref["crc"][k]:
        raise SystemExit(f"{bag_path}: frame {i} is not the simulated one; delete the cache")
    return k


def measure(seed: int, data: Path, rate_hz: float, feature_ratio: float = 1.0) -> dict[str, float]:
    """Label the walk and score it against :func:`truth`."""
    bag_path = data / f"walk{seed}.mcap"
    if not bag_path.exists():
        record_walk(experiment(seed), bag_path)
    ref = truth(seed, data)
    bag = read_walk(bag_path)
    stamps = ref["stamps_s"]
    for i, frame in enumerate(bag.images()):
        if i >= 3:
            break
        check_frame(bag_path, i, frame, ref)
    camera, _ = walk_camera(bag, CameraConfig(), 0.0)
    c = np.zeros(12)
    # trav, untrav, sky, labelled, trav&trail, trail, untrav ok, near untrav, near ok,
    # band truth untrav, band labelled untrav

    def keep(_i: int, stamp_s: float, lab: np.ndarray) -> None:
        k = int(np.argmin(np.abs(stamps - stamp_s)))
        exact, outside = ref["labels"][k], ref["outside_m"][k].astype(np.float64)
        trav, untrav = lab == 0, lab == 1
        near = outside <= NEAR_M
        band = (outside > 0) & near & (exact == 1)
        c[0:3] += [trav.sum(), untrav.sum(), (lab == 2).sum()]
        c[3] += (lab != 255).sum()
        c[4] += (trav & (exact == 0)).sum()
        c[5] += (exact == 0).sum()
        c[6] += (untrav & (exact == 1)).sum()
        c[7] += (untrav & near).sum()
        c[8] += (untrav & near & (exact == 1)).sum()
        c[9] += band.sum()
        c[10] += (band & untrav).sum()

    with tempfile.TemporaryDirectory() as tmp:
        model = labelling_model("", feature_ratio)
        label_walk(
            bag,
            camera,
            model,
            Path(tmp),
            WalkConfig(rate_hz=rate_hz, labels=LabelConfig(feature_ratio=feature_ratio)),
            progress=False,
            on_frame=keep,
        )
    lab = max(c[3], 1.0)
    return {
        "trav": c[0] / lab,
        "untrav": c[1] / lab,
        "sky": c[2] / lab,
        "trav P": c[4] / max(c[0], 1.0),
        "trav R": c[4] / max(c[5], 1.0),
        "untrav P": c[6] / max(c[1], 1.0),
        "near P": c[8] / max(c[7], 1.0),
        "near R": c[10] / max(c[9], 1.0),
    }


def main() -> None:
    """Measure every walk and print one line each."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True, help="folder of walk<seed>.mcap")
    p.add_argument("--seeds", type=int, nargs="+", default=[500, 501, 502])
    p.add_argument("--rate", type=float, default=2.0, help="frames labelled per second")
    p.add_argument("--feature-ratio", type=float, default=1.0, help="0: growth by colour alone")
    args = p.parse_args()
    args.data.mkdir(parents=True, exist_ok=True)
    keys = ["trav", "untrav", "sky", "trav P", "trav R", "untrav P", "near P", "near R"]
    print("walk     " + " ".join(f"{k:>8s}" for k in keys))
    for seed in args.seeds:
        m = measure(seed, args.data, args.rate, args.feature_ratio)
        print(f"walk{seed:<4d} " + " ".join(f"{m[k]:8.3f}" for k in keys), flush=True)


if __name__ == "__main__":
    main()
