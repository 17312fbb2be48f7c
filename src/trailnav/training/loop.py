"""The training loop: ``train(cfg, out_dir, resume=False)``.

Cross-entropy with ignore index 255, Adam with weight decay, optional polynomial learning-rate
decay, per-class IoU / mIoU / validation loss every epoch, early stopping, TensorBoard scalars,
atomic checkpoints (``last.pt`` every epoch, ``best.pt`` on improvement) that hold model,
optimiser, scheduler, AMP scaler and RNG state so ``resume=True`` continues exactly where the
run stopped, the resolved config (``config.yaml``), ``history.json`` and ``loss.png``.

Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in DistributedDataParallel
(NCCL on CUDA, gloo on CPU); every process draws its shard of the same epoch sample, validation
statistics are summed over processes, and only rank 0 writes files.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
import yaml
from torch import nn
from torch.utils.data import DataLoader

from trailnav.config import to_dict
from trailnav.data.errors import DatasetError
from trailnav.segmentation.errors import ModelError
from trailnav.segmentation.registry import create_model
from trailnav.training.checkpoint import load_checkpoint, load_init_weights, save_checkpoint
from trailnav.training.config import TrainConfig
from trailnav.training.datasets import build_datasets
from trailnav.training.metrics import ConfusionMatrix, json_text, metrics_from_confusion
from trailnav.training.plots import plot_losses
from trailnav.training.samples import EpochSampler, TrainItems, ValItems
from trailnav.types import CLASS_NAMES, IGNORE

__all__ = ["train"]

log = logging.getLogger(__name__)

NUM_CLASSES = len(CLASS_NAMES)


def _ce_sum(logits: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, int]:
    """Summed cross-entropy over labelled pixels and their count (an all-ignore batch: 0, 0)."""
    loss = F.cross_entropy(logits.float(), target, ignore_index=IGNORE, reduction="sum")
    return loss, int((target != IGNORE).sum())


def _distill_sum(logits: torch.Tensor, teacher: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Summed KL(teacher || model) over the ignore pixels of ``target`` (natural log)."""
    mask = (target == IGNORE).unsqueeze(1)  # (B, 1, H, W)
    log_p = F.log_softmax(logits.float(), dim=1)
    log_q = F.log_softmax(teacher.float(), dim=1)
    kl = (log_q.exp() * (log_q - log_p)).sum(dim=1, keepdim=True)
    return (kl * mask).sum()


def _device(cfg: TrainConfig, local_rank: int) -> torch.device:
    if cfg.device == "cpu" or (cfg.device == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise RuntimeError("device: cuda was asked for but CUDA is not available")
    return torch.device("cuda", local_rank)


def _rng_state() -> dict[str, Any]:
    state: dict[str, Any] = {"torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _improved(metric: str, value: float, best: float | None) -> bool:
    if not math.isfinite(value):
        return False
    if best is None:
        return True
    return value < best if metric == "val_loss" else value > best


def train(
    cfg: TrainConfig,
    out_dir: str | Path,
    resume: bool = False,
    *,
    base_dir: str | Path | None = None,
    stop_after_epochs: int | None = None,
) -> dict[str, Any]:
    """Train a segmentation model; the core of ``trailnav train --config FILE``.

    Args:
        cfg: the run's configuration.
        out_dir: where checkpoints, ``config.yaml``, ``history.json``, ``loss.png`` and
            TensorBoard logs go.
        resume: continue from ``out_dir/last.pt`` (model, optimiser, scheduler, RNG, history).
        base_dir: relative dataset paths are taken from here (the config file's folder).
        stop_after_epochs: end this call after that many epochs (continue with ``resume``),
            e.g. to fit a time slot; the schedule still follows ``cfg.epochs``.

    Returns:
        A summary: epochs run, best epoch and metric, last metrics, checkpoint paths, time.

    Example:
        >>> from trailnav.training import default_config, train  # doctest: +SKIP
        >>> train(default_config(data=...), "runs/cg")  # doctest: +SKIP
    """
    out = Path(out_dir)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    device = _device(cfg, local_rank)
    distributed = world > 1
    own_group = distributed and not dist.is_initialized()
    if own_group:
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    is_main = rank == 0
    start = time.monotonic()

    train_set, val_set = build_datasets(cfg, Path(base_dir) if base_dir else None)
    torch.manual_seed(cfg.seed)
    size = (cfg.input_height_px, cfg.input_width_px)
    extra = {"pretrained": True} if cfg.pretrained else {}
    model = create_model(cfg.model, num_classes=NUM_CLASSES, input_size=size, **extra)
    teacher: nn.Module | None = None
    if cfg.init and cfg.distill_weight > 0:
        teacher = create_model(cfg.model, num_classes=NUM_CLASSES, input_size=size)
        load_init_weights(cfg.init, teacher)
        teacher.to(device).eval().requires_grad_(False)
    if cfg.init and not resume:
        load_init_weights(cfg.init, model)
    model.to(device)
    net: nn.Module = model
    if distributed:
        net = nn.parallel.DistributedDataParallel(
            model, device_ids=[local_rank] if device.type == "cuda" else None
        )
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    epochs = cfg.epochs

    def poly(epoch: int) -> float:
        return (1.0 - epoch / epochs) ** 0.9 if cfg.lr_schedule == "poly" else 1.0

    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, poly)
    use_amp = cfg.amp and device.type == "cuda"
    scaler = torch.amp.GradScaler("cuda", enabled=use_amp)

    history: list[dict[str, Any]] = []
    best: float | None = None
    best_epoch, bad_epochs, first_epoch = -1, 0, 0
    if resume:
        state = load_checkpoint(out / "last.pt", map_location=device)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        scaler.load_state_dict(state["scaler"])
        history = list(state["history"])
        es = state["early_stopping"]
        best, best_epoch, bad_epochs = es["best"], es["best_epoch"], es["bad_epochs"]
        first_epoch = int(state["epoch"]) + 1
        _set_rng_state(state["rng"])
        if is_main:
            _repair_best(out, state, best_epoch)

    n_draws = cfg.samples_per_epoch or len(train_set)
    sampler = EpochSampler(train_set, n_draws, cfg.seed, rank, world)
    loader = DataLoader(
        TrainItems(train_set, cfg),
        batch_size=cfg.batch_size,
        sampler=sampler,
        num_workers=cfg.num_workers,
        drop_last=False,
        pin_memory=device.type == "cuda",
        persistent_workers=False,
    )
    val_loader = None
    if val_set is not None:
        val_idx = list(range(rank, len(val_set), world))
        val_loader = DataLoader(
            torch.utils.data.Subset(ValItems(val_set, cfg), val_idx),
            batch_size=cfg.batch_size,
            shuffle=False,
            num_workers=cfg.num_workers,
        )

    writer = None
    if is_main:
        out.mkdir(parents=True, exist_ok=True)
        for tmp in sorted(out.glob(".*.pt.*.tmp")):  # a checkpoint write that was killed
            log.warning("%s: removing an unfinished checkpoint write of an earlier run", tmp)
            tmp.unlink(missing_ok=True)
        (out / "config.yaml").write_text(yaml.safe_dump(_plain(to_dict(cfg)), sort_keys=False))
        if cfg.tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            writer = SummaryWriter(str(out / "tensorboard"))

    stopped_early = False
    try:
        for epoch in range(first_epoch, epochs):
            if bad_epochs >= cfg.early_stopping_patience > 0:
                stopped_early = True
                break
            if stop_after_epochs is not None and epoch - first_epoch >= stop_after_epochs:
                break
            sampler.set_epoch(epoch)
            net.train()
            loss_sum, pix = 0.0, 0
            batches = _progress(loader, cfg.progress and is_main, f"epoch {epoch + 1}/{epochs}")
            for images, labels in batches:
                images = images.to(device, non_blocking=True)
                labels = labels.to(device, non_blocking=True)
                optimizer.zero_grad(set_to_none=True)
                with (
                    torch.autocast("cuda", enabled=use_amp) if use_amp else contextlib.nullcontext()
                ):
                    logits = net(images)  # (B, C, H, W)
                loss_s, n = _ce_sum(logits, labels)
                loss = loss_s / max(n, 1)
                if teacher is not None:
                    with torch.no_grad():
                        soft = teacher(images)
                    kl = _distill_sum(logits, soft, labels) / labels.numel()
                    loss = loss + cfg.distill_weight * kl
                scaler.scale(loss).backward()
                scaler.step(optimizer)
                scaler.update()
                loss_sum += float(loss_s.detach())
                pix += n
                if hasattr(batches, "set_postfix"):
                    batches.set_postfix(loss=f"{float(loss.detach()):.4f}")
            scheduler.step()
            stats = torch.tensor([loss_sum, float(pix)], dtype=torch.float64)
            record: dict[str, Any] = {"epoch": epoch + 1, "lr": optimizer.param_groups[0]["lr"]}
            if distributed:
                dist.all_reduce(stats)
            if float(stats[1]) == 0:
                raise DatasetError(
                    f"epoch {epoch + 1}: none of the {n_draws} training samples drawn has a "
                    "labelled pixel (every label is ignore, 255), so there is nothing to learn; "
                    "check the labels and the mapping of the training sources"
                )
            record["train_loss"] = float(stats[0]) / float(stats[1])
            if val_loader is not None:
                record.update(
                    _validate(model, val_loader, device, use_amp, distributed)
                )  # no DDP sync
            metric_name = cfg.early_stopping_metric
            value = record.get(
                metric_name, record["train_loss"] if metric_name == "val_loss" else 0
            )
            # without a validation set there is nothing to select on: best.pt is the last epoch
            if val_loader is None or _improved(metric_name, float(value), best):
                best, best_epoch, bad_epochs = float(value), epoch + 1, 0
                is_best = True
            else:
                bad_epochs += 1
                is_best = False
            history.append(record)
            if is_main:
                state = {
                    "epoch": epoch,
                    "model_name": cfg.model,
                    "model_config": model.config.to_dict(),
                    "model": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "scheduler": scheduler.state_dict(),
                    "scaler": scaler.state_dict(),
                    "rng": _rng_state(),
                    "history": history,
                    "early_stopping": {
                        "best": best,
                        "best_epoch": best_epoch,
                        "bad_epochs": bad_epochs,
                    },
                    "config": _plain(to_dict(cfg)),
                }
                # best.pt first: a run killed between the two writes resumes from the older
                # last.pt and redoes this epoch, so best.pt never lags behind what last.pt says.
                if is_best:
                    save_checkpoint(state, out / "best.pt")
                save_checkpoint(state, out / "last.pt")
                (out / "history.json").write_text(json_text(history))
                plot_losses({"run": history}, out / "loss.png")
                if writer is not None:
                    for k, v in record.items():
                        if k != "epoch" and isinstance(v, float):
                            writer.add_scalar(k.replace("iou_", "iou/"), v, epoch + 1)
                    writer.flush()
    finally:
        if writer is not None:
            writer.close()
        if own_group:
            dist.destroy_process_group()
    return {
        "out_dir": str(out),
        "epochs_run": len(history) - first_epoch,  # in this call
        "epochs_total": len(history),
        "best_epoch": best_epoch,
        "best_" + cfg.early_stopping_metric: best,
        "last": history[-1] if history else {},
        "stopped_early": stopped_early,
        "checkpoint": str(out / "last.pt"),
        "best_checkpoint": str(out / "best.pt") if (out / "best.pt").is_file() else None,
        "time_s": time.monotonic() - start,
        "world_size": world,
    }


def _repair_best(out: Path, state: dict[str, Any], best_epoch: int) -> None:
    """Make ``best.pt`` hold the epoch ``last.pt`` names as best, where it can.

    A run killed after writing ``last.pt`` and before ``best.pt`` (the order in which older
    trailnav versions write them; this one writes ``best.pt`` first) leaves ``best.pt`` an
    epoch behind; when the best epoch is ``last.pt``'s own, it is rewritten from it. Otherwise
    the mismatch is logged.
    """
    path = out / "best.pt"
    have = None
    if path.is_file():
        try:
            have = int(load_checkpoint(path)["epoch"]) + 1
        except ModelError as err:
            log.warning("%s: unreadable (%s)", path, err)
    if have == best_epoch or best_epoch < 1:
        return
    if int(state["epoch"]) + 1 == best_epoch:
        log.warning(
            "%s holds epoch %s, but the best epoch is %d (a run killed between the two "
            "checkpoint writes): rewriting it from last.pt",
            path,
            have,
            best_epoch,
        )
        save_checkpoint(state, path)
    else:
        log.warning(
            "%s holds epoch %s, but last.pt names epoch %d as the best; that epoch's weights "
            "are lost",
            path,
            have,
            best_epoch,
        )


@torch.no_grad()
def _validate(
    net: nn.Module,
    loader: DataLoader[tuple[torch.Tensor, torch.Tensor]],
    device: torch.device,
    use_amp: bool,
    distributed: bool,
) -> dict[str, float]:
    net.eval()
    cm = ConfusionMatrix(NUM_CLASSES)
    loss_sum, pix = 0.0, 0
    for images, labels in loader:
        images, labels = images.to(device), labels.to(device)
        with torch.autocast("cuda", enabled=use_amp) if use_amp else contextlib.nullcontext():
            logits = net(images)
        loss_s, n = _ce_sum(logits, labels)
        loss_sum += float(loss_s)
        pix += n
        cm.update(logits.argmax(1).cpu().numpy(), labels.cpu().numpy())
    matrix = torch.from_numpy(cm.matrix.astype(np.float64))
    stats = torch.tensor([loss_sum, float(pix)], dtype=torch.float64)
    if distributed:
        dist.all_reduce(matrix)
        dist.all_reduce(stats)
    if float(stats[1]) == 0:
        raise DatasetError(
            "validation: none of the validation images has a labelled pixel (every label is "
            "ignore, 255), so no epoch can be scored; check the labels and the mapping of the "
            "sources with use: val"
        )
    m = metrics_from_confusion(matrix.numpy().astype(np.int64))
    out = {"val_loss": float(stats[0] / stats[1])}
    out["miou"] = m.miou
    out["pixel_accuracy"] = m.pixel_accuracy
    for name, v in zip(m.class_names, m.iou, strict=True):
        out[f"iou_{name}"] = v
    return out


def _progress(loader: Any, enabled: bool, desc: str) -> Any:
    if not enabled:
        return loader
    from tqdm import tqdm

    return tqdm(loader, desc=desc, leave=False, dynamic_ncols=True)


def _plain(x: Any) -> Any:
    """Tuples -> lists, recursively (for YAML and weights_only checkpoints)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    return x
