"""Fixtures shared across test folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="session")
def tiny_onnx_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real ONNX segmenter (erfnet_pegasus_fast, untrained weights) for 160x120 inputs."""
    torch = pytest.importorskip("torch")
    from trailnav.segmentation import create_model
    from trailnav.segmentation.export import export_onnx

    torch.manual_seed(0)
    net = create_model("erfnet_pegasus_fast", num_classes=3).eval()
    path = tmp_path_factory.mktemp("model") / "model.onnx"
    export_onnx(net, path, input_size=(120, 160))
    return path


@pytest.fixture(scope="session")
def garden_frames() -> list[np.ndarray]:
    """Eight consecutive 320x240 RGB frames rendered along a garden trail."""
    from trailnav.sim.frames import trail_images

    return trail_images(8, (320, 240))


SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def camvid_root() -> Path:
    """CamVid (the SegNet tutorial copy) beside the checkout: ``../shared/data/camvid``.

    It cannot ship with trailnav (research-only terms); the development machines and CI have
    it there. Elsewhere the tests that need it are skipped with this reason.
    """
    root = SHARED_DATA / "camvid"
    if not (root / "train" / "images").is_dir():
        pytest.skip(f"CamVid not found at {root} (it is not redistributable)")
    return root
