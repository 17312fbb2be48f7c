"""The renderer's sky layers: the sky gradient and clouds, the panorama, the distant tree line.

Pixels whose ray rises above the horizon (or meets the ground too far away) are sky. With a
panorama (the ``photo`` look) they are looked up in it by ray direction, and its distant
scenery is labelled untraversable (``_panorama``); otherwise the distant tree line, if the scene
has one, covers the bottom of the sky (``_backdrop_mask``, ``_draw_backdrop``) and the rest is a
gradient from the horizon to the zenith with a tiled cloud layer on a plane high above
(``_sky``). :class:`_SkyLayer` holds these methods of
:class:`~trailnav.sim.renderer.Renderer`, which inherits them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.sim import photo as ph
from trailnav.sim import textures as tx
from trailnav.sim.compositing import _copy_masked, _lerp_u8, _warp
from trailnav.sim.config import RenderConfig
from trailnav.sim.scene import Scene

__all__: list[str] = []  # internal to the renderer

U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)
F32 = npt.NDArray[Any]  # float32 images
F64 = npt.NDArray[Any]  # float64 arrays


def _plane_homography(cam: Camera, z_m: float) -> F64:
    """Homography (3, 3) from body-frame points (x, y) on the plane z = z_m to pixels."""
    c = cam.position_body
    m = np.array([[1.0, 0.0, -c[0]], [0.0, 1.0, -c[1]], [0.0, 0.0, z_m - c[2]]])
    return cam.K @ cam.rotation.T @ m


class _SkyLayer:
    """The sky, panorama and tree-line methods of :class:`~trailnav.sim.renderer.Renderer`.

    A mixin: the attributes below are the renderer's, set in its ``__init__``, as are the two
    methods declared for type checking.
    """

    scene: Scene
    cfg: RenderConfig
    _u: F32
    _v: F32
    _lo_step: int
    _lo_u: F32
    _lo_invnorm: F32
    _bd_idx: npt.NDArray[np.int64]
    _cloud_lut_arr: U8 | None

    if TYPE_CHECKING:

        def _camera_world_xy(
            self, cam: Camera, pose: tuple[float, float, float]
        ) -> tuple[float, float]: ...

        def _filled_img(self, name: str) -> U8: ...

    # --------------------------------------------------------------------------- backdrop
    def _backdrop_mask(
        self,
        cam: Camera,
        pose: tuple[float, float, float],
        abc: tuple[float, float, float],
        n_max: int,
        sky_mask: npt.NDArray[np.bool_],
    ) -> npt.NDArray[np.bool_]:
        """Pixels of the distant tree line (per column: from its top row down to the horizon)."""
        bd = self.scene.backdrop
        assert bd is not None
        a, b, c = abc
        rot = cam.rotation
        # azimuth of each column at the horizon (rays with zero body z)
        v_h = -(c + a * self._u) / b
        xn = (self._u - cam.cx) / cam.fx
        yn = (v_h - cam.cy) / cam.fy
        dx = rot[0, 0] * xn + rot[0, 1] * yn + rot[0, 2]
        dy = rot[1, 0] * xn + rot[1, 1] * yn + rot[1, 2]
        az = (np.arctan2(dy, dx) + pose[2]) % (2.0 * math.pi)
        n = len(bd.heights_m)
        idx = (az * (n / (2.0 * math.pi))).astype(np.int64) % n
        self._bd_idx = idx
        tan_e = bd.heights_m[idx] / bd.distance_m  # tangent of the tree line's elevation
        # body-z of the ray (u, v) = a u + b v + c; elevation tangent = that / |d_xy|
        norm_xy = np.hypot(dx, dy)
        v_top = (tan_e * norm_xy - c - a * self._u) / b
        return (self._v[:n_max, None] >= v_top[None, :]) & sky_mask

    def _draw_backdrop(self, img: U8, n_max: int, mask: npt.NDArray[np.bool_]) -> None:
        bd = self.scene.backdrop
        look = self.scene.look
        assert bd is not None and bd.colours is not None and look is not None
        rows = np.flatnonzero(mask.any(1))
        if rows.size == 0:
            return
        r0, r1 = int(rows[0]), int(rows[-1]) + 1  # the band the tree line covers
        col = bd.colours[self._bd_idx]  # (W, 3)
        hz = 1.0 - math.exp(-bd.distance_m / (2.0 * self.scene.cfg.haze_distance_m))
        col = col.astype(np.float32) * (1.0 - hz) + np.asarray(look.haze_rgb, np.float32) * hz
        # foliage texture indexed by azimuth bin and row (turns with the camera)
        tex = tx.tileable_noise(256, 40, 3, seed=5)
        fol = tex[np.arange(r0, r1)[:, None] % 256, (self._bd_idx * 3)[None, :] % 256]
        shade = (0.65 + 0.6 * fol)[..., None]
        strip = np.clip(col[None, :, :] * shade, 0, 255).astype(np.uint8)
        _copy_masked(strip, mask[r0:r1], img[r0:r1])

    # --------------------------------------------------------------------------- sky
    def _panorama(
        self, cam: Camera, pose: tuple[float, float, float], n_max: int, rgb: bool
    ) -> tuple[npt.NDArray[np.bool_], U8 | None]:
        """The scene's panorama over rows [0, n_max): (sky mask, RGB or None), by ray direction."""
        name = self.scene.panorama
        assert name is not None
        pano = ph.panorama(name)
        rot = cam.rotation
        xn = ((self._u - cam.cx) / cam.fx)[None, :]
        yn = ((self._v[:n_max] - cam.cy) / cam.fy)[:, None]
        dx = rot[0, 0] * xn + rot[0, 1] * yn + rot[0, 2]  # (n_max, W): body-frame ray
        dy = rot[1, 0] * xn + rot[1, 1] * yn + rot[1, 2]
        dz = rot[2, 0] * xn + rot[2, 1] * yn + rot[2, 2]
        az = np.arctan2(dy, dx) + pose[2]
        el = np.arctan2(dz, np.hypot(dx, dy))
        hp, wp = pano.sky.shape
        mx = ((-az / (2.0 * math.pi)) % 1.0 * wp).astype(np.float32)
        my = np.clip((1.0 - el / (0.5 * math.pi)) * hp, 0.0, hp - 1.0).astype(np.float32)
        sky = cv2.remap(
            pano.sky.view(np.uint8), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_WRAP
        ).astype(bool)
        if not rgb:
            return sky, None
        img = cv2.remap(pano.rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        look = self.scene.look
        assert look is not None
        # the camera's exposure: the scene's light, and sometimes a sky that blows out
        boost = 1.0 + 0.6 * ((self.scene.seed * 0.6180339887) % 1.0)
        gain = np.asarray(look.white_balance, np.float32) * np.float32(look.gain * boost)
        return sky, np.clip(img.astype(np.float32) * gain, 0, 255).astype(np.uint8)

    def _sky(
        self,
        img: U8,
        cam: Camera,
        t_bw: F64,
        pose: tuple[float, float, float],
        n_max: int,
        mask: npt.NDArray[np.bool_],
        abc: tuple[float, float, float],
    ) -> None:
        look = self.scene.look
        assert look is not None
        w = self.cfg.width_px
        a, b, c = abc
        # gradient: smooth, so computed on a coarse grid and resized
        step = self._lo_step
        nlo = max(math.ceil(n_max / step), 1)
        sin_lo = (
            a * self._lo_u[None, :] + b * (np.arange(nlo) * step + (step - 1) / 2.0)[:, None] + c
        ) * self._lo_invnorm[:nlo]
        t_lo = np.sqrt(np.clip(sin_lo * (1.0 / 0.7), 0.0, 1.0)).astype(np.float32)[..., None]
        hor = np.asarray(look.sky_horizon_rgb, np.float32)
        zen = np.asarray(look.sky_zenith_rgb, np.float32)
        grad_lo = np.clip(hor + t_lo * (zen - hor), 0, 255).astype(np.uint8)
        sky = cv2.resize(grad_lo, (w, nlo * step), interpolation=cv2.INTER_LINEAR)[:n_max]
        # cloud layer on a plane high above, pre-tiled
        cam_w = self._camera_world_xy(cam, pose)
        hc = _plane_homography(cam, look.cloud_height_m) @ t_bw
        m = look.clouds.map_from_world(*cam_w) @ np.linalg.inv(hc)
        dens = _warp(look.clouds.image, m, (w, n_max))
        # cloud weight: a LUT on the density (cover threshold) times a fade near the horizon
        k8 = cv2.LUT(dens, self._cloud_lut(look.cloud_cover))
        fade_lo = np.clip(sin_lo * 12.0, 0.0, 1.0) * 255.0
        fade8 = cv2.resize(
            fade_lo.astype(np.uint8), (w, nlo * step), interpolation=cv2.INTER_LINEAR
        )[:n_max]
        k8 = cv2.multiply(k8, fade8, scale=1.0 / 255.0)
        sky = _lerp_u8(self._cloud_img()[:n_max], sky, cv2.cvtColor(k8, cv2.COLOR_GRAY2RGB))
        _copy_masked(sky, mask, img[:n_max])

    def _cloud_lut(self, cover: float) -> U8:
        if self._cloud_lut_arr is None:
            d = np.arange(256, dtype=np.float64) / 255.0
            self._cloud_lut_arr = (np.clip((d - (1.0 - cover)) * 3.0, 0.0, 1.0) * 255).astype(
                np.uint8
            )
        return self._cloud_lut_arr

    def _cloud_img(self) -> U8:
        return self._filled_img("cloud_rgb")
