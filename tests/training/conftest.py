import numpy as np
import pytest

from trailnav.data import write_rgb
from trailnav.data.transforms import AugmentConfig
from trailnav.data.writers import write_cityscapes_pair, write_voc
from trailnav.training import DataSourceConfig, TrainConfig

H, W = 48, 64


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """A 4-image garden set with VOC path boxes and a 2-image Cityscapes tree, 64x48."""
    root = tmp_path_factory.mktemp("data")
    rng = np.random.default_rng(0)
    for i in range(4):
        img = np.zeros((H, W, 3), np.uint8)
        img[:] = (40, 150, 40)  # grass
        img[24:, 16 + i : 44 + i] = (150, 130, 100)  # trail
        img = np.clip(img + rng.integers(-10, 10, img.shape), 0, 255).astype(np.uint8)
        write_rgb(root / "garden/images" / f"g{i:03d}.png", img)
        write_voc(
            root / "garden/ann" / f"g{i:03d}.xml",
            f"g{i:03d}.png",
            W,
            H,
            [("path", 20 + i, 28, 40 + i, 48)],
        )
    for i in range(2):
        img = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
        ids = np.full((H, W), 21, np.uint8)
        ids[:12] = 23
        ids[30:] = 7
        write_cityscapes_pair(root / "city", "train", "aachen", f"000000_{i:06d}", img, ids)
    return root


def _cfg(root, **kw):
    base = dict(
        model="erfnet_pegasus_fast",
        input_height_px=32,
        input_width_px=48,
        data=(
            DataSourceConfig(
                kind="voc",
                root=str(root / "garden/images"),
                annotations=str(root / "garden/ann"),
                weight=2.0,
                use="split",
                val_first=1,
            ),
            DataSourceConfig(kind="cityscapes", root=str(root / "city"), weight=1.0),
        ),
        augment=AugmentConfig(brightness=0.1, noise_std=3.0),
        epochs=2,
        batch_size=2,
        lr=1e-3,
        early_stopping_patience=0,
        tensorboard=False,
        progress=False,
        device="cpu",
    )
    base.update(kw)
    return TrainConfig(**base)


@pytest.fixture
def make_cfg():
    """A tiny config: 48x32 crops, batch 2, 2 epochs, garden split 1 val + 3 train, city 2."""
    return _cfg
