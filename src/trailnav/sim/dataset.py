"""Simulator datasets written in the real formats, so they go through the same loaders.

``generate(GenerateConfig(...), out_dir)`` (the core of ``trailnav generate``) renders frames from
random poses along seeded procedural trails and writes them as a user's own data would be:

- **garden**: ``images/*.png`` with box labels like the paper's garden set, axis-aligned
  rectangles of the ``path`` category fully inside the trail, covering 5-50 % of each image
  (:func:`~trailnav.sim.box_labels.trail_boxes`), as Pascal VOC XML (``annotations/*.xml``, the
  default), COCO JSON (``annotations.json``) or YOLO txt (``labels_yolo/*.txt`` +
  ``classes.txt``); plus the exact full labels (``labels/*.png``, class ids 0/1/2) and
  ``mapping.yaml`` for :class:`~trailnav.data.masks.MaskDataset`, for evaluation.
- **city**: a Cityscapes tree ``leftImg8bit/{split}/{city}/*_leftImg8bit.png`` +
  ``gtFine/{split}/{city}/*_gtFine_labelIds.png`` (official label ids).

Options add meadow and forest trails, views from beside the trail, frames whose ground has no
trail (from scenes of their own, without path boxes) and a split of the photographic assets
(:class:`~trailnav.sim.plans.GenerateConfig`).

Every scene is domain-randomised (trail shape and width, surface textures, lighting, occluder
and shadow density, trail-coloured grass, haze, sensor noise, camera height / pitch / roll / field
of view); every frame gets a random pose (arc length, lateral and yaw offset), a speed (trot
disturbance and motion blur) and a time (gait phase). Everything follows from ``seed``: scene
``k`` uses ``numpy.random.default_rng([seed, k])``, so the same seed gives the same files,
with or without worker processes. A ``manifest.json`` records what each frame is.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.data.errors import DatasetError
from trailnav.data.io import write_label, write_rgb
from trailnav.data.writers import NamedBox, write_cityscapes_pair, write_coco, write_voc, write_yolo
from trailnav.sim.box_labels import largest_rectangle, mask_boxes, negative_boxes, trail_boxes
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig
from trailnav.sim.plans import GenerateConfig, _pose_sample, _scene_plan
from trailnav.sim.renderer import Renderer
from trailnav.sim.scene import build_scene
from trailnav.sim.trail import Trail
from trailnav.types import CLASS_NAMES, TRAVERSABLE

__all__ = [
    "MANIFEST_NAME",
    "GenerateConfig",
    "generate",
    "largest_rectangle",
    "mask_boxes",
    "negative_boxes",
    "trail_boxes",
]

MANIFEST_NAME = "manifest.json"
BOX_CATEGORY = "path"
BOX_NAMES = (BOX_CATEGORY, "grass", "sky")  # COCO / YOLO category list
MAPPING_YAML = """\
# trailnav generate: the full label PNGs hold trailnav class ids directly
ids: {0: traversable, 1: untraversable, 2: sky, 255: ignore}
default: error
"""


Job = tuple[GenerateConfig, int, int, str, bool]  # config, scene index, quota, out, negative


def _render_scene(args: Job, on_frame: Callable[[], None] | None = None) -> list[dict[str, Any]]:
    """Render and write the frames of scene ``k`` (``quota`` of them); returns their records.

    A negative scene (no trail) writes its frames without path boxes.
    """
    cfg, k, quota, out_str, negative = args

    out = Path(out_str)
    plan = _scene_plan(cfg, k, negative)
    seed = plan["scene_seed"]
    trail = Trail(TrailConfig(**plan["trail"]), seed=seed)
    scene_cfg = SceneConfig(**plan["scene"])
    scene = build_scene(trail, scene_cfg, seed=seed, rgb=True)
    render_cfg = RenderConfig(**plan["render"])
    trot_cfg = TrotConfig(**plan["trot"])
    rng = np.random.default_rng([cfg.seed, k, 0xF4A3])
    view_rng = np.random.default_rng([cfg.seed, k, 0x0FF7])
    records: list[dict[str, Any]] = []
    n_cam = len(plan["cameras"])
    attempts = 0
    cur_cam = -1
    renderer: Renderer | None = None
    while len(records) < quota and attempts < 10 * quota + 10:
        attempts += 1
        cam_i = min(len(records) * n_cam // max(quota, 1), n_cam - 1)
        if renderer is None or cam_i != cur_cam:
            cam = plan["cameras"][cam_i]
            camera = Camera.from_config(
                CameraConfig(
                    width_px=cfg.width_px,
                    height_px=cfg.height_px,
                    hfov_deg=cam["hfov_deg"],
                    height_m=cam["height_m"],
                    pitch_deg=cam["pitch_deg"],
                    roll_deg=cam["roll_deg"],
                )
            )
            renderer = Renderer(scene, camera, render_cfg, trot_cfg)
            cur_cam = cam_i
        p = _pose_sample(cfg, trail, scene_cfg, rng, view_rng)
        x, y, yaw = trail.pose_at(p["s_m"], p["lateral_m"])
        frame = renderer.render(
            (x, y, yaw + p["yaw_offset_rad"]),
            t_s=p["t_s"],
            speed_m_s=p["speed_m_s"],
            rgb=True,
            cityscapes_ids=cfg.domain == "city",
        )
        assert frame.image is not None
        i = len(records)
        stem = f"{cfg.domain}_{k:05d}_{i:03d}"
        rec: dict[str, Any] = {
            "scene": k,
            "camera": cam_i,
            **p,
            "traversable_fraction": float((frame.labels == TRAVERSABLE).mean()),
        }
        if negative:
            rec["negative"] = True
        if cfg.domain == "garden":
            boxes = (
                []
                if negative
                else trail_boxes(
                    frame.labels,
                    rng,
                    min_fraction=cfg.min_box_fraction,
                    max_fraction=cfg.max_box_fraction,
                    max_boxes=cfg.max_boxes,
                )
            )
            if not boxes and not negative:
                continue  # too little trail in view for the labeller: draw another pose
            name = f"{stem}.png"
            write_rgb(out / "images" / name, frame.image)
            write_label(out / "labels" / name, frame.labels)
            named: list[NamedBox] = [_named(BOX_CATEGORY, b) for b in boxes]
            if cfg.negative_boxes:
                named += [_named(c, nb) for c, *nb in negative_boxes(frame.labels, rng)]
            if cfg.box_format == "voc":
                write_voc(
                    out / "annotations" / f"{stem}.xml",
                    name,
                    cfg.width_px,
                    cfg.height_px,
                    named,
                )
            elif cfg.box_format == "yolo":
                write_yolo(
                    out / "labels_yolo" / f"{stem}.txt",
                    cfg.width_px,
                    cfg.height_px,
                    named,
                    BOX_NAMES,
                )
            area = sum((b[2] - b[0]) * (b[3] - b[1]) for b in boxes)
            rec.update(
                image=f"images/{name}",
                label=f"labels/{name}",
                boxes=[list(b) for b in boxes],
                named_boxes=[[c, *b] for c, *b in named],
                box_fraction=area / (cfg.width_px * cfg.height_px),
            )
        else:
            assert frame.cityscapes_ids is not None
            img, lab = write_cityscapes_pair(
                out, cfg.split, cfg.city, f"{k:06d}_{i:06d}", frame.image, frame.cityscapes_ids
            )
            rec.update(image=str(img.relative_to(out)), label=str(lab.relative_to(out)))
        records.append(rec)
        if on_frame is not None:
            on_frame()
    return records


def generate(
    cfg: GenerateConfig,
    out_dir: str | Path,
    *,
    progress: bool = True,
    on_frames: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Render ``cfg.n`` frames and write them under ``out_dir`` (see the module docs).

    Args:
        cfg: what to generate.
        out_dir: output folder (created; existing files of the same names are replaced).
        progress: show a progress bar (tqdm).
        on_frames: called with the number of frames finished after each scene.

    Returns:
        The manifest (also written as ``out_dir/manifest.json``): config, per-frame records,
        scene plans, elapsed time and frames per second.

    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    bar: Any = None
    if progress:
        bar = tqdm(total=cfg.n, desc=f"generate {cfg.domain}", unit="frame", dynamic_ncols=True)
    records: list[dict[str, Any]] = []
    next_scene = 0
    negative_scenes: list[bool] = []  # per scene index
    n_negative = round(cfg.n * cfg.negative_fraction)
    workers = max(1, int(cfg.workers))
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        while len(records) < cfg.n:
            done_neg = sum(1 for r in records if r.get("negative"))
            jobs: list[Job] = []
            # one wave of scenes covering the missing frames (short scenes are topped up by the
            # next wave, which depends only on the counts: reproducible with any worker count);
            # negative frames come from scenes of their own
            for negative, missing in (
                (False, cfg.n - n_negative - (len(records) - done_neg)),
                (True, n_negative - done_neg),
            ):
                while missing > 0:
                    q = min(cfg.frames_per_scene, missing)
                    jobs.append((cfg, next_scene, q, str(out), negative))
                    negative_scenes.append(negative)
                    next_scene += 1
                    missing -= q
                    if next_scene > 100 + 10 * math.ceil(cfg.n / cfg.frames_per_scene):
                        raise DatasetError(
                            "generate: scenes keep failing to show enough trail for the box "
                            "labels; lower min_box_fraction"
                        )
            tick = (lambda: bar.update(1)) if bar is not None and pool is None else None
            results = (
                pool.map(_render_scene, jobs)
                if pool
                else (_render_scene(job, tick) for job in jobs)
            )
            for recs in results:
                records.extend(recs)
                if bar is not None and pool is not None:
                    bar.update(len(recs))
                if on_frames is not None:
                    on_frames(len(records))
    finally:
        if pool is not None:
            pool.shutdown()
        if bar is not None:
            bar.close()
    records = records[: cfg.n]
    if cfg.domain == "garden":
        (out / "mapping.yaml").write_text(MAPPING_YAML)
        if cfg.box_format == "coco":
            write_coco(
                out / "annotations.json",
                [
                    (
                        Path(r["image"]).name,
                        cfg.width_px,
                        cfg.height_px,
                        [_named(str(c), b) for c, *b in r["named_boxes"]],
                    )
                    for r in records
                ],
                list(BOX_NAMES),
            )
    elapsed = time.monotonic() - start
    config = dataclasses.asdict(cfg)
    config.pop("workers")  # not part of what the files are
    manifest: dict[str, Any] = {
        "generator": "trailnav generate",
        "config": config,
        "class_names": list(CLASS_NAMES),
        "layout": _layout(cfg),
        "frames": records,
        "scenes": [_scene_plan(cfg, k, neg) for k, neg in enumerate(negative_scenes)],
        "elapsed_s": elapsed,
        "frames_per_s": len(records) / max(elapsed, 1e-9),
        "cpu_count": os.cpu_count(),
    }
    (out / MANIFEST_NAME).write_text(json.dumps(manifest, indent=1))
    return manifest


def _named(category: str, box: Sequence[float]) -> NamedBox:
    x0, y0, x1, y1 = (float(v) for v in box)
    return (category, x0, y0, x1, y1)


def _layout(cfg: GenerateConfig) -> dict[str, str]:
    if cfg.domain == "city":
        return {
            "kind": "cityscapes",
            "images": f"leftImg8bit/{cfg.split}/{cfg.city}/*_leftImg8bit.png",
            "labels": f"gtFine/{cfg.split}/{cfg.city}/*_gtFine_labelIds.png",
        }
    ann = {"voc": "annotations", "coco": "annotations.json", "yolo": "labels_yolo"}[cfg.box_format]
    return {
        "kind": cfg.box_format,
        "images": "images",
        "annotations": ann,
        "full_labels": "labels",
        "mapping": "mapping.yaml",
    }


def frame_names(manifest: dict[str, Any]) -> Sequence[str]:
    """Image paths (relative to the dataset root) of a manifest's frames."""
    return [str(r["image"]) for r in manifest["frames"]]
