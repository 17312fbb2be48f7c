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
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

from trailnav.camera import Camera
from trailnav.config import (
    CameraConfig,
    check_bool,
    check_choice,
    check_fields,
    check_int,
    check_nonnegative,
    check_number,
)
from trailnav.data.errors import DatasetError
from trailnav.data.io import write_label, write_rgb
from trailnav.data.writers import NamedBox, write_cityscapes_pair, write_coco, write_voc, write_yolo
from trailnav.errors import ConfigError
from trailnav.sim.box_labels import largest_rectangle, mask_boxes, negative_boxes, trail_boxes
from trailnav.sim.city import CITY_TRAIL
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig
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


@dataclass(frozen=True)
class GenerateConfig:
    """What ``trailnav generate`` writes.

    Attributes:
        domain: ``garden`` (images + box labels + full labels) or ``city`` (Cityscapes tree).
        look: the garden's look, ``procedural`` or ``photo`` (real ground photographs and
            panorama skies; cameras from 0.25 to 1.5 m high, pitched 0-25 deg, as robots and
            hand-held photos see trails). See :class:`~trailnav.sim.config.SceneConfig`.
        n: number of frames.
        seed: the seed everything follows from.
        width_px, height_px: image size.
        speeds_m_s: forward speeds; each frame draws uniformly between the smallest and the
            largest (one value: that speed). Trot disturbance and motion blur grow with it.
        box_format: garden only: ``voc``, ``coco`` or ``yolo``.
        split, city: city only: the Cityscapes split and city folder names.
        frames_per_scene: frames rendered from one scene (building a scene costs about as much
            as rendering 50 frames, so this amortises it; fewer gives more variety).
        cameras_per_scene: camera jitters per scene (frames are split among them).
        min_box_fraction, max_box_fraction: garden boxes cover this fraction of each image
            (frames with too little visible trail are re-drawn).
        max_boxes: most path boxes per image.
        negative_boxes: garden only: also label some untraversable (``grass``) and ``sky``
            pixels with boxes (beyond the paper's path-only labels; see :func:`negative_boxes`).
        randomize: domain randomisation of scenes and cameras (off: default configs).
        workers: worker processes (scenes are rendered in parallel; same files either way;
            0 counts as 1).
    """

    domain: Literal["garden", "city"] = "garden"
    look: Literal["procedural", "photo"] = "procedural"
    n: int = 100
    seed: int = 0
    width_px: int = 320
    height_px: int = 240
    speeds_m_s: tuple[float, ...] = (0.2, 1.0)
    box_format: Literal["voc", "coco", "yolo"] = "voc"
    split: str = "train"
    city: str = "sim"
    frames_per_scene: int = 40
    cameras_per_scene: int = 4
    min_box_fraction: float = 0.05
    max_box_fraction: float = 0.5
    max_boxes: int = 4
    negative_boxes: bool = False
    randomize: bool = True
    workers: int = 1

    def __post_init__(self) -> None:
        check_choice("domain", self.domain, ("garden", "city"))
        check_choice("look", self.look, ("procedural", "photo"))
        check_choice("box_format", self.box_format, ("voc", "coco", "yolo"))
        check_fields(
            self,
            lambda n, v: check_int(n, v, lo=1),
            "n",
            "frames_per_scene",
            "cameras_per_scene",
            "max_boxes",
        )
        check_int("workers", self.workers, lo=0)
        check_int("width_px", self.width_px, lo=32)
        check_int("height_px", self.height_px, lo=24)
        check_int("seed", self.seed, lo=0)
        if not (isinstance(self.speeds_m_s, tuple) and self.speeds_m_s):
            raise ConfigError(
                f"expected at least one speed, got {self.speeds_m_s!r}", path="speeds_m_s"
            )
        for i, v in enumerate(self.speeds_m_s):
            check_nonnegative(f"speeds_m_s[{i}]", v)
        check_number("min_box_fraction", self.min_box_fraction, 0.0, 1.0, lo_open=True)
        check_number(
            "max_box_fraction",
            self.max_box_fraction,
            self.min_box_fraction,
            1.0,
            hint=f"at least min_box_fraction {self.min_box_fraction!r}",
        )
        check_fields(self, check_bool, "negative_boxes", "randomize")


# ------------------------------------------------------------------------------------ scenes


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _scene_plan(cfg: GenerateConfig, k: int) -> dict[str, Any]:
    """Randomised configs of scene ``k`` (plain data, recorded in the manifest)."""
    rng = np.random.default_rng([cfg.seed, k, 0xDA7A])
    r = cfg.randomize
    if cfg.domain == "garden":
        trail = TrailConfig(length_m=30.0)
        scene = SceneConfig(domain="garden", look=cfg.look)
        if r:
            wmin = _u(rng, 0.5, 1.1)
            trail = dataclasses.replace(
                trail,
                min_width_m=wmin,
                max_width_m=min(wmin + _u(rng, 0.2, 1.2), 2.2),
                raggedness_m=_u(rng, 0.01, 0.1),
                curvature_std_1_m=_u(rng, 0.06, 0.25),
            )
            scene = dataclasses.replace(
                scene,
                occluder_density_per_m=_u(rng, 0.05, 0.8),
                occluder_clearance_m=_u(rng, 0.05, 0.5),
                background_trees_per_100m2=_u(rng, 0.0, 3.0),
                shadows=bool(rng.random() < 0.75),
                shadow_rate_per_m=_u(rng, 0.04, 0.3),
                shadow_strength=_u(rng, 0.3, 0.8),
                trail_coloured_grass=bool(rng.random() < 0.7),
                grass_patch_rate_per_m=_u(rng, 0.02, 0.2),
                lighting_variation=_u(rng, 0.2, 1.0),
                haze_distance_m=_u(rng, 25.0, 150.0),
            )
    else:
        trail = dataclasses.replace(CITY_TRAIL, length_m=60.0)
        scene = SceneConfig(domain="city")
        if r:
            scene = dataclasses.replace(
                scene,
                road_width_m=_u(rng, 5.0, 10.0),
                sidewalk_width_m=_u(rng, 1.5, 4.0),
                car_density_per_m=_u(rng, 0.0, 0.16),
                shadows=bool(rng.random() < 0.6),
                lighting_variation=_u(rng, 0.2, 1.0),
                haze_distance_m=_u(rng, 40.0, 200.0),
            )
    render = RenderConfig(width_px=cfg.width_px, height_px=cfg.height_px)
    trot = TrotConfig()
    if r:
        render = dataclasses.replace(
            render,
            noise_std=_u(rng, 0.5, 5.0),
            exposure_jitter=_u(rng, 0.0, 0.08),
            detail=bool(rng.random() < 0.9),
        )
        trot = dataclasses.replace(
            trot,
            blur_px_per_m_s=_u(rng, 2.0, 10.0),
            bob_m_per_m_s=_u(rng, 0.005, 0.02),
            pitch_deg_per_m_s=_u(rng, 1.0, 3.5),
            roll_deg_per_m_s=_u(rng, 1.0, 4.0),
        )
    cameras = []
    for _ in range(cfg.cameras_per_scene):
        if not r:
            cameras.append({"hfov_deg": 69.0, "height_m": 0.30, "pitch_deg": 20.0, "roll_deg": 0.0})
        elif cfg.domain == "garden" and cfg.look == "photo":
            cameras.append(
                {
                    "hfov_deg": _u(rng, 58.0, 90.0),
                    "height_m": _u(rng, 0.25, 1.5),
                    "pitch_deg": _u(rng, 0.0, 25.0),
                    "roll_deg": _u(rng, -4.0, 4.0),
                }
            )
        elif cfg.domain == "garden":
            cameras.append(
                {
                    "hfov_deg": _u(rng, 58.0, 90.0),
                    "height_m": _u(rng, 0.2, 0.45),
                    "pitch_deg": _u(rng, 10.0, 30.0),
                    "roll_deg": _u(rng, -3.0, 3.0),
                }
            )
        else:  # robot-like and car-like (Cityscapes) viewpoints
            hgt = _u(rng, 0.25, 1.4)
            cameras.append(
                {
                    "hfov_deg": _u(rng, 58.0, 90.0),
                    "height_m": hgt,
                    "pitch_deg": _u(rng, 4.0, 14.0) if hgt > 0.8 else _u(rng, 8.0, 25.0),
                    "roll_deg": _u(rng, -3.0, 3.0),
                }
            )
    return {
        "scene_index": k,
        "scene_seed": int(rng.integers(0, 2**31 - 1)),
        "trail": dataclasses.asdict(trail),
        "scene": dataclasses.asdict(scene),
        "render": dataclasses.asdict(render),
        "trot": dataclasses.asdict(trot),
        "cameras": cameras,
    }


def _pose_sample(
    cfg: GenerateConfig, trail: Any, scene_cfg: Any, rng: np.random.Generator
) -> dict[str, float]:
    length = float(trail.length_m)
    s = _u(rng, 0.0, max(length - 4.0, 1.0))
    if cfg.domain == "garden":
        half = 0.5 * float(np.interp(s, trail.s_m, trail.width_m))
        wide = rng.random() < 0.1  # sometimes beside the trail, looking at it from off it
        lateral = _u(rng, -1.0, 1.0) * half * (1.6 if wide else 0.6)
        yaw = float(np.clip(rng.normal(0.0, 0.2), -0.6, 0.6))
    else:
        reach = 0.5 * scene_cfg.road_width_m + scene_cfg.sidewalk_width_m - 0.3
        lateral = _u(rng, -reach, reach)
        yaw = float(np.clip(rng.normal(0.0, 0.15), -0.5, 0.5))
    lo, hi = min(cfg.speeds_m_s), max(cfg.speeds_m_s)
    return {
        "s_m": s,
        "lateral_m": lateral,
        "yaw_offset_rad": yaw,
        "speed_m_s": _u(rng, lo, hi) if hi > lo else lo,
        "t_s": _u(rng, 0.0, 10.0),
    }


def _render_scene(
    args: tuple[GenerateConfig, int, int, str], on_frame: Callable[[], None] | None = None
) -> list[dict[str, Any]]:
    """Render and write the frames of scene ``k`` (``quota`` of them); returns their records."""
    cfg, k, quota, out_str = args

    out = Path(out_str)
    plan = _scene_plan(cfg, k)
    seed = plan["scene_seed"]
    trail = Trail(TrailConfig(**plan["trail"]), seed=seed)
    scene_cfg = SceneConfig(**plan["scene"])
    scene = build_scene(trail, scene_cfg, seed=seed, rgb=True)
    render_cfg = RenderConfig(**plan["render"])
    trot_cfg = TrotConfig(**plan["trot"])
    rng = np.random.default_rng([cfg.seed, k, 0xF4A3])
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
        p = _pose_sample(cfg, trail, scene_cfg, rng)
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
        if cfg.domain == "garden":
            boxes = trail_boxes(
                frame.labels,
                rng,
                min_fraction=cfg.min_box_fraction,
                max_fraction=cfg.max_box_fraction,
                max_boxes=cfg.max_boxes,
            )
            if not boxes:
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
    workers = max(1, int(cfg.workers))
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        while len(records) < cfg.n:
            missing = cfg.n - len(records)
            jobs = []
            # one wave of scenes covering the missing frames (short scenes are topped up by the
            # next wave, which depends only on the counts: reproducible with any worker count)
            while missing > 0:
                q = min(cfg.frames_per_scene, missing)
                jobs.append((cfg, next_scene, q, str(out)))
                next_scene += 1
                missing -= q
                if next_scene > 100 + 10 * math.ceil(cfg.n / cfg.frames_per_scene):
                    raise DatasetError(
                        "generate: scenes keep failing to show enough trail for the box labels; "
                        "lower min_box_fraction"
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
        "scenes": [_scene_plan(cfg, k) for k in range(next_scene)],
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
