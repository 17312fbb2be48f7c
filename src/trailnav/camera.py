"""Pinhole camera on the robot body: pixel <-> ground-plane point in the body frame.

Frames: body REP 103 (x forward, y left, z up), origin on the ground below the body centre;
camera optical frame (x right, y down, z along the optical axis). Pixel centres sit at integer
coordinates (OpenCV's convention), so the default principal point is ((W-1)/2, (H-1)/2) and a
mirrored image is exactly the image of the mirrored world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from trailnav.config import CameraConfig
from trailnav.errors import CameraError

__all__ = [
    "MAX_IMAGE_SIDE_PX",
    "PLAUSIBLE_ASPECT",
    "PLAUSIBLE_HFOV_DEG",
    "Camera",
    "MountPose",
    "check_intrinsics",
    "mount_from_transform",
    "quaternion_from_rotation",
    "rotation_body_from_optical",
    "transform_of_mount",
]

# What a calibration (a CameraInfo) may say and still be a real camera: a horizontal field of
# view from a telephoto lens to a fisheye's, and pixels at most twice as tall as wide or wide
# as tall (fy / fx).
PLAUSIBLE_HFOV_DEG = (10.0, 179.0)
PLAUSIBLE_ASPECT = (0.5, 2.0)
MAX_IMAGE_SIDE_PX = 16384

# Optical axes expressed in the body frame: z_opt -> x_body, x_opt -> -y_body, y_opt -> -z_body.
_R_BODY_FROM_OPTICAL_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def rotation_body_from_optical(pitch_rad: float, roll_rad: float) -> npt.NDArray[np.float64]:
    """Rotation taking optical-frame vectors to the body frame.

    Args:
        pitch_rad: positive looks down (REP 103 pitch about the body y axis).
        roll_rad: positive rolls the camera's right side down (about the body x axis).
    """
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    r_pitch = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    r_roll = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return r_pitch @ r_roll @ _R_BODY_FROM_OPTICAL_LEVEL


@dataclass(frozen=True)
class MountPose:
    """Where a camera sits on the body, as a TF transform body -> optical frame gives it.

    Attributes:
        height_m: optical centre above the body frame's origin.
        pitch_rad, roll_rad: as :func:`rotation_body_from_optical` (pitch positive down).
        forward_m, left_m: optical centre ahead of and left of the body origin.
        yaw_rad: the optical axis turned left of the body's x axis (the camera model has no
            yaw: a caller warns when it is not near zero).
    """

    height_m: float
    pitch_rad: float
    roll_rad: float
    forward_m: float
    left_m: float
    yaw_rad: float


def check_intrinsics(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> None:
    """Raise :class:`CameraError` unless these intrinsics are a real camera's for the image size.

    The image is 2 to :data:`MAX_IMAGE_SIDE_PX` pixels a side; the focal lengths give a
    horizontal field of view in :data:`PLAUSIBLE_HFOV_DEG` and an aspect ``fy / fx`` in
    :data:`PLAUSIBLE_ASPECT`; the principal point is in the image (pixel centres at integer
    coordinates: ``-0.5 <= cx <= width - 0.5``). The message starts with the field's name and
    gives its value and the plausible range.

    >>> check_intrinsics(160, 120, 1e-9, 1e-9, 79.5, 59.5)
    Traceback (most recent call last):
    ...
    trailnav.errors.CameraError: fx: 1e-09 px for an image 160 px wide is a horizontal field ...
    """
    for name, side in (("width", width), ("height", height)):
        if not (isinstance(side, int) and 2 <= side <= MAX_IMAGE_SIDE_PX):
            raise CameraError(
                f"{name}: {side!r} px; plausible: an image side of 2-{MAX_IMAGE_SIDE_PX} px"
            )
    vals = {"fx": fx, "fy": fy, "cx": cx, "cy": cy}
    for name, v in vals.items():
        if not math.isfinite(v):
            raise CameraError(f"{name}: {v!r}; expected a finite number of pixels")
    lo_deg, hi_deg = PLAUSIBLE_HFOV_DEG
    fx_lo = width / 2.0 / math.tan(math.radians(hi_deg) / 2.0)
    fx_hi = width / 2.0 / math.tan(math.radians(lo_deg) / 2.0)
    if not fx_lo <= fx <= fx_hi:
        hfov = ""
        if fx > 0:
            deg = math.degrees(2.0 * math.atan(width / (2.0 * fx)))
            hfov = f" is a horizontal field of view of {deg:.0f} deg"
        raise CameraError(
            f"fx: {fx:g} px for an image {width} px wide{hfov}; plausible: fx in "
            f"[{fx_lo:.3g}, {fx_hi:.3g}] px ({lo_deg:g}-{hi_deg:g} deg)"
        )
    lo, hi = PLAUSIBLE_ASPECT
    if not lo * fx <= fy <= hi * fx:
        raise CameraError(
            f"fy: {fy:g} px is {fy / fx:.3g} times fx ({fx:g} px); plausible: fy / fx in "
            f"[{lo:g}, {hi:g}], fy in [{lo * fx:.4g}, {hi * fx:.4g}] px"
        )
    for name, c, side in (("cx", cx, width), ("cy", cy, height)):
        if not -0.5 <= c <= side - 0.5:
            raise CameraError(
                f"{name}: {c:g} px is outside the image ({side} px); plausible: "
                f"{name} in [-0.5, {side - 0.5:g}] px"
            )


def mount_from_transform(translation: npt.ArrayLike, quaternion_xyzw: npt.ArrayLike) -> MountPose:
    """The camera's mounting from the transform of its optical frame in the body frame.

    Args:
        translation: the optical frame's origin in the body frame (x, y, z), m.
        quaternion_xyzw: its orientation (ROS order x, y, z, w); need not be normalised.

    Raises:
        CameraError: a non-finite or zero quaternion.
    """
    t = np.asarray(translation, dtype=np.float64).reshape(3)
    q = np.asarray(quaternion_xyzw, dtype=np.float64).reshape(4)
    n = float(np.linalg.norm(q))
    if not (np.all(np.isfinite(t)) and math.isfinite(n) and n > 1e-9):
        raise CameraError(
            f"camera transform: expected a finite pose, got {t.tolist()}, {q.tolist()}"
        )
    x, y, z, w = q / n
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    axis = r[:, 2]  # the optical axis in the body frame
    yaw = math.atan2(axis[1], axis[0])
    pitch = math.atan2(-axis[2], math.hypot(axis[0], axis[1]))
    # Undo yaw and pitch; what is left is the roll about the body x axis.
    cy, sy = math.cos(yaw), math.sin(yaw)
    r_yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    cp, sp = math.cos(pitch), math.sin(pitch)
    r_pitch = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    r_roll = r_pitch.T @ r_yaw.T @ r @ _R_BODY_FROM_OPTICAL_LEVEL.T
    roll = math.atan2(r_roll[2, 1], r_roll[1, 1])
    return MountPose(float(t[2]), pitch, roll, float(t[0]), float(t[1]), yaw)


def quaternion_from_rotation(r: npt.ArrayLike) -> tuple[float, float, float, float]:
    """The unit quaternion (ROS order x, y, z, w, with w >= 0) of a rotation matrix (3, 3).

    >>> [round(v, 3) for v in quaternion_from_rotation([[0, -1, 0], [1, 0, 0], [0, 0, 1]])]
    [0.0, 0.0, 0.707, 0.707]
    """
    m = np.asarray(r, dtype=np.float64).reshape(3, 3)
    # Shepperd's method: divide by the largest of the four candidates (no cancellation).
    diag = (m[0, 0], m[1, 1], m[2, 2])
    trace = sum(diag)
    k = int(np.argmax([trace, *diag]))
    if k == 0:
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        q = (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s
    elif k == 1:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s
    elif k == 2:
        s = 2.0 * math.sqrt(max(1.0 - m[0, 0] + m[1, 1] - m[2, 2], 0.0))
        q = (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 - m[0, 0] - m[1, 1] + m[2, 2], 0.0))
        q = (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s
    sign = -1.0 if q[3] < 0 else 1.0
    n = math.sqrt(sum(v * v for v in q))
    x, y, z, w = (sign * float(v) / n for v in q)
    return x, y, z, w


def transform_of_mount(
    camera: Camera,
) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """The TF transform body -> optical frame of a camera's mounting (translation, xyzw).

    The inverse of :func:`mount_from_transform`: the optical frame (REP 103: x right, y down,
    z along the optical axis) sits ``forward_offset_m`` ahead of the body origin and
    ``height_m`` above it, pitched and rolled as the camera is.
    """
    t = camera.position_body
    return (float(t[0]), float(t[1]), float(t[2])), quaternion_from_rotation(camera.rotation)


@dataclass(frozen=True)
class Camera:
    """Intrinsics and extrinsics of one camera. Build with :meth:`from_config`.

    Attributes:
        width, height: image size in pixels.
        fx, fy, cx, cy: intrinsics in pixels.
        height_m: optical centre above the ground.
        pitch_rad, roll_rad: mounting angles (pitch positive down).
        forward_offset_m: optical centre ahead of the body origin.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    height_m: float
    pitch_rad: float
    roll_rad: float = 0.0
    forward_offset_m: float = 0.0

    def __post_init__(self) -> None:
        vals = {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "height_m": self.height_m,
            "pitch_rad": self.pitch_rad,
            "roll_rad": self.roll_rad,
            "forward_offset_m": self.forward_offset_m,
        }
        for name, v in vals.items():
            if not math.isfinite(float(v)):
                raise CameraError(f"camera.{name}: expected a finite number, got {v!r}")
        if self.width < 2 or self.height < 2:
            raise CameraError(
                f"camera: image size {self.width}x{self.height} is too small (need >= 2x2)"
            )
        if self.fx <= 0 or self.fy <= 0:
            raise CameraError(f"camera: focal lengths must be positive, got {self.fx}, {self.fy}")
        if self.height_m <= 0:
            raise CameraError(
                f"camera.height_m: must be above the ground (> 0), got {self.height_m}"
            )
        if abs(self.pitch_rad) >= math.pi / 2 or abs(self.roll_rad) >= math.pi / 2:
            raise CameraError(
                "camera: pitch and roll must be within +-90 degrees, got "
                f"{math.degrees(self.pitch_rad):.1f}, {math.degrees(self.roll_rad):.1f}"
            )
        # The bottom image row must see the ground, or no trail can ever be found.
        bottom = self.ray_body(np.array([self.cx]), np.array([self.height - 1.0]))
        if bottom[0, 2] >= -1e-6:
            raise CameraError(
                "camera: the bottom image row looks above the horizon "
                f"(pitch {math.degrees(self.pitch_rad):.1f} deg, vertical field of view "
                f"{math.degrees(2 * math.atan(self.height / (2 * self.fy))):.1f} deg); "
                "pitch the camera down"
            )

    # ----------------------------------------------------------------------------- builders
    @classmethod
    def from_config(cls, cfg: CameraConfig) -> Camera:
        """Camera from a :class:`CameraConfig` (field of view or explicit intrinsics).

        The config has checked its own fields; this raises :class:`CameraError` for a mounting
        that sees no ground (the bottom image row above the horizon).
        """
        if cfg.fx_px is None:
            fx = (cfg.width_px / 2.0) / math.tan(math.radians(cfg.hfov_deg) / 2.0)
        else:
            fx = cfg.fx_px
        fy = cfg.fy_px if cfg.fy_px is not None else fx
        cx = cfg.cx_px if cfg.cx_px is not None else (cfg.width_px - 1) / 2.0
        cy = cfg.cy_px if cfg.cy_px is not None else (cfg.height_px - 1) / 2.0
        return cls(
            width=cfg.width_px,
            height=cfg.height_px,
            fx=fx,
            fy=fy,
            cx=cx,
            cy=cy,
            height_m=cfg.height_m,
            pitch_rad=math.radians(cfg.pitch_deg),
            roll_rad=math.radians(cfg.roll_deg),
            forward_offset_m=cfg.forward_offset_m,
        )

    def scaled_to(self, width: int, height: int) -> Camera:
        """The same camera seen through an image resized to ``width`` x ``height``."""
        if width == self.width and height == self.height:
            return self
        sx, sy = width / self.width, height / self.height
        return replace(
            self,
            width=width,
            height=height,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
        )

    def with_pose(
        self,
        height_m: float | None = None,
        pitch_rad: float | None = None,
        roll_rad: float | None = None,
    ) -> Camera:
        """The camera moved (trot bob, body pitch and roll)."""
        return replace(
            self,
            height_m=self.height_m if height_m is None else height_m,
            pitch_rad=self.pitch_rad if pitch_rad is None else pitch_rad,
            roll_rad=self.roll_rad if roll_rad is None else roll_rad,
        )

    def with_intrinsics(
        self, width: int, height: int, fx: float, fy: float, cx: float, cy: float
    ) -> Camera:
        """The same mounting with a calibrated image size and intrinsics (a CameraInfo)."""
        return replace(self, width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy)

    # ----------------------------------------------------------------------------- geometry
    @property
    def K(self) -> npt.NDArray[np.float64]:
        """Intrinsic matrix (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def rotation(self) -> npt.NDArray[np.float64]:
        """Rotation body <- optical (3, 3)."""
        return rotation_body_from_optical(self.pitch_rad, self.roll_rad)

    @property
    def position_body(self) -> npt.NDArray[np.float64]:
        """Optical centre in the body frame (3,)."""
        return np.array([self.forward_offset_m, 0.0, self.height_m])

    def ray_body(self, u: npt.ArrayLike, v: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Unit-less ray directions (N, 3) in the body frame through pixels (u, v)."""
        u = np.asarray(u, dtype=np.float64).ravel()
        v = np.asarray(v, dtype=np.float64).ravel()
        d_opt = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], 1)
        return d_opt @ self.rotation.T  # (N, 3)

    def pixel_to_ground(
        self, u: npt.ArrayLike, v: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Ground-plane points (N, 2) (x forward, y left) seen at pixels (u, v).

        Returns:
            points: (N, 2) body-frame ground coordinates; NaN where the ray misses the ground.
            valid: (N,) whether the pixel looks below the horizon.
        """
        d = self.ray_body(u, v)
        valid = d[:, 2] < -1e-9
        t = np.where(valid, -self.height_m / np.where(valid, d[:, 2], -1.0), np.nan)
        c = self.position_body
        pts = c[None, :2] + t[:, None] * d[:, :2]
        return pts, valid

    def ground_to_pixel(
        self, x: npt.ArrayLike, y: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Pixels (N, 2) (u, v) of ground points; ``valid`` is False behind the camera."""
        x = np.asarray(x, dtype=np.float64).ravel()
        y = np.asarray(y, dtype=np.float64).ravel()
        p = np.stack([x, y, np.zeros_like(x)], 1) - self.position_body[None, :]
        q = p @ self.rotation  # (N, 3) optical frame: R^T p for each row
        valid = q[:, 2] > 1e-9
        z = np.where(valid, q[:, 2], 1.0)
        uv = np.stack([self.fx * q[:, 0] / z + self.cx, self.fy * q[:, 1] / z + self.cy], 1)
        uv[~valid] = np.nan
        return uv, valid

    def ground_homography(self) -> npt.NDArray[np.float64]:
        """Homography (3, 3) mapping body-frame ground points (x, y, 1) to pixels (u, v, 1)."""
        c = self.position_body
        m = np.array([[1.0, 0.0, -c[0]], [0.0, 1.0, -c[1]], [0.0, 0.0, -c[2]]])
        return self.K @ self.rotation.T @ m

    def horizon_v(self, u: float | None = None) -> float:
        """Image row of the horizon at column ``u`` (default: the centre column)."""
        u = self.cx if u is None else u
        # Rays with zero body-z: solve d_z(v) = 0 for fixed u (d_z is linear in v).
        r = self.rotation
        a = r[2, 0] * (u - self.cx) / self.fx + r[2, 2]
        b = r[2, 1] / self.fy
        if abs(b) < 1e-12:
            return -math.inf
        return float(self.cy - a / b)
