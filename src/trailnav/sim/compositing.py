"""Compositing of uint8 frames: warps, masked copies and weighted blends, through OpenCV.

The renderer and its layers (:mod:`~trailnav.sim.render_sky`,
:mod:`~trailnav.sim.render_objects`) put the layers of a frame together with these:
``_warp`` looks a raster up through an image -> raster homography, ``_split_rgba`` parts
colours from alpha, ``_copy_masked`` copies the pixels under a mask (dozens of times faster
than ``np.copyto`` with a broadcast mask), ``_lerp_u8`` blends two images with per-pixel
uint8 weights, optionally in place.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

__all__: list[str] = []  # internal to the renderer (Renderer and its layers)

U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)


def _copy_masked(src: U8, mask: npt.NDArray[np.bool_], dst: U8) -> None:
    """``dst[mask] = src[mask]`` for (H, W, 3) images and an (H, W) mask, in place.

    ``np.copyto(dst, src, where=mask[..., None])`` gives the same pixels, dozens of times slower
    (a broadcast boolean mask per channel).
    """
    cv2.copyTo(src, np.ascontiguousarray(mask).view(np.uint8), dst)


def _lerp_u8(a: U8, b: U8, w8: U8, out: U8 | None = None) -> U8:
    """``a * w + b * (1 - w)`` for uint8 images with weights ``w8 / 255`` (same shape).

    ``out`` (which may be ``a`` or ``b``) receives the result in place.
    """
    return cv2.add(
        cv2.multiply(a, w8, scale=1.0 / 255.0),
        cv2.multiply(b, cv2.bitwise_not(w8), scale=1.0 / 255.0),
        dst=out,
    )


def _warp(
    src: U8,
    m_inv: npt.NDArray[np.float64],
    size: tuple[int, int],
    border: float | tuple[float, ...] = 0,
    *,
    nearest: bool = False,
    dst: U8 | None = None,
) -> U8:
    """``src`` looked up at ``m_inv @ (u, v, 1)`` for every pixel of a ``size`` (w, h) image.

    Bilinear (nearest with ``nearest``, for label ids); pixels that fall outside ``src`` get
    ``border``. ``dst`` (of that size) receives the result in place.
    """
    interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    return cv2.warpPerspective(
        src,
        m_inv,
        size,
        dst=dst,
        flags=interp | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=border,
    )


def _split_rgba(rgba: U8) -> tuple[U8, U8]:
    """(H, W, 4) -> its (H, W, 3) colours and (H, W) alpha."""
    return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), cv2.extractChannel(rgba, 3)
