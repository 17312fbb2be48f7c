"""Training configuration: frozen dataclasses that YAML fills (trailnav.config.load_yaml).

Two presets: :func:`paper_config` is the paper's recipe (Adam, lr 1e-5, batch 8, 150 epochs,
L2 regularisation, early stopping; flip + rotation, random crops); :func:`default_config` is
trailnav's default, which trains faster and transfers better: the ERFNet reference's lr 5e-4
with a polynomial decay, weight decay 1e-4, random rescaling and photometric jitter for
sim-to-real. YAML versions live in ``training/configs/``.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

from trailnav.config import (
    check_bool,
    check_choice,
    check_fields,
    check_instance,
    check_int,
    check_nonnegative,
    check_number,
    check_positive,
    check_str,
)
from trailnav.data.transforms import AugmentConfig
from trailnav.errors import ConfigError

__all__ = [
    "DataSourceConfig",
    "TrainConfig",
    "default_config",
    "paper_config",
]

SourceKind = Literal["cityscapes", "voc", "coco", "yolo", "masks", "labelme"]
SourceUse = Literal["train", "val", "split"]


@dataclass(frozen=True)
class DataSourceConfig:
    """One dataset used for training and/or validation.

    Attributes:
        kind: ``cityscapes`` (root = the Cityscapes root), ``voc`` / ``coco`` / ``yolo`` (root =
            the image folder, annotations = XML folder / JSON file / txt folder), ``masks``
            (root = images, annotations = masks, mapping = the YAML mapping file or a shipped
            mapping's name such as ``camvid``), ``labelme`` (root = images, annotations = the
            LabelMe JSON folder, default the image folder).
        root: see ``kind``.
        annotations: see ``kind``.
        split: Cityscapes split folder.
        mapping: mask mapping YAML (``masks`` only).
        names: YOLO class names by index (else classes.txt / obj.names / data.yaml).
        weight: sampling weight of this set against the others (the paper: garden 2, city 1).
        use: ``train``, ``val``, or ``split``: the first ``val_first`` items validate and the
            rest train (the paper's garden split, first 100 images).
        val_first: see ``use``.
        skip_bad: report and skip bad files instead of stopping.
        pre_scale: images (and labels) of this set are resized by this factor before
            augmentation, e.g. 0.25 for 2048x1024 Cityscapes frames with a 320x240 model.
    """

    kind: SourceKind
    root: str
    annotations: str = ""
    split: str = "train"
    mapping: str = ""
    names: tuple[str, ...] = ()
    weight: float = 1.0
    use: SourceUse = "train"
    val_first: int = 0
    skip_bad: bool = False
    pre_scale: float = 1.0

    def __post_init__(self) -> None:
        check_choice("kind", self.kind, typing.get_args(SourceKind))
        check_str("root", self.root, nonempty=True)
        check_fields(self, check_str, "annotations", "split", "mapping")
        if self.kind in ("voc", "coco", "yolo", "masks") and not self.annotations:
            raise ConfigError(f"a {self.kind} dataset needs its annotations", path="annotations")
        if self.kind == "masks" and not self.mapping:
            raise ConfigError("a masks dataset needs its mapping", path="mapping")
        if not (isinstance(self.names, tuple) and all(isinstance(n, str) for n in self.names)):
            raise ConfigError(f"expected a list of class names, got {self.names!r}", path="names")
        check_positive("weight", self.weight)
        check_choice("use", self.use, typing.get_args(SourceUse))
        check_int("val_first", self.val_first, lo=0)
        check_bool("skip_bad", self.skip_bad)
        check_positive("pre_scale", self.pre_scale)


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on; saved next to its checkpoints.

    Attributes:
        model: registry name (``erfnet``, ``erfnet_pegasus``, ``erfnet_pegasus_lite``,
            ``efficientnet_lite0_fpn``, ``efficientnet_lite1_fpn``, ``efficientnet_lite2_fpn``,
            ...: ``trailnav.segmentation.list_models()``).
        pretrained: start the encoder from ImageNet weights (models that have them: the
            ``efficientnet_lite*_fpn``; an error for the ERFNets).
        init: start from these weights instead: a checkpoint (``best.pt``), a weights file,
            or ``bundled`` (the bundled model's weights, to adapt it to a site).
        distill_weight: with ``init``, keep what those weights knew where the labels say
            nothing: the KL divergence from the ``init`` model's softmax (a frozen copy, on
            the same augmented batch) to the model's, summed over the batch's ignore pixels
            and divided by all its pixels, is added to the cross-entropy with this weight
            (0: off; at most 10). Each step costs about a third more.
        input_height_px, input_width_px: training crop = model input size (multiples of 8).
        data: the datasets.
        augment: training augmentation.
        epochs: maximum number of epochs.
        batch_size: images per optimiser step (per process under torchrun).
        samples_per_epoch: draws per epoch; 0 = the number of training items.
        lr: Adam learning rate.
        weight_decay: L2 regularisation (Adam's weight_decay).
        lr_schedule: ``poly`` (lr * (1 - epoch / epochs) ** 0.9, the ERFNet reference) or
            ``constant``.
        early_stopping_patience: stop after this many epochs without improvement; 0 = off.
        early_stopping_metric: ``val_loss`` (lower is better) or ``miou`` (higher is better).
        seed: seeds model init, sampling and augmentation.
        num_workers: DataLoader worker processes.
        device: ``auto`` (CUDA when available), ``cpu`` or ``cuda``.
        amp: mixed precision (CUDA only; ignored on CPU).
        tensorboard: write TensorBoard scalars under ``out_dir/tensorboard``.
        progress: show a progress bar.
    """

    model: str = "erfnet_pegasus"
    pretrained: bool = False
    init: str = ""
    distill_weight: float = 0.0
    input_height_px: int = 240
    input_width_px: int = 320
    data: tuple[DataSourceConfig, ...] = ()
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    epochs: int = 150
    batch_size: int = 8
    samples_per_epoch: int = 0
    lr: float = 5e-4
    weight_decay: float = 1e-4
    lr_schedule: Literal["poly", "constant"] = "poly"
    early_stopping_patience: int = 20
    early_stopping_metric: Literal["val_loss", "miou"] = "miou"
    seed: int = 0
    num_workers: int = 0
    device: Literal["auto", "cpu", "cuda"] = "auto"
    amp: bool = True
    tensorboard: bool = True
    progress: bool = True

    def __post_init__(self) -> None:
        check_str("model", self.model, nonempty=True)
        check_str("init", self.init)
        for name in ("input_height_px", "input_width_px"):
            check_int(name, getattr(self, name), lo=8)
            if getattr(self, name) % 8:
                raise ConfigError(
                    f"expected a multiple of 8 (three stride-2 stages), got {getattr(self, name)}",
                    path=name,
                )
        if not isinstance(self.data, tuple):
            raise ConfigError(f"expected a list of datasets, got {self.data!r}", path="data")
        for i, src in enumerate(self.data):
            check_instance(f"data[{i}]", src, DataSourceConfig)
        check_instance("augment", self.augment, AugmentConfig)
        check_fields(self, lambda n, v: check_int(n, v, lo=1), "epochs", "batch_size")
        check_fields(
            self,
            lambda n, v: check_int(n, v, lo=0),
            "samples_per_epoch",
            "early_stopping_patience",
            "seed",
            "num_workers",
        )
        check_nonnegative("lr", self.lr)
        check_nonnegative("weight_decay", self.weight_decay)
        check_number("distill_weight", self.distill_weight, 0.0, 10.0)
        if self.distill_weight > 0 and not self.init:
            raise ConfigError(
                f"distill_weight {self.distill_weight!r} keeps what the init weights knew; "
                "name them in init (e.g. bundled)",
                path="distill_weight",
            )
        check_choice("lr_schedule", self.lr_schedule, ("poly", "constant"))
        check_choice("early_stopping_metric", self.early_stopping_metric, ("val_loss", "miou"))
        check_choice("device", self.device, ("auto", "cpu", "cuda"))
        check_fields(self, check_bool, "pretrained", "amp", "tensorboard", "progress")


def paper_config(**overrides: Any) -> TrainConfig:
    """The paper's recipe at 640x480 (Sec. IV-C): lr 1e-5, batch 8, 150 epochs, early stopping.

    The paper gives no weight-decay value or patience: 1e-4 (the ERFNet reference's) and 10
    epochs of validation loss are used.
    """
    base = TrainConfig(
        input_height_px=480,
        input_width_px=640,
        augment=AugmentConfig(hflip_p=0.5, rotate_deg=5.0),
        epochs=150,
        batch_size=8,
        lr=1e-5,
        weight_decay=1e-4,
        lr_schedule="constant",
        early_stopping_patience=10,
        early_stopping_metric="val_loss",
    )
    return dataclasses.replace(base, **overrides)


def default_config(**overrides: Any) -> TrainConfig:
    """The default recipe: lr 5e-4 with poly decay, rescale + photometric jitter, 320x240."""
    base = TrainConfig(
        augment=AugmentConfig(
            scale_range=(0.5, 1.25),
            hflip_p=0.5,
            rotate_deg=5.0,
            brightness=0.2,
            contrast=0.3,
            saturation=0.3,
            hue_deg=8.0,
            blur_p=0.3,
            noise_std=6.0,
            jpeg_p=0.3,
        )
    )
    return dataclasses.replace(base, **overrides)
