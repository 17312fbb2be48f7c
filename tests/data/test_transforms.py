import numpy as np
import pytest

from trailnav.data import AugmentConfig, DatasetError, augment, photometric, to_chw_float
from trailnav.data.transforms import random_crop
from trailnav.types import IGNORE

H, W = 48, 64


def _pair():
    rng = np.random.default_rng(3)
    label = rng.integers(0, 3, (H, W)).astype(np.uint8)
    # image encodes the label exactly: red channel = 80 * class, green = column, blue = row
    image = np.zeros((H, W, 3), np.uint8)
    image[..., 0] = label * 80
    image[..., 1] = np.arange(W)[None, :]
    image[..., 2] = np.arange(H)[:, None]
    return image, label


def test_reproducible():
    image, label = _pair()
    cfg = AugmentConfig(
        brightness=0.2,
        contrast=0.2,
        hue_deg=10,
        saturation=0.2,
        blur_p=0.5,
        noise_std=5,
        jpeg_p=0.5,
    )
    a = augment(image, label, (32, 48), cfg, np.random.default_rng(7))
    b = augment(image, label, (32, 48), cfg, np.random.default_rng(7))
    c = augment(image, label, (32, 48), cfg, np.random.default_rng(8))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    assert a[0].shape == (32, 48, 3) and a[1].shape == (32, 48)


def test_crop_and_flip_keep_image_and_label_aligned():
    image, label = _pair()
    cfg = AugmentConfig(rotate_deg=0.0, hflip_p=0.5)
    flips = 0
    for seed in range(20):
        img, lab = augment(image, label, (24, 32), cfg, np.random.default_rng(seed))
        np.testing.assert_array_equal(img[..., 0], lab * 80)
        flips += int(img[0, 0, 1] > img[0, -1, 1])
    assert 3 <= flips <= 17  # p = 0.5


def test_rotation_nearest_labels_and_ignore_outside():
    image, label = _pair()
    cfg = AugmentConfig(rotate_deg=5.0, hflip_p=0.0)
    ignored = 0
    for seed in range(10):
        _, lab = augment(image, label, (H, W), cfg, np.random.default_rng(seed))
        assert set(np.unique(lab)) <= {0, 1, 2, IGNORE}  # nearest neighbour: no blends
        ignored += int((lab == IGNORE).sum())
    assert ignored > 0  # corners come from outside the image


def test_small_inputs_are_padded_with_ignore():
    image, label = _pair()
    img, lab = random_crop(image, label, 64, 80, np.random.default_rng(0))
    assert img.shape == (64, 80, 3) and (lab[H:] == IGNORE).all() and (lab[:, W:] == IGNORE).all()


def test_photometric_changes_image_only():
    image, _ = _pair()
    cfg = AugmentConfig(brightness=0.3, noise_std=10)
    out = photometric(image, cfg, np.random.default_rng(0))
    assert out.shape == image.shape and out.dtype == np.uint8
    assert not np.array_equal(out, image)
    assert np.array_equal(photometric(image, AugmentConfig(), np.random.default_rng(0)), image)


def test_greyscale_and_colour_cast():
    image, _ = _pair()
    grey = photometric(image, AugmentConfig(grayscale_p=1.0), np.random.default_rng(0))
    assert (grey[..., 0] == grey[..., 1]).all() and (grey[..., 1] == grey[..., 2]).all()
    flat = np.full((8, 8, 3), 100, np.uint8)
    cast = photometric(flat, AugmentConfig(channel_gain=0.2), np.random.default_rng(1))
    gains = cast[0, 0].astype(float) / 100.0
    assert np.all(np.abs(gains - 1.0) <= 0.2 + 0.01) and len(set(cast[0, 0].tolist())) > 1
    with pytest.raises(Exception, match="channel_gain"):
        AugmentConfig(channel_gain=0.9)
    with pytest.raises(Exception, match="grayscale_p"):
        AugmentConfig(grayscale_p=1.5)


def test_normalise():
    x = to_chw_float(np.full((2, 3, 3), 255, np.uint8))
    assert x.shape == (3, 2, 3) and x.dtype == np.float32 and float(x.max()) == 1.0


def test_exception():
    with pytest.raises(DatasetError, match="RGB uint8"):
        augment(
            np.zeros((4, 4), np.uint8),
            np.zeros((4, 4), np.uint8),
            (4, 4),
            AugmentConfig(),
            np.random.default_rng(0),
        )
