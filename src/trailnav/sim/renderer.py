"""Render what the robot's camera sees in a :class:`~trailnav.sim.scene.Scene`.

The ground is a plane, so the ground raster reaches the image through one homography
(``cv2.warpPerspective``: bilinear for colours and for the anti-aliased trail mask, whose
>= 128 threshold gives the labels, so the RGB trail edge and the label edge coincide to a
fraction of a raster cell). Pixels whose ray rises above the horizon, or meets the ground more
than about 1000 camera heights away, are sky. Standing objects are textured quads drawn far to
near through their own homographies; one warped alpha mask decides both their colour pixels and
their labels. Sky: a gradient plus a tiled cloud layer on a plane 800 m up.

Depth convention: ``depth_m`` is the distance along the optical axis (the z of the point in the
camera's optical frame, as a depth camera reports it); sky pixels are ``inf``.

:class:`Renderer` draws the ground here; it inherits the sky layers (sky, clouds, panorama,
distant tree line) from :mod:`~trailnav.sim.render_sky`, the standing objects from
:mod:`~trailnav.sim.render_objects` and the camera's own effects (the trot, motion blur,
exposure, sensor noise) from :mod:`~trailnav.sim.render_post`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import CameraConfig
from trailnav.errors import SimError
from trailnav.sim.compositing import _copy_masked, _lerp_u8, _split_rgba, _warp
from trailnav.sim.config import RenderConfig, TrotConfig
from trailnav.sim.raster import CITYSCAPES_IDS, CITYSCAPES_TO_CLASS
from trailnav.sim.render_objects import _ObjectLayer
from trailnav.sim.render_post import _PostLayer, trot_disturbance
from trailnav.sim.render_sky import _SkyLayer
from trailnav.sim.scene import Scene
from trailnav.sim.textures import TiledTexture
from trailnav.types import SKY, UNTRAVERSABLE

__all__ = ["Rendered", "Renderer"]

U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)
F32 = npt.NDArray[Any]  # float32 images
F64 = npt.NDArray[Any]  # float64 arrays

_HAZE_START_M = 2.0  # aerial haze starts this far from the camera
_SKY_RANGE_H = 1000.0  # ground farther than this many camera heights counts as sky


@dataclass(frozen=True, eq=False)
class Rendered:
    """One rendered frame.

    Attributes:
        image: (H, W, 3) uint8 RGB, or None when not asked for.
        labels: (H, W) uint8 classes 0 traversable, 1 untraversable, 2 sky.
        depth_m: (H, W) float32 distance along the optical axis (inf for sky), or None.
        camera: the disturbed camera (body frame) that took the frame.
        pose_xy_yaw: the robot's world pose.
        t_s: the frame time.
        cityscapes_ids: (H, W) uint8 Cityscapes labelIds (city domain, when asked), or None.
    """

    image: U8 | None
    labels: U8
    depth_m: F32 | None
    camera: Camera
    pose_xy_yaw: tuple[float, float, float]
    t_s: float
    cityscapes_ids: U8 | None = None


def _body_from_world(pose: tuple[float, float, float]) -> F64:
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, -(c * x + s * y)], [-s, c, s * x - c * y], [0.0, 0.0, 1.0]])


def _tile_map(origin_xy: tuple[float, float], m_px: float) -> F64:
    """World (x, y) -> tile pixel (col, row), with the tile origin at ``origin_xy``."""
    ox, oy = origin_xy
    return np.array([[1.0 / m_px, 0.0, -ox / m_px], [0.0, -1.0 / m_px, oy / m_px], [0, 0, 1.0]])


class Renderer(_SkyLayer, _ObjectLayer, _PostLayer):
    """Renders frames of one scene through one camera.

    Args:
        scene: the world.
        camera: the robot's camera (body frame, undisturbed); scaled to the render size.
        render_cfg: image size, noise, what to render by default.
        trot_cfg: gait disturbance and motion blur.

    Example:
        >>> from trailnav.sim import Trail, TrailConfig, build_scene
        >>> trail = Trail(TrailConfig(length_m=20.0), seed=1)
        >>> r = Renderer(build_scene(trail, seed=1, rgb=False), Camera.from_config(CameraConfig()),
        ...              RenderConfig(width_px=160, height_px=120))
        >>> frame = r.render(trail.start_pose(), t_s=0.0, speed_m_s=0.5, rgb=False)
        >>> int(frame.labels[-1, 80])  # the trail straight ahead
        0
    """

    def __init__(
        self,
        scene: Scene,
        camera: Camera | None = None,
        render_cfg: RenderConfig | None = None,
        trot_cfg: TrotConfig | None = None,
    ) -> None:
        self.scene = scene
        self.cfg = render_cfg or RenderConfig()
        self.trot = trot_cfg or TrotConfig()
        camera = camera or Camera.from_config(CameraConfig())
        self.camera = camera.scaled_to(self.cfg.width_px, self.cfg.height_px)
        w, h = self.cfg.width_px, self.cfg.height_px
        cam = self.camera
        self._u = np.arange(w, dtype=np.float32)
        self._v = np.arange(h, dtype=np.float32)
        xn = (self._u - cam.cx) / cam.fx
        yn = (self._v - cam.cy) / cam.fy
        self._invnorm = (1.0 / np.sqrt(xn[None, :] ** 2 + yn[:, None] ** 2 + 1.0)).astype(
            np.float32
        )  # (H, W): 1 / |ray| for rays with optical z = 1
        step = next(s for s in (8, 4, 2, 1) if w % s == 0 and h % s == 0)
        self._lo_step = step
        self._lo_u = (np.arange(w // step) * step + (step - 1) / 2.0).astype(np.float32)
        self._lo_v = (np.arange(h // step) * step + (step - 1) / 2.0).astype(np.float32)
        self._lo_invnorm = 1.0 / np.sqrt(
            ((self._lo_u - cam.cx) / cam.fx)[None, :] ** 2
            + ((self._lo_v - cam.cy) / cam.fy)[:, None] ** 2
            + 1.0
        ).astype(np.float32)
        occ = scene.occluders
        self._occ_xy = np.array([[o.x_m, o.y_m] for o in occ], np.float64).reshape(-1, 2)
        self._occ_w = np.array([o.width_m for o in occ], np.float64)
        self._occ_hw = 0.5 * self._occ_w
        self._occ_h = np.array([o.height_m for o in occ], np.float64)
        self._occ_base = np.array([o.base_z_m for o in occ], np.float64)
        wall = [0.0 if o.wall_yaw_rad is None else o.wall_yaw_rad for o in occ]
        self._occ_is_wall = np.array([o.wall_yaw_rad is not None for o in occ], bool)
        self._occ_wall_cos = np.cos(np.array(wall, np.float64))
        self._occ_wall_sin = np.sin(np.array(wall, np.float64))
        self._occ_sh = np.array([o.sprite_shape[0] for o in occ], np.float64)
        self._occ_sw = np.array([o.sprite_shape[1] for o in occ], np.float64)
        self._tan_half_fov = math.tan(min(math.atan2(w / 2.0, cam.fx) + math.radians(12), 1.5))
        self._rgba: dict[int, U8] = {}
        self._uv: tuple[F32, F32] | None = None
        self._bd_idx: npt.NDArray[np.int64] = np.zeros(w, np.int64)
        self._occ_r = 0.5 * self._occ_w + self._occ_h
        self._grey128 = np.full((h, w), 128, np.uint8)
        self._filled: dict[str, U8] = {}  # frame-sized images of one colour, by name
        self._cloud_lut_arr: U8 | None = None
        self._noise: tuple[U8, U8] | None = None
        self._s_hint: float | None = None
        self._cs_lut = CITYSCAPES_TO_CLASS.copy()

    # --------------------------------------------------------------------------- camera
    def camera_at(self, t_s: float, speed_m_s: float) -> Camera:
        """The camera moved by the trot disturbance at time ``t_s`` and speed."""
        dz, dp, dr = trot_disturbance(t_s, speed_m_s, self.trot)
        c = self.camera
        return c.with_pose(
            height_m=c.height_m + dz, pitch_rad=c.pitch_rad + dp, roll_rad=c.roll_rad + dr
        )

    # --------------------------------------------------------------------------- render
    def render(
        self,
        pose_xy_yaw: tuple[float, float, float],
        t_s: float = 0.0,
        speed_m_s: float = 0.0,
        rgb: bool | None = None,
        depth: bool | None = None,
        cityscapes_ids: bool = False,
    ) -> Rendered:
        """Render the frame seen from a robot pose.

        Args:
            pose_xy_yaw: robot body pose in the world (x east, y north, yaw CCW from east).
            t_s: time (drives the trot phase and the per-frame noise, reproducibly).
            speed_m_s: forward speed (trot amplitudes and motion blur grow with it).
            rgb: render the colour image (default: ``RenderConfig.rgb``).
            depth: render the depth map (default: ``RenderConfig.depth``).
            cityscapes_ids: also return Cityscapes labelIds (city domain only).

        Returns:
            A :class:`Rendered` frame.

        Raises:
            SimError: for a non-finite pose, time or speed, RGB from a label-only scene, or
                labelIds from the garden.
        """
        try:
            pose = tuple(float(v) for v in pose_xy_yaw)
        except (TypeError, ValueError) as err:
            raise SimError(
                f"Renderer.render.pose_xy_yaw: expected (x, y, yaw), got {pose_xy_yaw!r}"
            ) from err
        if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
            raise SimError(
                f"Renderer.render.pose_xy_yaw: expected three finite numbers, got {pose_xy_yaw!r}"
            )
        if not math.isfinite(t_s):
            raise SimError(f"Renderer.render.t_s: expected a finite time, got {t_s!r}")
        if not math.isfinite(speed_m_s):
            raise SimError(f"Renderer.render.speed_m_s: expected a finite speed, got {speed_m_s!r}")
        pose3 = (pose[0], pose[1], pose[2])
        want_rgb = self.cfg.rgb if rgb is None else rgb
        want_depth = self.cfg.depth if depth is None else depth
        sc = self.scene
        if want_rgb and not sc.has_rgb:
            raise SimError(
                "Renderer.render.rgb: the scene was built with rgb=False (labels only); "
                "build it with build_scene(..., rgb=True)"
            )
        if cityscapes_ids and sc.ground_ids is None:
            raise SimError(
                "Renderer.render.cityscapes_ids: Cityscapes labelIds exist only in the city "
                "domain (SceneConfig.domain='city')"
            )
        w, h = self.cfg.width_px, self.cfg.height_px
        cam = self.camera_at(t_s, speed_m_s)
        t_bw = _body_from_world(pose3)
        hg = cam.ground_homography() @ t_bw  # world -> image
        hg_inv = np.linalg.inv(hg)
        m_raster = sc.raster_from_world() @ hg_inv  # image -> raster

        # ---- ground labels
        ids: U8 | None = None
        ground: U8 | None = None
        if want_rgb:
            # garden: RGBA raster whose alpha is the trail mask, one warp for colours and labels
            assert sc.ground_rgb is not None and sc.look is not None
            ground = _warp(sc.ground_rgb, m_raster, (w, h), (*sc.look.border_rgb, 0.0))
        if sc.ground_trav is not None:
            if ground is not None:
                ground, trav = _split_rgba(ground)
            else:
                trav = _warp(sc.ground_trav, m_raster, (w, h))
            _, labels = cv2.threshold(trav, 127, 1, cv2.THRESH_BINARY_INV)
        else:
            assert sc.ground_ids is not None
            terrain = CITYSCAPES_IDS["terrain"]
            ids = _warp(sc.ground_ids, m_raster, (w, h), terrain, nearest=True)
            labels = cv2.LUT(ids, self._cs_lut)

        # ---- horizon: rows above it per column are sky
        r = cam.rotation
        a = float(r[2, 0] / cam.fx)
        b = float(r[2, 1] / cam.fy)
        c = float(r[2, 2] - a * cam.cx - b * cam.cy)  # ray body-z = a u + b v + c (optical z 1)
        eps = 1.0 / _SKY_RANGE_H
        # sky where a u + b v + c > -eps |ray| ~ -eps (b < 0: the threshold row per column)
        v_thr = (-eps - c - a * self._u) / b
        n_sky = np.clip(np.ceil(v_thr), 0, h).astype(np.int64)
        n_max = int(n_sky.max())
        sky_mask: npt.NDArray[np.bool_] | None = None
        tree_mask: npt.NDArray[np.bool_] | None = None
        above: npt.NDArray[np.bool_] | None = None
        pano_rgb: U8 | None = None
        if n_max > 0:
            sky_mask = self._v[:n_max, None] < n_sky[None, :]
            if sc.panorama is not None:
                above = sky_mask.copy()
                pano_sky, pano_rgb = self._panorama(cam, pose3, n_max, want_rgb)
                tree_mask = sky_mask & ~pano_sky
                sky_mask &= pano_sky
                labels[:n_max][tree_mask] = UNTRAVERSABLE
                tree_mask = None  # drawn with the sky, from the panorama
            elif sc.backdrop is not None:
                tree_mask = self._backdrop_mask(cam, pose3, (a, b, c), n_max, sky_mask)
                sky_mask &= ~tree_mask
                labels[:n_max][tree_mask] = UNTRAVERSABLE
                if ids is not None:
                    ids[:n_max][tree_mask] = CITYSCAPES_IDS["vegetation"]
            labels[:n_max][sky_mask] = SKY
            if ids is not None:
                ids[:n_max][sky_mask] = CITYSCAPES_IDS["sky"]

        image: U8 | None = None
        depth_m: F32 | None = None
        if want_depth:
            if self._uv is None:
                uu0, vv0 = np.meshgrid(self._u, self._v)
                self._uv = (uu0, vv0)
            uu, vv = self._uv
            dz = a * uu + b * vv + np.float32(c)  # float32 (H, W)
            with np.errstate(divide="ignore"):
                depth_m = np.float32(cam.height_m) / -dz
            depth_m[dz >= -1e-9] = np.inf
            if sky_mask is not None:
                depth_m[:n_max][sky_mask] = np.inf
            if tree_mask is not None and sc.backdrop is not None:
                # optical-axis depth of the point at horizontal distance D along each ray
                rot = cam.rotation
                xn = ((self._u - cam.cx) / cam.fx)[None, :]
                yn = ((self._v[:n_max] - cam.cy) / cam.fy)[:, None]
                dx = rot[0, 0] * xn + rot[0, 1] * yn + rot[0, 2]
                dy = rot[1, 0] * xn + rot[1, 1] * yn + rot[1, 2]
                dd = (sc.backdrop.distance_m / np.hypot(dx, dy)).astype(np.float32)
                depth_m[:n_max][tree_mask] = dd[tree_mask]
        if ground is not None:
            image = self._ground_rgb(ground, cam, pose3, hg_inv, labels, (a, b, c))
            if above is not None and pano_rgb is not None:
                _copy_masked(pano_rgb, above, image[:n_max])
            elif sky_mask is not None:
                self._sky(image, cam, t_bw, pose3, n_max, sky_mask, (a, b, c))
            if tree_mask is not None:
                self._draw_backdrop(image, n_max, tree_mask)

        # ---- standing objects, far to near
        self._draw_occluders(cam, pose3, labels, image, depth_m, ids)

        if image is not None:
            image = self._post(image, t_s, speed_m_s)
        return Rendered(
            image, labels, depth_m, cam, pose3, float(t_s), ids if cityscapes_ids else None
        )

    # --------------------------------------------------------------------------- ground
    def _ground_rgb(
        self,
        img: U8,
        cam: Camera,
        pose: tuple[float, float, float],
        hg_inv: F64,
        labels: U8,
        abc: tuple[float, float, float],
    ) -> U8:
        sc = self.scene
        look = sc.look
        assert look is not None
        w, h = self.cfg.width_px, self.cfg.height_px
        step = self._lo_step
        # low-resolution geometry: distance -> haze weight and detail fade
        a, b, c = abc
        lo_dz = a * self._lo_u[None, :] + b * self._lo_v[:, None] + c
        ground = lo_dz < -1e-9
        depth_lo = np.where(ground, cam.height_m / np.where(ground, -lo_dz, 1.0), 1e9)
        if self.cfg.detail:
            pyramid = self._section_detail(pose)
            reach = min(self.cfg.detail_range_m, pyramid[-1].coverage_m - 0.5)
            rows = np.flatnonzero((depth_lo < reach).any(1))
            if rows.size:
                v0 = max(int(rows[0]) * step - step, 0)
                cam_w = self._camera_world_xy(cam, pose)
                shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, v0], [0.0, 0.0, 1.0]])
                m_img = hg_inv @ shift  # ROI pixel -> world
                # per band of rows, the pyramid level whose texels match the pixel footprint
                near = np.where(ground, depth_lo, np.inf).min(1)[v0 // step :]
                far = np.where(ground, np.minimum(depth_lo, reach), 0.0).max(1)
                far = far[v0 // step :] / self._lo_invnorm.min() + cam.forward_offset_m
                foot = near / cam.fx  # metres per pixel across the row, roughly
                lvl = np.floor(np.log2(np.maximum(foot, 1e-9) / (1.5 * pyramid[0].m_px)))
                cov = np.array([t.coverage_m for t in pyramid])
                lvl_cov = np.searchsorted(cov, far)  # coarse enough to cover the band
                lvl = np.clip(np.maximum(lvl, lvl_cov), 0, len(pyramid) - 1).astype(np.int64)
                pair = np.empty((h - v0, w, 4), np.uint8)
                i = 0
                while i < len(lvl):
                    j = i
                    while j + 1 < len(lvl) and lvl[j + 1] == lvl[i]:
                        j += 1
                    r0 = i * step
                    r1 = h - v0 if j == len(lvl) - 1 else (j + 1) * step
                    tex = pyramid[int(lvl[i])]
                    band = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, r0], [0.0, 0.0, 1.0]])
                    _warp(
                        tex.image,
                        tex.map_from_world(*cam_w) @ m_img @ band,
                        (w, r1 - r0),
                        (128, 128, 128, 128),
                        dst=pair[r0:r1],  # in place: no band-sized copy
                    )
                    i = j + 1
                det_t, det = cv2.extractChannel(pair, 0), cv2.extractChannel(pair, 1)
                cv2.copyTo(det_t, (labels[v0:] == 0).view(np.uint8), det)
                # img *= det / 128 (the pyramid's coarser levels carry less contrast)
                roi = img[v0:]
                cv2.multiply(roi, cv2.cvtColor(det, cv2.COLOR_GRAY2RGB), dst=roi, scale=1.0 / 128.0)
        dist_lo = depth_lo / self._lo_invnorm
        haze_lo = np.where(
            ground,
            1.0 - np.exp(-np.maximum(dist_lo - _HAZE_START_M, 0.0) / sc.cfg.haze_distance_m),
            1.0,
        )
        rows = np.flatnonzero(haze_lo.max(1) > 1.0 / 255.0)
        if rows.size:
            v1 = min((int(rows[-1]) + 2) * step, h)
            a8 = cv2.cvtColor(
                cv2.resize(
                    (haze_lo * 255.0).astype(np.uint8), (w, h), interpolation=cv2.INTER_LINEAR
                )[:v1],
                cv2.COLOR_GRAY2RGB,
            )
            _lerp_u8(self._haze_img()[:v1], img[:v1], a8, out=img[:v1])
        return img

    def _camera_world_xy(
        self, cam: Camera, pose: tuple[float, float, float]
    ) -> tuple[float, float]:
        x, y, yaw = pose
        f = cam.forward_offset_m
        return x + f * math.cos(yaw), y + f * math.sin(yaw)

    def _section_detail(self, pose: tuple[float, float, float]) -> tuple[TiledTexture, ...]:
        look = self.scene.look
        assert look is not None
        if len(look.section_details) == 1:
            return look.section_details[0]
        pr = self.scene.trail.project(pose[0], pose[1], s_hint=self._s_hint)
        s = float(pr.s_m) + 1.5
        self._s_hint = float(pr.s_m)
        k = int(np.searchsorted(np.asarray(look.section_ends_m), s))
        return look.section_details[min(k, len(look.section_details) - 1)]

    def _filled_img(self, name: str) -> U8:
        """A frame-sized image of the scene look's colour ``name`` ("cloud_rgb", "haze_rgb")."""
        img = self._filled.get(name)
        if img is None:
            look = self.scene.look
            assert look is not None
            img = np.empty((self.cfg.height_px, self.cfg.width_px, 3), np.uint8)
            img[:] = np.asarray(getattr(look, name), np.float32).astype(np.uint8)
            self._filled[name] = img
        return img

    def _haze_img(self) -> U8:
        return self._filled_img("haze_rgb")
