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

from trailnav.segmentation.backends import TorchSegmenter
from trailnav.segmentation.errors import ModelError
from trailnav.segmentation.registry import create_model

__all__ = [
    "CHECKPOINT_FORMAT",
    "WEIGHTS_FORMAT",
    "bundled_weights_path",
    "load_checkpoint",
    "load_init_weights",
    "model_from_checkpoint",
    "save_checkpoint",
    "save_weights",
    "segmenter_from_checkpoint",
]

CHECKPOINT_FORMAT = "trailnav-checkpoint-1"
WEIGHTS_FORMAT = "trailnav-weights-1"


def bundled_weights_path() -> Path:
    """The bundled model's weights for fine-tuning: ``trailnav/models/bundled_weights.pt``."""
    return Path(__file__).resolve().parents[1] / "models" / "bundled_weights.pt"


def save_weights(checkpoint: str | Path, out: str | Path) -> Path:
    """Write a checkpoint's model weights alone, in half precision (a file to start fine-tuning).

    The file holds ``format``, ``model_config`` and ``model`` (float16 tensors); it is what
    ``trailnav/models/bundled_weights.pt`` is, made from the bundled model's ``best.pt``.
    """
    state = load_checkpoint(checkpoint)
    model = {k: v.half() if v.is_floating_point() else v for k, v in state["model"].items()}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {"format": WEIGHTS_FORMAT, "model_config": state["model_config"], "model": model}, out
    )
    return out


def load_init_weights(source: str | Path, model: torch.nn.Module) -> None:
    """Load start weights into ``model``: a checkpoint, a weights file, or ``bundled``.

    Raises:
        ModelError: a missing or foreign file, or weights of another architecture.
    """
    path = bundled_weights_path() if str(source) == "bundled" else Path(source)
    if not path.is_file():
        raise ModelError(f"{path}: init weights not found (a checkpoint .pt, or 'bundled')")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for corrupt files
        raise ModelError(f"{path}: cannot read init weights ({type(err).__name__}: {err})") from err
    if not isinstance(state, dict) or state.get("format") not in (
        CHECKPOINT_FORMAT,
        WEIGHTS_FORMAT,
    ):
        raise ModelError(f"{path}: not a trailnav checkpoint or weights file")
    want = getattr(model, "config", None)
    name = state["model_config"].get("name")
    if want is not None and name != want.name:
        raise ModelError(f"{path}: holds {name!r} weights, but the config trains {want.name!r}")
    weights = {k: v.float() if v.is_floating_point() else v for k, v in state["model"].items()}
    try:
        model.load_state_dict(weights)
    except RuntimeError as err:
        raise ModelError(f"{path}: weights do not fit the model ({err})") from err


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


def segmenter_from_checkpoint(path: str | Path, device: str = "cpu") -> TorchSegmenter:
    """A :class:`TorchSegmenter` running a training checkpoint (loaded ``weights_only=True``)."""
    return TorchSegmenter(model_from_checkpoint(path), device=device)
