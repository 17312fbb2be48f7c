"""Reading images and label PNGs with errors that name the file and say what was expected."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.data.errors import DatasetError

__all__ = [
    "IMAGE_EXTENSIONS",
    "image_label_paths",
    "read_label",
    "read_rgb",
    "read_spread",
    "write_label",
    "write_rgb",
]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


def image_label_paths(images: Path, labels: Path, suffix: str) -> list[tuple[Path, Path]]:
    """(image, ``labels/<image stem><suffix>``) for every image in ``images``, by name.

    The label files need not exist (the caller decides what a missing one means); a missing
    folder raises :class:`DatasetError` naming it.
    """
    for d in (images, labels):
        if not d.is_dir():
            raise DatasetError(f"{d}: folder not found")
    return [
        (img, labels / f"{img.stem}{suffix}")
        for img in sorted(images.iterdir())
        if img.suffix.lower() in IMAGE_EXTENSIONS
    ]


def read_spread(folder: Path, n: int) -> list[npt.NDArray[np.uint8]]:
    """``n`` RGB images evenly spread over those under ``folder`` (all, when fewer).

    In name order: e.g. the calibration frames of an int8 model.

    Raises:
        DatasetError: ``folder`` is missing or holds no image.
    """
    if not folder.is_dir():
        raise DatasetError(f"{folder}: folder not found")
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower() in IMAGE_EXTENSIONS)
    if not files:
        raise DatasetError(f"{folder}: no images found")
    pick = np.unique(np.linspace(0, len(files) - 1, min(n, len(files))).round().astype(int))
    return [read_rgb(files[i]) for i in pick]


def _read_bytes(path: Path, what: str) -> npt.NDArray[np.uint8]:
    try:
        data = path.read_bytes()
    except FileNotFoundError as err:
        raise DatasetError(f"{path}: {what} file not found") from err
    except OSError as err:
        raise DatasetError(f"{path}: cannot read {what} file ({err.strerror})") from err
    if not data:
        raise DatasetError(f"{path}: {what} file is empty")
    return np.frombuffer(data, dtype=np.uint8)


def read_rgb(path: str | Path) -> npt.NDArray[np.uint8]:
    """Read an image file as RGB uint8 (H, W, 3).

    Raises:
        DatasetError: the file is missing, empty or not a decodable image.
    """
    path = Path(path)
    buf = _read_bytes(path, "image")
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(
            f"{path}: cannot decode image; expected a PNG/JPEG file (truncated or not an image?)"
        )
    return np.ascontiguousarray(img[:, :, ::-1])  # BGR -> RGB, (H, W, 3)


def _is_palette_png(buf: npt.NDArray[np.uint8]) -> bool:
    """A PNG whose IHDR colour type is 3 (palette): its pixels are indices, i.e. ids."""
    return bool(buf.size > 25 and buf[:8].tobytes() == b"\x89PNG\r\n\x1a\n" and buf[25] == 3)


def _read_palette_indices(path: Path, buf: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    import io

    from PIL import Image  # matplotlib's dependency; OpenCV expands palettes to colours

    try:
        with Image.open(io.BytesIO(buf.tobytes())) as im:
            if im.mode != "P":
                raise DatasetError(f"{path}: expected a palette PNG, PIL reads mode {im.mode}")
            return np.ascontiguousarray(np.asarray(im, dtype=np.uint8))
    except (OSError, ValueError) as err:
        raise DatasetError(f"{path}: cannot decode this palette PNG ({err})") from err


def read_label(path: str | Path, *, color: bool = False) -> npt.NDArray[np.uint8]:
    """Read a label PNG without any conversion.

    Palette PNGs (Pascal VOC's ``SegmentationClass``, LabelMe and CVAT exports) hold ids as
    palette indices: they are read as those ids, or, with ``color``, as the palette's colours.

    Args:
        path: the label file.
        color: expect a 3-channel colour-coded label (returned as RGB (H, W, 3)); otherwise a
            single-channel 8-bit id image (H, W) is required.

    Raises:
        DatasetError: missing or undecodable file, or the wrong number of channels / bit depth.
    """
    path = Path(path)
    buf = _read_bytes(path, "label")
    if not color and _is_palette_png(buf):
        return _read_palette_indices(path, buf)
    lab = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if lab is None:
        raise DatasetError(f"{path}: cannot decode label image; expected a PNG of class ids")
    if lab.dtype != np.uint8:
        raise DatasetError(
            f"{path}: label image has dtype {lab.dtype}; expected 8-bit ids "
            "(a 16-bit instance-id image?)"
        )
    if color:
        if lab.ndim != 3 or lab.shape[2] < 3:
            raise DatasetError(f"{path}: expected a 3-channel colour label, got shape {lab.shape}")
        return np.ascontiguousarray(lab[:, :, 2::-1])  # BGR(A) -> RGB
    if lab.ndim == 3:
        if lab.shape[2] >= 3 and not (
            np.array_equal(lab[:, :, 0], lab[:, :, 1])
            and np.array_equal(lab[:, :, 0], lab[:, :, 2])
        ):
            raise DatasetError(
                f"{path}: label image has {lab.shape[2]} channels; expected a single-channel "
                "PNG of ids (is this a colour-coded label, not an id image?)"
            )
        lab = lab[:, :, 0]
    return np.ascontiguousarray(lab)


def write_rgb(path: str | Path, image: npt.NDArray[np.uint8]) -> None:
    """Write an RGB uint8 image (format from the extension)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.ascontiguousarray(image[:, :, ::-1])):
        raise DatasetError(f"{path}: cannot write image")


def write_label(path: str | Path, label: npt.NDArray[np.uint8]) -> None:
    """Write a single-channel uint8 label PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.ascontiguousarray(label.astype(np.uint8))):
        raise DatasetError(f"{path}: cannot write label")
