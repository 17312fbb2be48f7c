"""Where the robot walked, seen from one frame: the future path in the body frame, per pixel.

Pure functions on arrays. Frames are REP 103 body frames (x forward, y left), origin on the ground
below the body centre, as :mod:`trailnav.camera` uses; the odometry poses are the body's.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera

__all__ = ["GroundGrid", "ground_grid", "path_ahead", "path_distances"]

F64 = npt.NDArray[np.float64]


def path_ahead(
    t_s: F64,
    x_m: F64,
    y_m: F64,
    yaw_rad: F64,
    stamp_s: float,
    ahead_m: float,
    step_m: float = 0.1,
) -> tuple[F64, F64]:
    """The path walked after ``stamp_s``, in the body frame at ``stamp_s``.

    Args:
        t_s, x_m, y_m, yaw_rad: (N,) the body's odometry poses, stamps increasing.
        stamp_s: the frame's stamp (within ``t_s``' span).
        ahead_m: how much of the path after the frame to return.
        step_m: spacing of the returned points along the path.

    Returns:
        points: (P, 2) body-frame (x, y) points, the first at the body's position (0, 0).
        arc_m: (P,) distance walked from the frame's pose to each point.

    >>> t = np.array([0.0, 1.0, 2.0]); x = np.array([0.0, 1.0, 2.0]); z = np.zeros(3)
    >>> pts, arc = path_ahead(t, x, z, z, 0.5, 1.0, step_m=0.5)
    >>> pts.round(2).tolist(), arc.tolist()
    ([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]], [0.0, 0.5, 1.0])
    """
    x0 = float(np.interp(stamp_s, t_s, x_m))
    y0 = float(np.interp(stamp_s, t_s, y_m))
    yaw0 = float(np.interp(stamp_s, t_s, yaw_rad))
    later = t_s > stamp_s
    px = np.concatenate([[x0], x_m[later]])
    py = np.concatenate([[y0], y_m[later]])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(px), np.diff(py)))])
    end = min(ahead_m, float(arc[-1]))
    s = np.arange(0.0, end + 1e-9, step_m)
    if s[-1] < end - 1e-9:
        s = np.append(s, end)
    keep = np.concatenate([[True], np.diff(arc) > 1e-9])  # standing still: one point
    wx = np.interp(s, arc[keep], px[keep]) - x0
    wy = np.interp(s, arc[keep], py[keep]) - y0
    c, sn = math.cos(yaw0), math.sin(yaw0)
    pts = np.stack([c * wx + sn * wy, -sn * wx + c * wy], axis=1)  # world -> body at stamp
    return pts, s


class GroundGrid:
    """The ground point seen at every pixel of a camera (NaN above the horizon).

    Attributes:
        xy: (H, W, 2) body-frame ground points.
        ground: (H, W) whether the pixel sees the ground within ``max_range_m``.
        above: (H, W) whether the pixel looks clearly above the horizon.
    """

    def __init__(
        self, xy: F64, ground: npt.NDArray[np.bool_], above: npt.NDArray[np.bool_]
    ) -> None:
        self.xy, self.ground, self.above = xy, ground, above


def ground_grid(
    camera: Camera, max_range_m: float = 30.0, horizon_margin_deg: float = 3.0
) -> GroundGrid:
    """Every pixel's ground point for ``camera`` (pixel centres at integer coordinates).

    ``above`` holds the pixels at least ``horizon_margin_deg`` above the horizon, so that the
    body's pitching as it walks does not move ground there.
    """
    h, w = camera.height, camera.width
    v, u = np.mgrid[0:h, 0:w]
    pts, valid = camera.pixel_to_ground(u.ravel(), v.ravel())
    ray = camera.ray_body(u.ravel(), v.ravel())
    elevation = ray[:, 2] / np.linalg.norm(ray, axis=1)
    above = elevation > math.sin(math.radians(horizon_margin_deg))
    rng = np.hypot(pts[:, 0] - camera.forward_offset_m, pts[:, 1])
    ground = valid & (rng <= max_range_m)
    pts[~ground] = np.nan
    return GroundGrid(pts.reshape(h, w, 2), ground.reshape(h, w), above.reshape(h, w))


def path_distances(
    points_xy: F64, path_xy: F64, path_arc_m: F64, *, signed: bool = False
) -> tuple[F64, F64]:
    """Each point's distance to the path polyline and the arc length of its nearest point.

    Args:
        points_xy: (M, 2) ground points (NaN rows give NaN).
        path_xy: (P, 2) the path, P >= 1.
        path_arc_m: (P,) arc length at each path point.
        signed: the distance is positive left of the path (seen walking along it) and
            negative right of it.

    Returns:
        lateral_m: (M,) distance to the nearest point of the path.
        along_m: (M,) the arc length there.

    >>> d, s = path_distances(np.array([[1.0, 0.5]]), np.array([[0.0, 0.0], [2.0, 0.0]]),
    ...                       np.array([0.0, 2.0]))
    >>> float(d[0]), float(s[0])
    (0.5, 1.0)
    >>> d, _ = path_distances(np.array([[1.0, -0.5]]), np.array([[0.0, 0.0], [2.0, 0.0]]),
    ...                       np.array([0.0, 2.0]), signed=True)
    >>> float(d[0])
    -0.5
    """
    m = len(points_xy)
    if len(path_xy) == 1:
        d = np.hypot(*(points_xy - path_xy[0]).T)
        return d, np.full(m, path_arc_m[0])
    lateral, along = np.empty(m), np.empty(m)
    for i in range(0, m, _CHUNK):
        part = slice(i, min(i + _CHUNK, m))
        lateral[part], along[part] = _nearest(points_xy[part], path_xy, path_arc_m, signed)
    return lateral, along


_CHUNK = 4096  # points per pass: (chunk, segments, 2) float64 stays a few MB


def _nearest(
    points_xy: F64, path_xy: F64, path_arc_m: F64, signed: bool = False
) -> tuple[F64, F64]:
    a = path_xy[:-1]  # (S, 2) segment starts
    seg = path_xy[1:] - a  # (S, 2)
    seg_len2 = np.maximum((seg**2).sum(axis=1), 1e-12)  # (S,)
    rel = points_xy[:, None, :] - a[None, :, :]  # (M, S, 2)
    t = np.clip((rel * seg[None]).sum(axis=2) / seg_len2[None], 0.0, 1.0)  # (M, S)
    diff = rel - t[..., None] * seg[None]  # (M, S, 2)
    dist2 = (diff**2).sum(axis=2)  # (M, S)
    best = np.argmin(np.where(np.isnan(dist2), np.inf, dist2), axis=1)  # (M,)
    rows = np.arange(len(points_xy))
    lateral = np.sqrt(dist2[rows, best])
    if signed:  # left of the segment: its direction x the offset points up
        d = diff[rows, best]  # (M, 2)
        cross = seg[best, 0] * d[:, 1] - seg[best, 1] * d[:, 0]
        lateral = np.where(cross < 0.0, -lateral, lateral)
    seg_arc = np.diff(path_arc_m)
    along = path_arc_m[:-1][best] + t[rows, best] * seg_arc[best]
    return lateral, along
