"""Augmentation (plain OpenCV + numpy), seeded by a ``numpy.random.Generator``.

The paper's recipe: random crops to the training size, normalisation to [0, 1], horizontal flip
with p = 0.5 and rotation within +-5 degrees. For sim-to-real transfer, optional photometric
jitter: colour (hue, saturation), brightness and contrast, blur, sensor noise and JPEG artefacts.
Labels are only moved geometrically (nearest neighbour) and pixels that come from outside the
image become ignore (255).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.config import (
    check_fields,
    check_nonnegative,
    check_number,
    check_pair,
    check_probability,
)
from trailnav.data.errors import DatasetError
from trailnav.types import IGNORE

__all__ = [
    "AugmentConfig",
    "augment",
    "photometric",
    "random_crop",
    "resize_pair",
    "to_chw_float",
]

Image = npt.NDArray[np.uint8]


def _u8(x: Any) -> Image:
    """View an OpenCV result as a uint8 array (no copy)."""
    return np.asarray(x, dtype=np.uint8)


@dataclass(frozen=True)
class AugmentConfig:
    """Training augmentation. Defaults are the paper's (geometric only).

    Attributes:
        scale_range: random rescale before the crop, (min, max) factor; (1, 1) keeps the size.
        hflip_p: probability of a horizontal flip.
        rotate_deg: rotations are uniform in [-rotate_deg, rotate_deg].
        brightness: additive brightness jitter, fraction of full scale (0.2 -> +-51 levels).
        contrast: multiplicative contrast jitter (0.3 -> x in [0.7, 1.3]).
        saturation: multiplicative saturation jitter.
        hue_deg: hue shift in degrees.
        grayscale_p: probability of dropping the colour (the luminance in all three channels):
            what tells a trail from the ground beside it must not be its colour alone.
        channel_gain: per-channel gain jitter, a colour cast (0.15 -> each of R, G, B times a
            factor in [0.85, 1.15]), as a camera's white balance gives.
        blur_p: probability of a Gaussian blur with sigma in ``blur_sigma_px``.
        blur_sigma_px: (min, max) blur sigma.
        noise_std: maximum standard deviation of Gaussian noise, in levels (0-255).
        jpeg_p: probability of JPEG re-encoding with a quality in ``jpeg_quality``.
        jpeg_quality: (min, max) JPEG quality.
    """

    scale_range: tuple[float, float] = (1.0, 1.0)
    hflip_p: float = 0.5
    rotate_deg: float = 5.0
    brightness: float = 0.0
    contrast: float = 0.0
    saturation: float = 0.0
    hue_deg: float = 0.0
    grayscale_p: float = 0.0
    channel_gain: float = 0.0
    blur_p: float = 0.0
    blur_sigma_px: tuple[float, float] = (0.5, 1.5)
    noise_std: float = 0.0
    jpeg_p: float = 0.0
    jpeg_quality: tuple[int, int] = (40, 95)

    def __post_init__(self) -> None:
        check_pair("scale_range", self.scale_range, lo=1e-3)
        check_fields(self, check_probability, "hflip_p", "blur_p", "jpeg_p", "grayscale_p")
        check_number("channel_gain", self.channel_gain, 0.0, 0.5)
        check_fields(self, check_probability, "brightness", "contrast", "saturation")
        check_number("rotate_deg", self.rotate_deg, 0.0, 180.0)
        check_number("hue_deg", self.hue_deg, 0.0, 180.0)
        check_pair("blur_sigma_px", self.blur_sigma_px, lo=0.0)
        check_nonnegative("noise_std", self.noise_std)
        check_pair("jpeg_quality", self.jpeg_quality, lo=0, hi=100, integer=True)


def _check(image: Image, label: Image) -> None:
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise DatasetError(
            f"expected an RGB uint8 image (H, W, 3), got {image.shape} {image.dtype}"
        )
    if label.shape != image.shape[:2] or label.dtype != np.uint8:
        raise DatasetError(f"expected a uint8 label of shape {image.shape[:2]}, got {label.shape}")


def resize_pair(image: Image, label: Image, height: int, width: int) -> tuple[Image, Image]:
    """Resize an image (area / linear) and its label (nearest) to (height, width)."""
    if image.shape[:2] == (height, width):
        return image, label
    shrink = height * width < image.shape[0] * image.shape[1]
    img = cv2.resize(
        image, (width, height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    )
    lab = cv2.resize(label, (width, height), interpolation=cv2.INTER_NEAREST)
    return _u8(img), _u8(lab)


def random_crop(
    image: Image, label: Image, height: int, width: int, rng: np.random.Generator
) -> tuple[Image, Image]:
    """A random (height, width) window; smaller inputs are padded (image 0, label ignore)."""
    h, w = image.shape[:2]
    if h < height or w < width:
        ph, pw = max(height - h, 0), max(width - w, 0)
        image = _u8(cv2.copyMakeBorder(image, 0, ph, 0, pw, cv2.BORDER_CONSTANT, value=(0, 0, 0)))
        label = _u8(cv2.copyMakeBorder(label, 0, ph, 0, pw, cv2.BORDER_CONSTANT, value=IGNORE))
        h, w = image.shape[:2]
    y = int(rng.integers(0, h - height + 1))
    x = int(rng.integers(0, w - width + 1))
    return image[y : y + height, x : x + width], label[y : y + height, x : x + width]


def _rotate(image: Image, label: Image, angle_deg: float) -> tuple[Image, Image]:
    h, w = image.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2 - 0.5, h / 2 - 0.5), angle_deg, 1.0)  # (2, 3)
    img = cv2.warpAffine(
        image, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101
    )
    lab = cv2.warpAffine(
        label,
        m,
        (w, h),
        flags=cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=IGNORE,
    )
    return _u8(img), _u8(lab)


def photometric(image: Image, cfg: AugmentConfig, rng: np.random.Generator) -> Image:
    """Colour, cast, greyscale, contrast, blur, noise and JPEG jitter (0 turns one off)."""
    img = image
    if cfg.hue_deg > 0 or cfg.saturation > 0:
        hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV).astype(np.float32)  # H in [0, 180)
        hsv[..., 0] = (hsv[..., 0] + rng.uniform(-cfg.hue_deg, cfg.hue_deg) / 2.0) % 180.0
        hsv[..., 1] *= rng.uniform(1 - cfg.saturation, 1 + cfg.saturation)
        img = _u8(cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2RGB))
    if cfg.channel_gain > 0:
        gain = rng.uniform(1 - cfg.channel_gain, 1 + cfg.channel_gain, size=3).astype(np.float32)
        img = np.clip(img.astype(np.float32) * gain, 0, 255).astype(np.uint8)
    if cfg.grayscale_p > 0 and rng.random() < cfg.grayscale_p:
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        img = _u8(cv2.cvtColor(grey, cv2.COLOR_GRAY2RGB))
    if cfg.brightness > 0 or cfg.contrast > 0:
        a = rng.uniform(1 - cfg.contrast, 1 + cfg.contrast)
        b = rng.uniform(-cfg.brightness, cfg.brightness) * 255.0
        mean = float(img.mean())
        img = np.clip((img.astype(np.float32) - mean) * a + mean + b, 0, 255).astype(np.uint8)
    if cfg.blur_p > 0 and rng.random() < cfg.blur_p:
        sigma = rng.uniform(*cfg.blur_sigma_px)
        img = _u8(cv2.GaussianBlur(img, (0, 0), sigmaX=sigma))
    if cfg.noise_std > 0:
        std = rng.uniform(0, cfg.noise_std)
        noise = rng.normal(0.0, std, size=img.shape).astype(np.float32)
        img = np.clip(img.astype(np.float32) + noise, 0, 255).astype(np.uint8)
    if cfg.jpeg_p > 0 and rng.random() < cfg.jpeg_p:
        q = int(rng.integers(cfg.jpeg_quality[0], cfg.jpeg_quality[1] + 1))
        ok, buf = cv2.imencode(".jpg", img[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, q])
        if ok:
            img = _u8(cv2.imdecode(buf, cv2.IMREAD_COLOR))[:, :, ::-1]
    return np.ascontiguousarray(img)


def augment(
    image: Image,
    label: Image,
    size: tuple[int, int],
    cfg: AugmentConfig,
    rng: np.random.Generator,
) -> tuple[Image, Image]:
    """The training pipeline: rescale, random crop to ``size`` (H, W), flip, rotate, photometric.

    Args:
        image: RGB uint8 (H, W, 3).
        label: uint8 (H, W) class ids.
        size: output (height, width).
        cfg: what to apply.
        rng: the only source of randomness (same seed, same output).

    Returns:
        (image uint8 (h, w, 3), label uint8 (h, w)).
    """
    _check(image, label)
    height, width = size
    lo, hi = cfg.scale_range
    if (lo, hi) != (1.0, 1.0):
        s = rng.uniform(lo, hi)
        h, w = image.shape[:2]
        image, label = resize_pair(image, label, max(1, round(h * s)), max(1, round(w * s)))
    image, label = random_crop(image, label, height, width, rng)
    if rng.random() < cfg.hflip_p:
        image, label = image[:, ::-1], label[:, ::-1]
    if cfg.rotate_deg > 0:
        image, label = _rotate(image, label, rng.uniform(-cfg.rotate_deg, cfg.rotate_deg))
    image = photometric(np.ascontiguousarray(image), cfg, rng)
    return np.ascontiguousarray(image), np.ascontiguousarray(label)


def to_chw_float(image: Image) -> npt.NDArray[np.float32]:
    """RGB uint8 (H, W, 3) -> float32 (3, H, W) in [0, 1] (the network's input normalisation)."""
    return np.ascontiguousarray(image.transpose(2, 0, 1), dtype=np.float32) / np.float32(255.0)
