"""Training / validation loss curves like the paper's Fig. (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["plot_losses"]


def plot_losses(runs: Mapping[str, Sequence[Mapping[str, Any]]], path: str | Path) -> Path:
    """Plot training (solid) and validation (dashed) loss per epoch of one or more runs.

    Args:
        runs: run name (e.g. "C", "G", "CG") -> its history (dicts with ``epoch``,
            ``train_loss`` and optionally ``val_loss``).
        path: output image (PNG).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    for i, (name, hist) in enumerate(runs.items()):
        color = f"C{i}"
        ep = [h["epoch"] for h in hist]
        ax.plot(ep, [h["train_loss"] for h in hist], color=color, label=f"{name} train")
        val = [(h["epoch"], h["val_loss"]) for h in hist if "val_loss" in h]
        if val:
            ax.plot(*zip(*val, strict=True), color=color, ls="--", label=f"{name} validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("cross-entropy loss")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
