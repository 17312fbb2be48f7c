"""The renderer's object layer: the standing objects of a scene, drawn far to near.

Every object near enough and in view is a textured quad (a billboard turned towards the camera,
or a wall keeping its own orientation) whose corners are projected all at once; each visible
quad is then warped from its sprite through its own homography, clipped at the near plane where
it reaches behind the camera, and one warped alpha mask decides its colour pixels, labels,
Cityscapes labelIds and depth. :class:`_ObjectLayer` holds these methods of
:class:`~trailnav.sim.renderer.Renderer`, which inherits them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.sim.compositing import _copy_masked, _split_rgba, _warp
from trailnav.sim.config import RenderConfig
from trailnav.sim.scene import Scene
from trailnav.types import UNTRAVERSABLE

__all__: list[str] = []  # internal to the renderer

U8 = npt.NDArray[Any]  # uint8 images (OpenCV's stubs do not carry dtypes)
F32 = npt.NDArray[Any]  # float32 images
F64 = npt.NDArray[Any]  # float64 arrays

_NEAR_M = 0.05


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


class _ObjectLayer:
    """The standing-object methods of :class:`~trailnav.sim.renderer.Renderer`.

    A mixin: the attributes below are the renderer's, set in its ``__init__``, as are the two
    methods declared for type checking.
    """

    scene: Scene
    cfg: RenderConfig
    _occ_xy: F64
    _occ_hw: F64
    _occ_h: F64
    _occ_base: F64
    _occ_is_wall: npt.NDArray[np.bool_]
    _occ_wall_cos: F64
    _occ_wall_sin: F64
    _occ_sh: F64
    _occ_sw: F64
    _occ_r: F64
    _tan_half_fov: float
    _rgba: dict[int, U8]

    if TYPE_CHECKING:

        def _camera_world_xy(
            self, cam: Camera, pose: tuple[float, float, float]
        ) -> tuple[float, float]: ...

        def _haze_img(self) -> U8: ...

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
            col, a = _split_rgba(_warp(rgba, hinv, size))
        else:
            a = _warp(o.alpha, hinv, size)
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
