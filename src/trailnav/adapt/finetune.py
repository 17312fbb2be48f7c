"""The second stage of ``trailnav adapt``: the bundled model fine-tuned on a walk's labels.

The labels :func:`~trailnav.adapt.walk.label_walk` wrote (``OUT/images``, ``OUT/labels``,
``OUT/mapping.yaml``, a ``masks`` dataset) are drawn with ``walk_weight``; labelled frames of
the photographic simulator and CamVid (where given) are mixed in, so that the model keeps what
it knew (the ``site`` preset's recipe). The simulator's frames are a ``trailnav generate --look
photo`` folder given as ``sim_photo``, or else made in ``OUT/sim``: meadow and forest trails and
ground with no trail at all, from the ``train`` asset split, so that the model learns the walked
trail without forgetting that ground without a path is not one (a walk's labels are mostly
trail). The result is
exported as ``OUT/model_fp32.onnx`` and, calibrated on the walk's own frames,
``OUT/model_int8.onnx``; the training run is in ``OUT/train``. Imports torch.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trailnav.config import (
    check_fields,
    check_int,
    check_number,
    check_pair,
    check_positive,
    check_probability,
    from_dict,
    load_yaml,
)
from trailnav.data import masks
from trailnav.data.io import read_spread
from trailnav.errors import ConfigError
from trailnav.training import config as training_config
from trailnav.training.config import DataSourceConfig, TrainConfig

__all__ = ["FinetuneConfig", "check_folders", "finetune_and_export"]

# The recipe: the site preset's (model, initial weights, augmentation, schedule), its data
# replaced by the walk's labels and what is mixed in.
SITE_PRESET = Path(training_config.__file__).with_name("configs") / "site.yaml"
# The shipped label mappings (``camvid`` by name would be a path where a folder of that name is).
_PACKAGED_MAPPINGS = Path(masks.__file__).with_name("mappings")


@dataclass(frozen=True)
class FinetuneConfig:
    """How the walk's labels are trained on.

    Attributes:
        epochs, samples_per_epoch, batch_size, lr: 8 epochs of 300 draws of 8, lr 3e-4,
            from the bundled weights (the ``site`` preset's rate and draws, twice its 4
            epochs: the walk's labels and the simulator's frames keep improving the model
            that long).
        walk_weight: sampling weight of the walk's frames against the mixed-in sets.
        sim_photo: a ``trailnav generate --domain garden --look photo`` folder mixed in with
            weight ``sim_weight`` (None: ``sim_frames`` are made in ``OUT/sim``).
        sim_frames: frames the simulator makes when ``sim_photo`` is None (0: none): half of
            the trail scenes meadow and forest trails, ``sim_negative_fraction`` of the frames
            ground with no trail, a fifth of the trail frames seen from beside the trail,
            ``train`` assets, seed ``seed``.
        sim_negative_fraction: see ``sim_frames``.
        sim_camera: the camera the simulator's frames are seen through, ``(height_m,
            pitch_deg, hfov_deg)`` (``GenerateConfig.camera``): ``trailnav adapt`` gives the
            walk's own, so that the frames that teach the model ground off the trail, and
            ground with no trail, show it as the robot's camera sees it (None: generate's
            random cameras, 0.25-1.5 m up).
        sim_weight: sampling weight of the simulator's frames.
        camvid: a CamVid root (``train/images``, ``train/labels``) mixed in with weight 0.5
            (None: none).
        distill_weight: where the walk's labels say nothing (ignore), the fine-tune keeps the
            bundled model's own softmax with this weight (``TrainConfig.distill_weight``; 0:
            off): the walk labels the trail and the ground beside it, not the ground a robot
            sees off the trail nor the sky, and without it the model forgets them.
        scale_range: the augmentation's rescale before the crop. The walk's frames come from
            the camera the robot walks with, so the default keeps their scale (the ``site``
            preset's 0.6-1.6 is for photos from any camera); the mixed-in sets are at the
            model's input size already.
        seed: the training seed.
    """

    epochs: int = 8
    samples_per_epoch: int = 300
    batch_size: int = 8
    lr: float = 3e-4
    walk_weight: float = 1.0
    sim_photo: Path | None = None
    sim_frames: int = 300
    sim_negative_fraction: float = 0.3
    sim_camera: tuple[float, float, float] | None = None
    sim_weight: float = 1.0
    camvid: Path | None = None
    distill_weight: float = 3.0
    scale_range: tuple[float, float] = (1.0, 1.0)
    seed: int = 0

    def __post_init__(self) -> None:
        check_fields(self, lambda n, v: check_int(n, v, lo=1), "epochs", "samples_per_epoch")
        check_int("batch_size", self.batch_size, lo=1)
        check_int("sim_frames", self.sim_frames, lo=0)
        check_int("seed", self.seed, lo=0)
        check_number("lr", self.lr, 0.0, 1.0, lo_open=True)
        check_fields(self, check_positive, "walk_weight", "sim_weight")
        check_probability("sim_negative_fraction", self.sim_negative_fraction)
        check_number("distill_weight", self.distill_weight, 0.0, 10.0)
        check_pair("scale_range", self.scale_range, lo=1e-3)
        if self.sim_camera is not None and self.sim_photo is None and self.sim_frames > 0:
            from trailnav.sim.plans import GenerateConfig

            try:
                GenerateConfig(camera=self.sim_camera)
            except ConfigError as e:
                raise ConfigError(
                    f"the walk's camera cannot be simulated: {e}", path="sim_camera"
                ) from None


def check_folders(cfg: FinetuneConfig) -> None:
    """Raise :class:`ConfigError` unless ``cfg.sim_photo`` and ``cfg.camvid`` hold what they must.

    ``trailnav adapt`` calls it before labelling, so that a wrong folder costs no minutes.
    """
    if cfg.sim_photo is not None:
        root = Path(cfg.sim_photo)
        if not (root / "labels").is_dir() or not (root / "mapping.yaml").is_file():
            raise ConfigError(
                f"--sim-photo {root}: expected a trailnav generate folder (images/, labels/, "
                "mapping.yaml)"
            )
    if cfg.camvid is not None:
        root = Path(cfg.camvid)
        if not (root / "train" / "images").is_dir():
            raise ConfigError(f"--camvid {root}: expected train/images and train/labels in it")


def _sim_folder(out: Path, cfg: FinetuneConfig, progress: bool) -> Path | None:
    """The simulator's frames to mix in: ``cfg.sim_photo``, or made in ``OUT/sim``."""
    if cfg.sim_photo is not None:
        return Path(cfg.sim_photo)
    if cfg.sim_frames == 0:
        return None
    from trailnav.sim.dataset import GenerateConfig, generate

    gen = GenerateConfig(
        domain="garden",
        look="photo",
        assets="train",
        n=cfg.sim_frames,
        seed=cfg.seed,
        frames_per_scene=20,
        meadow_fraction=0.5,
        negative_fraction=cfg.sim_negative_fraction,
        off_trail_fraction=0.2,
        camera=cfg.sim_camera,
    )
    generate(gen, out / "sim", progress=progress)
    return out / "sim"


def _train_config(out: Path, cfg: FinetuneConfig, sim: Path | None, progress: bool) -> TrainConfig:
    data: list[dict[str, Any]] = [
        {
            "kind": "masks",
            "root": str(out / "images"),
            "annotations": str(out / "labels"),
            "mapping": str(out / "mapping.yaml"),
            "weight": cfg.walk_weight,
        }
    ]
    if sim is not None:
        data.append(
            {
                "kind": "masks",
                "root": str(sim / "images"),
                "annotations": str(sim / "labels"),
                "mapping": str(sim / "mapping.yaml"),
                "weight": cfg.sim_weight,
            }
        )
    if cfg.camvid is not None:
        root = Path(cfg.camvid)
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
        distill_weight=cfg.distill_weight,
        augment=dataclasses.replace(site.augment, scale_range=cfg.scale_range),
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
    check_folders(cfg)
    ts = time.perf_counter()
    sim = _sim_folder(out, cfg, progress)
    t0 = time.perf_counter()
    summary = train(_train_config(out, cfg, sim, progress), out / "train")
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
        "sim_s": round(t0 - ts, 1),
        "train_s": round(t1 - t0, 1),
        "export_s": round(t2 - t1, 1),
        "model_fp32": str(fp32.path),
        "model_int8": str(q.path),
        "int8_class_agreement": round(float(q.argmax_agreement), 4),
        "mixed_in": {
            "sim_photo": str(cfg.sim_photo) if cfg.sim_photo else None,
            "sim_frames": 0 if cfg.sim_photo else cfg.sim_frames,
            "sim_camera": None if cfg.sim_photo or not cfg.sim_frames else cfg.sim_camera,
            "camvid": str(cfg.camvid) if cfg.camvid else None,
        },
    }
