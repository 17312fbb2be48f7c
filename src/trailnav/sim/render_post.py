"""The camera's own effects in the renderer: the trot's disturbance, motion blur, exposure, noise.

:func:`trot_disturbance` moves the camera with the gait (:meth:`Renderer.camera_at
<trailnav.sim.renderer.Renderer.camera_at>`); :class:`_PostLayer` holds the post-processing
methods of :class:`~trailnav.sim.renderer.Renderer`, which inherits them: motion blur along
the image's rows at speed, an exposure gain and sensor noise drawn per frame from a hash of the
scene seed and the frame time (reproducible, and cheap: the noise is a shifted window of two
precomputed tiles).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError
from trailnav.sim.config import RenderConfig, TrotConfig
from trailnav.sim.scene import Scene

__all__ = ["trot_disturbance"]

U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)


def trot_disturbance(
    t_s: float, speed_m_s: float, cfg: TrotConfig | None = None
) -> tuple[float, float, float]:
    """Camera disturbance of the trot at time ``t_s`` and forward speed ``speed_m_s``.

    Bob and pitch oscillate at the gait frequency (one bob per diagonal footfall), roll at half
    of it (left and right diagonal pairs alternate); all amplitudes are proportional to the
    speed (capped at ``cfg.max_speed_m_s``), so a standing robot is still.

    Returns:
        ``(dz_m, dpitch_rad, droll_rad)``.
    """
    cfg = cfg or TrotConfig()
    if not (math.isfinite(t_s) and math.isfinite(speed_m_s)):
        raise SimError(
            f"trot_disturbance: t_s and speed_m_s must be finite, got {t_s}, {speed_m_s}"
        )
    v = min(abs(speed_m_s), cfg.max_speed_m_s)
    ph = 2.0 * math.pi * cfg.frequency_hz * t_s
    dz = cfg.bob_m_per_m_s * v * math.sin(ph)
    dpitch = math.radians(cfg.pitch_deg_per_m_s) * v * math.sin(ph + 0.5 * math.pi)
    droll = math.radians(cfg.roll_deg_per_m_s) * v * math.sin(0.5 * ph)
    return dz, dpitch, droll


class _PostLayer:
    """The post-processing methods of :class:`~trailnav.sim.renderer.Renderer`.

    A mixin: the attributes below are the renderer's, set in its ``__init__``.
    """

    scene: Scene
    cfg: RenderConfig
    trot: TrotConfig
    _noise: tuple[U8, U8] | None

    def _post(self, img: U8, t_s: float, speed_m_s: float) -> U8:
        w, h = self.cfg.width_px, self.cfg.height_px
        # per-frame randomness from a hash of (seed, time): reproducible and cheap
        hsh = _mix64(self.scene.seed * 0x9E3779B97F4A7C15 + round(t_s * 1e6))
        if self.trot.motion_blur:
            k = round(
                self.trot.blur_px_per_m_s * min(abs(speed_m_s), self.trot.max_speed_m_s) * w / 640.0
            )
            if k >= 2:
                img = cv2.blur(img, (max(k // 3, 1), k))
        if self.cfg.exposure_jitter > 0:
            u = ((hsh >> 40) & 0xFFFFFF) / float(0xFFFFFF)  # uniform in [0, 1]
            g = min(max(1.0 + self.cfg.exposure_jitter * 1.7 * (2.0 * u - 1.0), 0.5), 1.5)
            img = cv2.convertScaleAbs(img, alpha=g)
        if self.cfg.noise_std > 0:
            pos, neg = self._noise_tiles()
            oy, ox = hsh % h, (hsh >> 20) % w
            img = cv2.add(img, pos[oy : oy + h, ox : ox + w])
            img = cv2.subtract(img, neg[oy : oy + h, ox : ox + w])
        return img

    def _noise_tiles(self) -> tuple[U8, U8]:
        if self._noise is None:
            w, h = self.cfg.width_px, self.cfg.height_px
            rng = np.random.default_rng([self.scene.seed, 0xA015E])
            n = rng.standard_normal((2 * h, 2 * w, 3), dtype=np.float32) * self.cfg.noise_std
            self._noise = (
                np.clip(np.round(n), 0, 255).astype(np.uint8),
                np.clip(np.round(-n), 0, 255).astype(np.uint8),
            )
        return self._noise


def _mix64(x: int) -> int:
    """SplitMix64 finaliser: a well-mixed 64-bit hash of an integer."""
    x &= 0xFFFFFFFFFFFFFFFF
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    return x ^ (x >> 31)
