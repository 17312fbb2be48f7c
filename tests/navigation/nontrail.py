"""Class maps and confidence maps of frames that are not trails, as a segmenter would give them.

Each builder returns ``(class_map, confidence)`` for one frame of a sequence (``rng`` varies the
frame). The confidence is the maximum softmax probability of a 3-class segmenter: near 1/3 where
it cannot tell the classes apart (noise), near 1 where it is sure.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from trailnav.camera import Camera
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE

Frame = tuple[np.ndarray, np.ndarray]
W, H = 640, 480


def _sky(m: np.ndarray, cam: Camera) -> None:
    hv = cam.horizon_v()
    if hv > 0:
        m[: int(np.ceil(hv))] = SKY


def _conf(rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    """A smooth confidence map in [lo, hi] (segmenters' confidences vary in patches)."""
    c = cv2.resize(rng.uniform(lo, hi, (12, 16)).astype(np.float32), (W, H))
    return np.asarray(c, np.float32)


def noise(cam: Camera, rng: np.random.Generator) -> Frame:
    """Sensor noise or a lens cap with light leaks: class blobs of a few pixels, low margin."""
    small = rng.integers(0, 3, (H // 8, W // 8)).astype(np.uint8)
    m = cv2.resize(small, (W, H), interpolation=cv2.INTER_NEAREST)
    return m, _conf(rng, 0.36, 0.55)


def wall(cam: Camera, rng: np.random.Generator) -> Frame:
    """A wall or a hedge filling the view: everything untraversable, confidently."""
    return np.full((H, W), UNTRAVERSABLE, np.uint8), _conf(rng, 0.85, 0.99)


def field_untraversable(cam: Camera, rng: np.random.Generator) -> Frame:
    """A meadow with no path, segmented right: untraversable below the horizon, sky above."""
    m = np.full((H, W), UNTRAVERSABLE, np.uint8)
    _sky(m, cam)
    return m, _conf(rng, 0.8, 0.99)


def field_traversable(cam: Camera, rng: np.random.Generator) -> Frame:
    """A meadow (or a floor) called traversable: all of the ground, with ragged far edges."""
    m = np.full((H, W), TRAVERSABLE, np.uint8)
    _sky(m, cam)
    hv = int(np.ceil(cam.horizon_v()))
    # Bushes and tree trunks standing in the far field, a few grass tufts nearer.
    for _ in range(6):
        u = int(rng.integers(0, W))
        v = int(rng.integers(hv, hv + 60))
        cv2.ellipse(
            m,
            (u, v),
            (int(rng.integers(10, 40)), int(rng.integers(5, 25))),
            0,
            0,
            360,
            UNTRAVERSABLE,
            -1,
        )
    return m, _conf(rng, 0.7, 0.95)


def corridor(cam: Camera, rng: np.random.Generator, width_m: float = 4.0) -> Frame:
    """An indoor hallway: floor ``width_m`` wide ending at a wall, walls and ceiling beside it.

    The floor is confidently traversable (a polished floor looks like paving).
    """
    c = cam.scaled_to(W, H)
    m = np.full((H, W), UNTRAVERSABLE, np.uint8)  # walls, ceiling: no sky indoors
    yaw = rng.uniform(-0.15, 0.15)
    xs = np.linspace(0.05 + c.forward_offset_m, 8.0, 200)
    yc = np.tan(yaw) * xs + rng.uniform(-0.2, 0.2)
    ul, okl = c.ground_to_pixel(xs, yc + width_m / 2)
    ur, okr = c.ground_to_pixel(xs, yc - width_m / 2)
    ok = okl & okr
    poly = np.concatenate([ul[ok], ur[ok][::-1]])
    cv2.fillPoly(m, [np.round(poly * 16).astype(np.int32)], TRAVERSABLE, shift=4)
    return m, _conf(rng, 0.8, 0.97)


def corridor_uncertain(cam: Camera, rng: np.random.Generator) -> Frame:
    """A corridor of trail width as a garden-trained model sees it indoors: low margins."""
    m, _ = corridor(cam, rng, width_m=1.6)
    return m, _conf(rng, 0.38, 0.6)


def blobs(cam: Camera, rng: np.random.Generator) -> Frame:
    """Random traversable blobs (puddles of light, patches of bare ground) on untraversable."""
    m = np.full((H, W), UNTRAVERSABLE, np.uint8)
    _sky(m, cam)
    hv = int(np.ceil(cam.horizon_v()))
    conf = _conf(rng, 0.6, 0.9)
    for _ in range(int(rng.integers(3, 9))):
        u, v = int(rng.integers(0, W)), int(rng.integers(hv, H))
        axes = (int(rng.integers(15, 120)), int(rng.integers(8, 60)))
        cv2.ellipse(m, (u, v), axes, float(rng.uniform(0, 180)), 0, 360, TRAVERSABLE, -1)
    return m, conf


NON_TRAIL: dict[str, Callable[[Camera, np.random.Generator], Frame]] = {
    "noise": noise,
    "wall": wall,
    "field_untraversable": field_untraversable,
    "field_traversable": field_traversable,
    "corridor": corridor,
    "corridor_uncertain": corridor_uncertain,
    "blobs": blobs,
}
