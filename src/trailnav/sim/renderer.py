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
from trailnav.sim import photo as ph
from trailnav.sim import textures as tx
from trailnav.sim.city import CITY_TRAIL
from trailnav.sim.config import RenderConfig, SceneConfig, TrailConfig, TrotConfig, check_config
from trailnav.sim.raster import CITYSCAPES_IDS, CITYSCAPES_TO_CLASS
from trailnav.sim.scene import Scene, build_scene
from trailnav.sim.textures import TiledTexture
from trailnav.sim.trail import Trail
from trailnav.types import CLASS_COLORS_RGB, SKY, UNTRAVERSABLE

__all__ = ["Rendered", "Renderer", "colorize_labels", "render_preview", "trot_disturbance"]

U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)
F32 = npt.NDArray[Any]  # float32 images
F64 = npt.NDArray[Any]  # float64 arrays

_NEAR_M = 0.05
_HAZE_START_M = 2.0  # aerial haze starts this far from the camera
_SKY_RANGE_H = 1000.0  # ground farther than this many camera heights counts as sky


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


def _plane_homography(cam: Camera, z_m: float) -> F64:
    """Homography (3, 3) from body-frame points (x, y) on the plane z = z_m to pixels."""
    c = cam.position_body
    m = np.array([[1.0, 0.0, -c[0]], [0.0, 1.0, -c[1]], [0.0, 0.0, z_m - c[2]]])
    return cam.K @ cam.rotation.T @ m


def _tile_map(origin_xy: tuple[float, float], m_px: float) -> F64:
    """World (x, y) -> tile pixel (col, row), with the tile origin at ``origin_xy``."""
    ox, oy = origin_xy
    return np.array([[1.0 / m_px, 0.0, -ox / m_px], [0.0, -1.0 / m_px, oy / m_px], [0, 0, 1.0]])


class Renderer:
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
        check_config(self.cfg)
        check_config(self.trot)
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
            ground = cv2.warpPerspective(
                sc.ground_rgb,
                m_raster,
                (w, h),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=(*sc.look.border_rgb, 0.0),
            )
        if sc.ground_trav is not None:
            if ground is not None:
                trav = cv2.extractChannel(ground, 3)
                ground = cv2.cvtColor(ground, cv2.COLOR_RGBA2RGB)
            else:
                trav = cv2.warpPerspective(
                    sc.ground_trav,
                    m_raster,
                    (w, h),
                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                    borderMode=cv2.BORDER_CONSTANT,
                    borderValue=0,
                )
            _, labels = cv2.threshold(trav, 127, 1, cv2.THRESH_BINARY_INV)
        else:
            assert sc.ground_ids is not None
            ids = cv2.warpPerspective(
                sc.ground_ids,
                m_raster,
                (w, h),
                flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=CITYSCAPES_IDS["terrain"],
            )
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
                    cv2.warpPerspective(
                        tex.image,
                        tex.map_from_world(*cam_w) @ m_img @ band,
                        (w, r1 - r0),
                        dst=pair[r0:r1],  # in place: no band-sized copy
                        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                        borderMode=cv2.BORDER_CONSTANT,
                        borderValue=(128, 128, 128, 128),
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
        dens = cv2.warpPerspective(
            look.clouds.image,
            m,
            (w, n_max),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        # cloud weight: a LUT on the density (cover threshold) times a fade near the horizon
        k8 = cv2.LUT(dens, self._cloud_lut(look.cloud_cover))
        fade_lo = np.clip(sin_lo * 12.0, 0.0, 1.0) * 255.0
        fade8 = cv2.resize(
            fade_lo.astype(np.uint8), (w, nlo * step), interpolation=cv2.INTER_LINEAR
        )[:n_max]
        k8 = cv2.multiply(k8, fade8, scale=1.0 / 255.0)
        sky = _lerp_u8(self._cloud_img()[:n_max], sky, cv2.cvtColor(k8, cv2.COLOR_GRAY2RGB))
        _copy_masked(sky, mask, img[:n_max])

    # --------------------------------------------------------------------------- objects
    def _draw_occluders(
        self,
        cam: Camera,
        pose: tuple[float, float, float],
        labels: U8,
        image: U8 | None,
        depth_m: F32 | None,
        ids: U8 | None,
    ) -> None:
        sc = self.scene
        if not sc.occluders:
            return
        w_img, h_img = self.cfg.width_px, self.cfg.height_px
        cwx, cwy = self._camera_world_xy(cam, pose)
        rx = self._occ_xy[:, 0] - cwx
        ry = self._occ_xy[:, 1] - cwy
        cyaw, syaw = math.cos(pose[2]), math.sin(pose[2])
        fwd = rx * cyaw + ry * syaw
        lat = ry * cyaw - rx * syaw
        r = self._occ_r
        cand = np.flatnonzero(
            (fwd + r > 0)
            & (np.abs(lat) < fwd * self._tan_half_fov + r)
            & (fwd < self.cfg.max_occluder_distance_m + r)
        )
        if len(cand) == 0:
            return
        # ---- quad corners of all candidates at once (body frame, then optical)
        vx, vy = rx[cand], ry[cand]
        nv = np.maximum(np.hypot(vx, vy), 1e-9)
        wall = self._occ_is_wall[cand]
        # billboard: width axis = camera's right (view rotated clockwise); wall: its own yaw
        ax = np.where(wall, self._occ_wall_cos[cand], vy / nv) * self._occ_hw[cand]
        ay = np.where(wall, self._occ_wall_sin[cand], -vx / nv) * self._occ_hw[cand]
        # body frame: rotate world offsets from the robot by -yaw
        px = self._occ_xy[cand, 0] - pose[0]
        py = self._occ_xy[cand, 1] - pose[1]
        bx, by = px * cyaw + py * syaw, py * cyaw - px * syaw
        abx, aby = ax * cyaw + ay * syaw, ay * cyaw - ax * syaw
        n = len(cand)
        base = self._occ_base[cand]
        top = base + self._occ_h[cand]
        corners = np.empty((n, 4, 3))
        corners[:, 0, 0] = corners[:, 3, 0] = bx - abx  # left
        corners[:, 0, 1] = corners[:, 3, 1] = by - aby
        corners[:, 1, 0] = corners[:, 2, 0] = bx + abx  # right
        corners[:, 1, 1] = corners[:, 2, 1] = by + aby
        corners[:, 0, 2] = corners[:, 1, 2] = top
        corners[:, 2, 2] = corners[:, 3, 2] = base
        rot = cam.rotation
        cpos = cam.position_body
        q = (corners - cpos) @ rot  # (N, 4, 3) optical: R^T p
        z = q[..., 2]
        front = z > _NEAR_M
        nfront = front.sum(1)
        clipped = nfront < 4
        zz = np.where(front, z, 1.0)
        u = q[..., 0] / zz * cam.fx + cam.cx
        v = q[..., 1] / zz * cam.fy + cam.cy
        keep = (nfront > 0) & (
            clipped | ~((u.max(1) < 0) | (u.min(1) > w_img) | (v.max(1) < 0) | (v.min(1) > h_img))
        )
        sel = np.flatnonzero(keep)
        if len(sel) == 0:
            return
        # sprite (col, row, 1) -> optical -> image: H = K R^T [c_vec r_vec p00 - c]
        ci = cand[sel]
        qm = np.empty((len(sel), 3, 3))
        qm[:, 0, 0] = 2.0 * abx[sel] / self._occ_sw[ci]
        qm[:, 1, 0] = 2.0 * aby[sel] / self._occ_sw[ci]
        qm[:, 2, 0] = 0.0
        qm[:, :2, 1] = 0.0
        qm[:, 2, 1] = -(top[sel] - base[sel]) / self._occ_sh[ci]
        qm[:, :, 2] = corners[sel, 0, :] + 0.5 * qm[:, :, 0] + 0.5 * qm[:, :, 1] - cpos
        hmat = cam.K @ (rot.T @ qm)  # (M, 3, 3) sprite -> image
        # A sprite seen exactly edge-on (the camera in its plane) covers no pixels and has
        # no inverse: skip it rather than fail the frame.
        det = np.linalg.det(hmat)
        scale = np.abs(hmat).max(axis=(1, 2)) ** 3
        edge_on = ~(np.abs(det) > 1e-12 * np.maximum(scale, 1e-300))
        hmat[edge_on] = np.eye(3)
        hinv = np.linalg.inv(hmat)  # (M, 3, 3) image -> sprite
        x0s = np.clip(np.floor(u[sel].min(1)), 0, w_img).astype(np.int64)
        x1s = np.clip(np.ceil(u[sel].max(1)) + 1, 0, w_img).astype(np.int64)
        y0s = np.clip(np.floor(v[sel].min(1)), 0, h_img).astype(np.int64)
        y1s = np.clip(np.ceil(v[sel].max(1)) + 1, 0, h_img).astype(np.int64)
        dist = np.hypot(fwd[ci], lat[ci])
        order = np.argsort(-dist, kind="stable")
        for j in order:
            if edge_on[j]:
                continue
            k = int(sel[j])
            oi = int(ci[j])
            if clipped[k]:
                poly = _clip_near(q[k])
                if len(poly) < 3:
                    continue
                pu = poly[:, 0] / poly[:, 2] * cam.fx + cam.cx
                pv = poly[:, 1] / poly[:, 2] * cam.fy + cam.cy
                x0 = max(math.floor(float(pu.min())), 0)
                x1 = min(math.ceil(float(pu.max())) + 1, w_img)
                y0 = max(math.floor(float(pv.min())), 0)
                y1 = min(math.ceil(float(pv.max())) + 1, h_img)
            else:
                x0, x1, y0, y1 = int(x0s[j]), int(x1s[j]), int(y0s[j]), int(y1s[j])
            if x1 <= x0 or y1 <= y0:
                continue
            hm = hinv[j].copy()
            hm[:, 2] += hm[:, 0] * x0 + hm[:, 1] * y0  # ROI pixel -> sprite
            self._draw_quad(
                oi,
                hm,
                q[k],
                bool(clipped[k]),
                (x0, y0, x1, y1),
                cam,
                labels,
                image,
                depth_m,
                ids,
                float(dist[j]),
            )

    def _draw_quad(
        self,
        oi: int,
        hinv: F64,
        q: F64,
        clipped: bool,
        roi: tuple[int, int, int, int],
        cam: Camera,
        labels: U8,
        image: U8 | None,
        depth_m: F32 | None,
        ids: U8 | None,
        dist: float,
    ) -> None:
        o = self.scene.occluders[oi]
        x0, y0, x1, y1 = roi
        size = (x1 - x0, y1 - y0)
        col: U8 | None = None
        if image is not None and o.rgb is not None:
            rgba = self._sprite_rgba(oi)
            warped = cv2.warpPerspective(
                rgba,
                hinv,
                size,
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
            a = cv2.extractChannel(warped, 3)
            col = cv2.cvtColor(warped, cv2.COLOR_RGBA2RGB)
        else:
            a = cv2.warpPerspective(
                o.alpha,
                hinv,
                size,
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
        mask = a >= 128
        invz: F64 | None = None
        if clipped or depth_m is not None:
            # plane through the quad in the optical frame: 1/depth is affine in (u, v)
            nrm = np.cross(q[1] - q[0], q[3] - q[0])
            kk = float(nrm @ q[0])
            if abs(kk) < 1e-12:
                return
            uu = (np.arange(x0, x1) - cam.cx) / cam.fx
            vv = (np.arange(y0, y1) - cam.cy) / cam.fy
            invz = (nrm[0] * uu[None, :] + nrm[1] * vv[:, None] + nrm[2]) / kk
            if clipped:
                mask &= invz > 1e-6
        np.copyto(labels[y0:y1, x0:x1], UNTRAVERSABLE, where=mask)
        if ids is not None:
            np.copyto(ids[y0:y1, x0:x1], o.cityscapes_id, where=mask)
        if depth_m is not None and invz is not None:
            with np.errstate(divide="ignore"):
                np.copyto(depth_m[y0:y1, x0:x1], (1.0 / invz).astype(np.float32), where=mask)
        if image is not None and col is not None:
            hz = 1.0 - math.exp(-dist / self.scene.cfg.haze_distance_m)
            if hz > 0.02:
                col = cv2.addWeighted(
                    col, 1.0 - hz, self._haze_img()[: size[1], : size[0]], hz, 0.0
                )
            _copy_masked(col, mask, image[y0:y1, x0:x1])

    def _sprite_rgba(self, oi: int) -> U8:
        got = self._rgba.get(oi)
        if got is None:
            o = self.scene.occluders[oi]
            assert o.rgb is not None
            got = np.dstack([o.rgb, o.alpha])
            self._rgba[oi] = got
        return got

    # --------------------------------------------------------------------------- post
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

    def _cloud_lut(self, cover: float) -> U8:
        if self._cloud_lut_arr is None:
            d = np.arange(256, dtype=np.float64) / 255.0
            self._cloud_lut_arr = (np.clip((d - (1.0 - cover)) * 3.0, 0.0, 1.0) * 255).astype(
                np.uint8
            )
        return self._cloud_lut_arr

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

    def _cloud_img(self) -> U8:
        return self._filled_img("cloud_rgb")

    def _haze_img(self) -> U8:
        return self._filled_img("haze_rgb")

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


def _copy_masked(src: U8, mask: npt.NDArray[np.bool_], dst: U8) -> None:
    """``dst[mask] = src[mask]`` for (H, W, 3) images and an (H, W) mask, in place.

    ``np.copyto(dst, src, where=mask[..., None])`` gives the same pixels, dozens of times slower
    (a broadcast boolean mask per channel).
    """
    cv2.copyTo(src, np.ascontiguousarray(mask).view(np.uint8), dst)


def _mix64(x: int) -> int:
    """SplitMix64 finaliser: a well-mixed 64-bit hash of an integer."""
    x &= 0xFFFFFFFFFFFFFFFF
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    return x ^ (x >> 31)


def _lerp_u8(a: U8, b: U8, w8: U8, out: U8 | None = None) -> U8:
    """``a * w + b * (1 - w)`` for uint8 images with weights ``w8 / 255`` (same shape).

    ``out`` (which may be ``a`` or ``b``) receives the result in place.
    """
    return cv2.add(
        cv2.multiply(a, w8, scale=1.0 / 255.0),
        cv2.multiply(b, cv2.bitwise_not(w8), scale=1.0 / 255.0),
        dst=out,
    )


def _clip_near(q: F64) -> F64:
    """Clip a convex polygon (N, 3) in the optical frame to z >= the near plane."""
    out = []
    n = len(q)
    for i in range(n):
        p, nx = q[i], q[(i + 1) % n]
        pin, nin = p[2] > _NEAR_M, nx[2] > _NEAR_M
        if pin:
            out.append(p)
        if pin != nin:
            t = (_NEAR_M - p[2]) / (nx[2] - p[2])
            out.append(p + t * (nx - p))
    return np.array(out).reshape(-1, 3)


def colorize_labels(labels: U8) -> U8:
    """Class map (H, W) -> RGB image in the paper's colours (ignore / unknown: black)."""
    lut = np.zeros((256, 3), np.uint8)
    for k, c in enumerate(CLASS_COLORS_RGB):
        lut[k] = c
    return lut[labels]


def render_preview(
    out_png: str,
    domain: str = "garden",
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4, 5),
    width_px: int = 320,
    height_px: int = 240,
    trail_length_m: float = 40.0,
) -> U8:
    """Write a contact sheet of rendered frames with their labels (for people to look at).

    Each cell shows a frame from a random pose along a different seed's trail (random speed,
    camera height and pitch) and, beside it, its labels in the paper's colours.

    Args:
        out_png: where to write the PNG.
        domain: "garden" or "city".
        seeds: one cell per seed.
        width_px, height_px: size of each frame.
        trail_length_m: garden trail length (shorter builds faster).

    Returns:
        The sheet as an RGB array.
    """
    cells = []
    for seed in seeds:
        rng = np.random.default_rng([seed, 0x9E11])
        tcfg = CITY_TRAIL if domain == "city" else TrailConfig(length_m=trail_length_m)
        trail = Trail(tcfg, seed)
        scene = build_scene(trail, SceneConfig(domain=domain), seed)  # type: ignore[arg-type]
        cam_cfg = CameraConfig(
            height_m=float(
                rng.uniform(0.25, 0.45) if domain == "garden" else rng.uniform(0.3, 1.4)
            ),
            pitch_deg=float(rng.uniform(10, 25) if domain == "garden" else rng.uniform(2, 15)),
        )
        r = Renderer(
            scene, Camera.from_config(cam_cfg), RenderConfig(width_px=width_px, height_px=height_px)
        )
        s = float(rng.uniform(0.1, 0.85) * trail.length_m)
        lat = float(rng.uniform(-0.2, 0.2)) * (8.0 if domain == "city" else 1.0)
        x, y, yaw = trail.pose_at(s, lat)
        yaw += float(rng.uniform(-0.25, 0.25))
        f = r.render(
            (x, y, yaw), t_s=float(rng.uniform(0, 10)), speed_m_s=float(rng.uniform(0.0, 1.0))
        )
        assert f.image is not None
        cells.append(np.concatenate([f.image, colorize_labels(f.labels)], 1))
    cols = 2
    while len(cells) % cols:
        cells.append(np.zeros_like(cells[0]))
    rows = [np.concatenate(cells[i : i + cols], 1) for i in range(0, len(cells), cols)]
    sheet = np.concatenate(rows, 0)
    cv2.imwrite(out_png, cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return sheet
