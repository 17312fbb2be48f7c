"""The second stage of ``trailnav adapt``: the bundled model fine-tuned on a walk's labels.

The labels :func:`~trailnav.adapt.walk.label_walk` wrote (``OUT/images``, ``OUT/labels``,
``OUT/mapping.yaml``, a ``masks`` dataset) are drawn with ``walk_weight``; labelled frames of
the photographic simulator (a ``trailnav generate --look photo`` folder) and CamVid are mixed in
where given, so that the model keeps what it knew (the ``site`` preset's recipe). The result is
exported as ``OUT/model_fp32.onnx`` and, calibrated on the walk's own frames,
``OUT/model_int8.onnx``; the training run is in ``OUT/train``. Imports torch.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trailnav.config import from_dict, load_yaml
from trailnav.data import masks
from trailnav.data.io import read_spread
from trailnav.errors import ConfigError
from trailnav.training import config as training_config
from trailnav.training.config import DataSourceConfig, TrainConfig

__all__ = ["FinetuneConfig", "finetune_and_export"]

# The recipe: the site preset's (model, initial weights, augmentation, schedule), its data
# replaced by the walk's labels and what is mixed in.
SITE_PRESET = Path(training_config.__file__).with_name("configs") / "site.yaml"
# The shipped label mappings (``camvid`` by name would be a path where a folder of that name is).
_PACKAGED_MAPPINGS = Path(masks.__file__).with_name("mappings")


@dataclass(frozen=True)
class FinetuneConfig:
    """How the walk's labels are trained on.

    Attributes:
        epochs, samples_per_epoch, batch_size, lr: set in the ``site`` preset's recipe (the
            preset's own: 4 epochs of 300 draws of 8, lr 3e-4, from the bundled weights).
        walk_weight: sampling weight of the walk's frames against the mixed-in sets.
        sim_photo: a ``trailnav generate --domain garden --look photo`` folder mixed in with
            weight 0.5 (None: none).
        camvid: a CamVid root (``train/images``, ``train/labels``) mixed in with weight 0.5
            (None: none).
        seed: the training seed.
    """

    epochs: int = 4
    samples_per_epoch: int = 300
    batch_size: int = 8
    lr: float = 3e-4
    walk_weight: float = 2.0
    sim_photo: Path | None = None
    camvid: Path | None = None
    seed: int = 0


def _train_config(out: Path, cfg: FinetuneConfig, progress: bool) -> TrainConfig:
    data: list[dict[str, Any]] = [
        {
            "kind": "masks",
            "root": str(out / "images"),
            "annotations": str(out / "labels"),
            "mapping": str(out / "mapping.yaml"),
            "weight": cfg.walk_weight,
        }
    ]
    if cfg.sim_photo is not None:
        root = Path(cfg.sim_photo)
        if not (root / "labels").is_dir() or not (root / "mapping.yaml").is_file():
            raise ConfigError(
                f"--sim-photo {root}: expected a trailnav generate folder (images/, labels/, "
                "mapping.yaml)"
            )
        data.append(
            {
                "kind": "masks",
                "root": str(root / "images"),
                "annotations": str(root / "labels"),
                "mapping": str(root / "mapping.yaml"),
                "weight": 0.5,
            }
        )
    if cfg.camvid is not None:
        root = Path(cfg.camvid)
        if not (root / "train" / "images").is_dir():
            raise ConfigError(f"--camvid {root}: expected train/images and train/labels in it")
        data.append(
            {
                "kind": "masks",
                "root": str(root / "train" / "images"),
                "annotations": str(root / "train" / "labels"),
                "mapping": str(_PACKAGED_MAPPINGS / "camvid.yaml"),
                "weight": 0.5,
                "pre_scale": 0.6667,
            }
        )
    site = load_yaml(TrainConfig, SITE_PRESET)
    return dataclasses.replace(
        site,
        data=tuple(from_dict(DataSourceConfig, d) for d in data),
        epochs=cfg.epochs,
        samples_per_epoch=cfg.samples_per_epoch,
        batch_size=cfg.batch_size,
        lr=cfg.lr,
        seed=cfg.seed,
        progress=progress,
    )


def finetune_and_export(
    out: Path, cfg: FinetuneConfig | None = None, *, progress: bool = True
) -> dict[str, Any]:
    """Fine-tune the bundled model on the labels in ``out`` and export fp32 and int8 there.

    Returns:
        What ``adapt.json`` records of it: the training summary's numbers, the exported files,
        the int8 model's class agreement with the fp32 one, and the seconds each step took.
    """
    from trailnav.segmentation.export import export_onnx, quantize_int8
    from trailnav.training.checkpoint import model_from_checkpoint
    from trailnav.training.loop import train

    cfg = cfg or FinetuneConfig()
    t0 = time.perf_counter()
    summary = train(_train_config(out, cfg, progress), out / "train")
    t1 = time.perf_counter()
    best = Path(summary.get("best_checkpoint") or out / "train" / "last.pt")
    model: Any = model_from_checkpoint(best)
    size = model.config.input_size
    frames = read_spread(out / "images", 64)
    fp32 = export_onnx(model, out / "model_fp32.onnx", input_size=size, check_images=frames[:4])
    q = quantize_int8(out / "model_fp32.onnx", out / "model_int8.onnx", frames)
    t2 = time.perf_counter()
    return {
        "checkpoint": str(best),
        "epochs": summary.get("epochs_run"),
        "train_s": round(t1 - t0, 1),
        "export_s": round(t2 - t1, 1),
        "model_fp32": str(fp32.path),
        "model_int8": str(q.path),
        "int8_class_agreement": round(float(q.argmax_agreement), 4),
        "mixed_in": {
            "sim_photo": str(cfg.sim_photo) if cfg.sim_photo else None,
            "camvid": str(cfg.camvid) if cfg.camvid else None,
        },
    }
