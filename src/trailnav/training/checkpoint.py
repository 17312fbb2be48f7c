"""Checkpoints: written atomically, loaded with ``torch.load(weights_only=True)``.

A checkpoint is a dict of tensors and plain data only (no pickled code)::

    format, epoch, model_name, model_config, model, optimizer, scheduler, scaler,
    rng (torch / cuda states), history, early_stopping, config
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from trailnav.segmentation.errors import ModelError
from trailnav.segmentation.registry import create_model

__all__ = ["CHECKPOINT_FORMAT", "load_checkpoint", "model_from_checkpoint", "save_checkpoint"]

CHECKPOINT_FORMAT = "trailnav-checkpoint-1"


def save_checkpoint(state: dict[str, Any], path: str | Path) -> Path:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder + os.replace)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save({"format": CHECKPOINT_FORMAT, **state}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint with ``weights_only=True``.

    Raises:
        ModelError: missing, truncated or foreign file.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: checkpoint not found")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:  # torch raises many types for corrupt files
        raise ModelError(
            f"{path}: cannot read checkpoint ({type(err).__name__}: {err}); "
            "expected a trailnav checkpoint (truncated or another program's file?)"
        ) from err
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ModelError(f"{path}: not a trailnav checkpoint (expected format {CHECKPOINT_FORMAT})")
    return state


def model_from_checkpoint(path: str | Path, map_location: str = "cpu") -> torch.nn.Module:
    """Rebuild the model of a checkpoint with its weights, in eval mode."""
    state = load_checkpoint(path, map_location)
    cfg = dict(state["model_config"])
    name = cfg.pop("name")
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()}
    model = create_model(name, **kwargs)
    model.load_state_dict(state["model"])
    return model.eval()
