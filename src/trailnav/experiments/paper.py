"""``trailnav experiment paper``: every experiment of the paper, as numbers, from one command.

The paper (trail following on a legged robot with an ERFNet and "trajectory compensation")
shows its results as pictures. This module reruns each experiment in the simulator and
measures it; :mod:`trailnav.experiments.report` writes the report.

Steps, in order; each writes its result under ``out/`` and is skipped when that result exists
(closed-loop runs are cached one by one), so an interrupted run resumes where it stopped:

1. ``data``: generated datasets: garden frames with path boxes (plus a few grass / sky boxes),
   city frames with full Cityscapes labels, a held-out garden set with full labels, and one
   held-out garden set per trotting speed.
2. ``train``: the C, G and CG models by one recipe (C: city only; G: garden boxes only; CG:
   both, garden weighted 2 to city 1); exported to ONNX.
3. ``segmentation``: per-class IoU and mIoU of each model on the held-out garden frames; a grid
   of raw frames and C / G / CG predictions; IoU against trotting speed.
4. ``navigation`` (:mod:`.paper_loop`): closed loop with the CG model at 0.4-1.0 m/s for
   learning only, the paper's compensation and the improved filter; the stress scenes
   separately.
5. ``ablations``: pixel vs metric geometry, polynomial order, perception rate, latency (the
   pixel space is this experiment's setting, not the robot's: :mod:`.paper_loop`).
6. ``runtime``: frames/s of each model here.

Seeds are fixed by the grid; the same grid gives the same numbers up to thread timing.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

import trailnav.training as tr
from trailnav.config import load_yaml
from trailnav.errors import ConfigError
from trailnav.experiments.paper_loop import step_ablations, step_navigation
from trailnav.experiments.report import write_report
from trailnav.segmentation.backends import OnnxSegmenter
from trailnav.sim.dataset import GenerateConfig, generate
from trailnav.training.config import DataSourceConfig, TrainConfig
from trailnav.training.datasets import open_source
from trailnav.training.evaluate import colour_class_map, evaluate

__all__ = ["FULL", "QUICK", "PaperGrid", "run_paper_experiment"]

log = logging.getLogger(__name__)

MODELS = ("C", "G", "CG")


@dataclass(frozen=True)
class PaperGrid:
    """The size of the paper experiment.

    Attributes:
        name: ``quick`` or ``full`` (or your own).
        garden_frames, city_frames, val_frames: generated training / validation frames.
        speed_frames: held-out frames per trotting speed (segmentation against speed).
        width_px, height_px: image and model input size.
        model: registry name of the architecture all three models share.
        epochs, samples_per_epoch, batch_size: the one training recipe.
        seg_speeds_m_s: trotting speeds of the segmentation-against-speed experiment.
        nav_speeds_m_s: speeds of the navigation experiment.
        nav_trails, nav_length_m: trails per cell and their length.
        stress_trails, ablation_trails: trails per cell of the stress scenes and the ablations
            (both at ``ablation_speed_m_s``).
        runtime_frames: frames per runtime measurement.
        workers: processes for data generation and closed-loop runs (0: all cores).
        seed: the first seed; data, training and trails all follow from it.
    """

    name: str = "full"
    garden_frames: int = 1200
    city_frames: int = 600
    val_frames: int = 100
    speed_frames: int = 30
    width_px: int = 320
    height_px: int = 240
    model: str = "erfnet_pegasus_lite"
    epochs: int = 4
    samples_per_epoch: int = 1200
    batch_size: int = 8
    seg_speeds_m_s: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
    nav_speeds_m_s: tuple[float, ...] = (0.4, 0.6, 0.8, 1.0)
    nav_trails: int = 30
    nav_length_m: float = 40.0
    stress_trails: int = 20
    ablation_trails: int = 20
    ablation_speed_m_s: float = 0.6
    runtime_frames: int = 30
    workers: int = 0
    seed: int = 0

    def key(self) -> str:
        """A short hash of everything but ``workers`` (results do not depend on it)."""
        d = asdict(self)
        d.pop("workers")
        return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:10]


FULL = PaperGrid()
QUICK = PaperGrid(
    name="quick",
    garden_frames=240,
    city_frames=120,
    val_frames=40,
    speed_frames=10,
    epochs=2,
    samples_per_epoch=240,
    nav_speeds_m_s=(0.4, 0.6, 0.8, 1.0),
    nav_trails=3,
    nav_length_m=15.0,
    stress_trails=2,
    ablation_trails=2,
    runtime_frames=10,
)


@dataclass
class _Ctx:
    grid: PaperGrid
    out: Path
    progress: bool
    results: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    def path(self, *parts: str) -> Path:
        return self.out.joinpath(*parts)


def _cached_json(path: Path, make: Callable[[], Any]) -> Any:
    """The JSON at ``path``, made (and written atomically) if it is not there yet."""
    if path.is_file():
        return json.loads(path.read_text())
    value = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value, indent=1))
    tmp.replace(path)
    return value


# ------------------------------------------------------------------------------------ data
def _generate(ctx: _Ctx, name: str, **kwargs: Any) -> Path:

    out = ctx.path("data", name)
    done = out / "manifest.json"
    if not done.is_file():
        g = ctx.grid
        cfg = GenerateConfig(
            width_px=g.width_px, height_px=g.height_px, workers=g.workers or _cpus(), **kwargs
        )
        generate(cfg, out, progress=ctx.progress)
    return out


def _cpus() -> int:

    return os.cpu_count() or 1


def step_data(ctx: _Ctx) -> dict[str, Any]:
    """Generate every dataset of the experiment (skipped when its manifest exists)."""
    g, s = ctx.grid, ctx.grid.seed
    paths = {
        "garden": _generate(
            ctx, "garden", domain="garden", n=g.garden_frames, seed=s + 1, negative_boxes=True
        ),
        "city": _generate(ctx, "city", domain="city", n=g.city_frames, seed=s + 2),
        "garden_val": _generate(ctx, "garden_val", domain="garden", n=g.val_frames, seed=s + 1000),
    }
    for i, v in enumerate(g.seg_speeds_m_s):
        name = f"garden_speed_{v:.1f}"
        paths[name] = _generate(
            ctx, name, domain="garden", n=g.speed_frames, seed=s + 2000 + i, speeds_m_s=(v,)
        )
    return {k: str(v) for k, v in paths.items()}


def _masks_source(root: Path, use: str = "val") -> Any:

    return DataSourceConfig(
        kind="masks",
        root=str(root / "images"),
        annotations=str(root / "labels"),
        mapping=str(root / "mapping.yaml"),
        use=use,  # type: ignore[arg-type]
    )


# ----------------------------------------------------------------------------------- train
def train_config(grid: PaperGrid, which: str, data: dict[str, str]) -> Any:
    """The one recipe, for model ``which`` (C, G or CG).

    The simulator-only ERFNet recipe (``training/configs/sim.yaml``: optimiser, schedule,
    augmentation) with the grid's model, size and epochs, and the datasets of ``which``.
    """
    garden = Path(data["garden"])
    sources = []
    if "C" in which:
        sources.append(DataSourceConfig(kind="cityscapes", root=data["city"], weight=1.0))
    if "G" in which:
        sources.append(
            DataSourceConfig(
                kind="voc",
                root=str(garden / "images"),
                annotations=str(garden / "annotations"),
                weight=2.0,
            )
        )
    sources.append(_masks_source(Path(data["garden_val"])))
    recipe = load_yaml(TrainConfig, Path(tr.__file__).parent / "configs" / "sim.yaml")
    return replace(
        recipe,
        model=grid.model,
        input_height_px=grid.height_px,
        input_width_px=grid.width_px,
        data=tuple(sources),
        epochs=grid.epochs,
        samples_per_epoch=grid.samples_per_epoch,
        batch_size=grid.batch_size,
        early_stopping_patience=0,
        seed=grid.seed,
        tensorboard=False,
        progress=False,
    )


def step_train(ctx: _Ctx) -> dict[str, Any]:
    """Train C, G and CG (resuming an interrupted one) and export each to ONNX."""
    from trailnav.segmentation.export import export_onnx
    from trailnav.training.checkpoint import model_from_checkpoint
    from trailnav.training.loop import train

    data = ctx.results["data"]
    out: dict[str, Any] = {}
    for which in MODELS:
        run = ctx.path("models", which)
        summary_path = run / "summary.json"
        if not summary_path.is_file():
            cfg = train_config(ctx.grid, which, data)
            resume = (run / "last.pt").is_file()
            log.info("training %s%s", which, " (resuming)" if resume else "")
            summary = train(cfg, run, resume=resume)
            summary_path.write_text(json.dumps(summary, indent=1, default=str))
        onnx = run / "model_fp32.onnx"
        if not onnx.is_file():
            export_onnx(model_from_checkpoint(run / "best.pt"), onnx)
        hist = json.loads((run / "history.json").read_text())
        out[which] = {"onnx": str(onnx), "history": hist}
    return out


# ---------------------------------------------------------------------------- segmentation
def _iou(model: str, root: Path) -> dict[str, Any]:

    ds = open_source(_masks_source(root))
    res = evaluate(OnnxSegmenter(model), ds)
    return res.as_dict()


def step_segmentation(ctx: _Ctx) -> dict[str, Any]:
    """Per-class IoU on the held-out frames, the qualitative grid, IoU against speed."""
    data, models = ctx.results["data"], ctx.results["train"]
    iou = {m: _iou(models[m]["onnx"], Path(data["garden_val"])) for m in MODELS}
    by_speed: dict[str, dict[str, Any]] = {m: {} for m in MODELS}
    for v in ctx.grid.seg_speeds_m_s:
        root = Path(data[f"garden_speed_{v:.1f}"])
        for m in MODELS:
            by_speed[m][f"{v:.1f}"] = _iou(models[m]["onnx"], root)
    grid_png = ctx.path("figures", "qualitative.png")
    _qualitative(ctx, Path(data["garden_val"]), grid_png)
    return {"iou": iou, "by_speed": by_speed, "qualitative": str(grid_png)}


def _qualitative(ctx: _Ctx, root: Path, path: Path, n: int = 4) -> None:
    """Rows of raw frame | C | G | CG predictions, in the paper's colours."""
    ds = open_source(_masks_source(root))
    segs = [OnnxSegmenter(ctx.results["train"][m]["onnx"]) for m in MODELS]
    rows = []
    for i in np.linspace(0, len(ds) - 1, min(n, len(ds))).round().astype(int):
        img = ds[int(i)].image
        cells = [img] + [colour_class_map(s.segment(img).class_map) for s in segs]
        gutter = np.full((img.shape[0], 3, 3), 255, np.uint8)
        rows.append(np.concatenate([c for cell in cells for c in (cell, gutter)][:-1], axis=1))
        rows.append(np.full((3, rows[-1].shape[1], 3), 255, np.uint8))
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.ascontiguousarray(np.concatenate(rows[:-1])[:, :, ::-1]))


# --------------------------------------------------------------------------------- runtime
def step_runtime(ctx: _Ctx) -> dict[str, Any]:
    """Frames/s of each model (ONNX Runtime fp32, all cores) and of the CG model in int8."""
    from trailnav.segmentation.export import quantize_int8

    ds = open_source(_masks_source(Path(ctx.results["data"]["garden_val"])))
    frames = [ds[i].image for i in range(min(len(ds), 16))]
    models = dict(ctx.results["train"])
    cg_int8 = ctx.path("models", "CG", "model_int8.onnx")
    if not cg_int8.is_file():
        quantize_int8(models["CG"]["onnx"], cg_int8, frames)
    paths = {m: models[m]["onnx"] for m in MODELS} | {"CG int8": str(cg_int8)}
    out: dict[str, Any] = {}
    n = ctx.grid.runtime_frames
    for name, p in paths.items():
        seg = OnnxSegmenter(p)
        seg.segment(frames[0])
        t = []
        for _ in range(3):
            t0 = time.perf_counter()
            for i in range(n):
                seg.segment(frames[i % len(frames)])
            t.append((time.perf_counter() - t0) / n)
        out[name] = {"frames_per_s": 1.0 / float(np.median(t)), "input": list(seg.input_size)}
    return out


STEPS: tuple[tuple[str, Callable[[_Ctx], Any]], ...] = (
    ("data", step_data),
    ("train", step_train),
    ("segmentation", step_segmentation),
    ("navigation", step_navigation),
    ("ablations", step_ablations),
    ("runtime", step_runtime),
)


def run_paper_experiment(
    grid: PaperGrid, out_dir: str | Path, *, progress: bool = True, docs_copy: Path | None = None
) -> Path:
    """Run (or resume) every step of ``grid`` into ``out_dir``; returns ``report.md``'s path.

    A folder belongs to one grid: resuming with another grid raises :class:`ConfigError`
    rather than mixing results.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stamp = out / "grid.json"
    mine = {"key": grid.key(), "grid": asdict(grid)}
    if stamp.is_file():
        theirs = json.loads(stamp.read_text())
        if theirs.get("key") != grid.key():
            raise ConfigError(
                f"{out}: holds results of another grid ({theirs.get('grid', {}).get('name')!r}, "
                f"key {theirs.get('key')}); use another --out or delete it"
            )
    else:
        stamp.write_text(json.dumps(mine, indent=1))
    ctx = _Ctx(grid, out, progress)
    bar = tqdm(STEPS, desc=f"paper experiment ({grid.name})", unit="step", disable=not progress)
    for name, fn in bar:
        bar.set_postfix_str(name)
        t0 = time.monotonic()
        ctx.results[name] = _cached_json(out / "results" / f"{name}.json", partial(fn, ctx))
        ctx.timings[name] = time.monotonic() - t0
    bar.close()
    return write_report(grid, ctx.results, out, docs_copy=docs_copy)
