"""Arc kinematics of the trail seen from the body: motion prediction and the chord measurement.

The trail near the robot is a constant-curvature arc ``x = (d, psi, kappa)`` that crosses the
body's y axis at ``y = d`` (left +) with direction ``psi`` (left +) and curvature ``kappa``
(left turn +). This module holds the pure functions on such an arc that the improved filter
(:class:`~trailnav.navigation.filters.improved.MotionKalmanFilter`) is built on: the body's
exact planar displacement under constant velocity (:func:`body_displacement`), the arc seen
from the moved body (:func:`predict_path`), the look-ahead chord the geometry measures of an
arc, with its Jacobian (:func:`chord_measurement`), and the arc that gives a measured chord
(:func:`arc_from_chord`). None of them keeps state.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from trailnav.types import BodyMotion

__all__ = [
    "arc_from_chord",
    "body_displacement",
    "chord_measurement",
    "predict_path",
]

_F64 = npt.NDArray[np.float64]


def _sinc(z: float) -> float:
    return 1.0 - z * z / 6.0 if abs(z) < 1e-4 else math.sin(z) / z


def body_displacement(motion: BodyMotion, dt_s: float) -> tuple[float, float, float]:
    """Exact planar displacement (dx, dy, dtheta), in the old body frame, for constant velocity.

    >>> body_displacement(BodyMotion(1.0, 0.0, 0.0), 2.0)
    (2.0, 0.0, 0.0)
    """
    vx, vy, w = motion.vx_m_s, motion.vy_m_s, motion.yaw_rate_rad_s
    th = w * dt_s
    # Rotate the body-frame velocity by the mean heading over the interval, scaled by sinc.
    k = dt_s * _sinc(0.5 * th)
    c, s = math.cos(0.5 * th), math.sin(0.5 * th)
    return (k * (c * vx - s * vy), k * (s * vx + c * vy), th)


def predict_path(
    d: float, psi: float, kappa: float, dx: float, dy: float, dtheta: float
) -> tuple[float, float, float, float]:
    """The trail arc ``(d, psi, kappa)`` seen from the body moved by ``(dx, dy, dtheta)``.

    Returns:
        ``(d', psi', kappa, sigma)``: the new offset and heading, and the arc length ``sigma``
        from the old crossing point to the new one (positive forwards).

    >>> predict_path(0.5, 0.0, 0.0, 0.0, 0.1, 0.0)[:2]
    (0.4, 0.0)
    """
    c, s = math.cos(dtheta), math.sin(dtheta)

    def point(sig: float) -> tuple[float, float]:
        h = 0.5 * kappa * sig
        k = sig * _sinc(h)
        return k * math.cos(psi + h), d + k * math.sin(psi + h)

    sig = 0.0
    for _ in range(6):
        px, py = point(sig)
        qx = c * (px - dx) + s * (py - dy)
        slope = math.cos(psi + kappa * sig - dtheta)  # d qx / d sigma
        if abs(slope) < 1e-6:
            break
        step = qx / slope
        sig -= step
        if abs(step) < 1e-12:
            break
    px, py = point(sig)
    d_new = -s * (px - dx) + c * (py - dy)
    psi_new = psi + kappa * sig - dtheta
    return d_new, psi_new, kappa, sig


_TURN_LIMIT = 0.98  # an arc more than ~80 degrees off the x axis at the chord's end: parabola


def _arc_point(d: float, psi: float, kappa: float, x: float) -> tuple[float, float, float, float]:
    """The arc's ``y`` where it first crosses ``x`` ahead, and ``dy/d(d, psi, kappa)`` there.

    The arc is a circle (centre ``(cx, cy)``, radius ``1 / |kappa|``) run in its forward
    direction; the caller has checked that it reaches ``x``.
    """
    if abs(kappa) < 1e-9:
        t = math.tan(psi)
        return d + t * x, 1.0, x * (1.0 + t * t), 0.5 * x * x * (1.0 + t * t) ** 1.5
    sgn = 1.0 if kappa > 0 else -1.0
    r = 1.0 / abs(kappa)
    cx = -math.sin(psi) / kappa
    cy = d + math.cos(psi) / kappa
    root = math.sqrt(max(r * r - (x - cx) ** 2, 1e-12))
    y = cy - sgn * root
    theta = math.atan2(sgn * (x - cx), root)
    sig = (theta - psi) / kappa
    tan_t = math.tan(theta)
    # Moving a parameter q moves the point by (dX/dq, dY/dq); sliding back along the arc to
    # x keeps dy = dY/dq - tan(theta) dX/dq. dX/dpsi = -(y - d), dY/dpsi = x; for kappa the
    # integrals of tau * (-sin, cos)(psi + kappa tau) are taken at their centroid 2 sig / 3.
    phi = psi + 2.0 * kappa * sig / 3.0
    dy_dk = 0.5 * sig * sig * math.cos(phi - theta) / max(math.cos(theta), 1e-3)
    return y, 1.0, x + tan_t * (y - d), dy_dk


def _reaches(psi: float, kappa: float, x: float) -> bool:
    """Whether the arc reaches ``x`` ahead before turning more than ~80 degrees away."""
    return abs(psi) < 1.4 and abs(kappa) * x + math.sin(psi) * math.copysign(1.0, kappa) <= (
        _TURN_LIMIT
    )


def chord_measurement(x: _F64, a: float, b: float) -> tuple[_F64, _F64]:
    """The look-ahead measurement of the arc ``x = (d, psi, kappa)`` over the chord ``(a, b)``.

    The arc's points where it crosses ``x = a`` and ``x = b`` (a circle, in closed form) give
    the chord, as the geometry takes it from its fitted path. An arc that turns away before
    ``b`` (more than about 80 degrees from the body's x axis there) is taken as the parabola
    ``y = d + tan(psi) x + kappa x^2 / 2``.

    Returns:
        ``(z, H)``: ``z = (offset, heading, curvature)`` as the geometry reports them and the
        Jacobian ``dz/dx``.

    >>> z, _ = chord_measurement(np.array([0.0, 0.0, 0.2]), 1.0, 2.5)
    >>> [round(float(v), 4) for v in z]
    [-0.2782, 0.3625, 0.2]
    """
    z, h = _chord_terms(float(x[0]), float(x[1]), float(x[2]), a, b)
    return np.array(z), np.array(h)


def _chord_terms(
    d: float, psi: float, kappa: float, a: float, b: float
) -> tuple[list[float], list[list[float]]]:
    """:func:`chord_measurement` in plain floats: ``z`` and the rows of ``H``."""
    b = max(b, a + 1e-3)
    if not _reaches(psi, kappa, b):
        return _parabola_measurement(d, psi, kappa, a, b)
    ya, ja_d, ja_p, ja_k = _arc_point(d, psi, kappa, a)
    yb, jb_d, jb_p, jb_k = _arc_point(d, psi, kappa, b)
    m = (yb - ya) / (b - a)
    g = 1.0 / (1.0 + m * m)
    dm = ((jb_d - ja_d) / (b - a), (jb_p - ja_p) / (b - a), (jb_k - ja_k) / (b - a))
    z = [ya - m * a, math.atan(m), kappa]
    h = [
        [ja_d - a * dm[0], ja_p - a * dm[1], ja_k - a * dm[2]],
        [g * dm[0], g * dm[1], g * dm[2]],
        [0.0, 0.0, 1.0],
    ]
    return z, h


def _parabola_measurement(
    d: float, psi: float, kappa: float, a: float, b: float
) -> tuple[list[float], list[list[float]]]:
    xm = 0.5 * (a + b)
    t = math.tan(psi)
    u = t + kappa * xm
    g = 1.0 / (1.0 + u * u)
    z = [d - 0.5 * kappa * a * b, math.atan(u), kappa]
    h = [[1.0, 0.0, -0.5 * a * b], [0.0, (1.0 + t * t) * g, xm * g], [0.0, 0.0, 1.0]]
    return z, h


def arc_from_chord(z: _F64, a: float, b: float) -> _F64:
    """The arc ``(d, psi, kappa)`` whose :func:`chord_measurement` over ``(a, b)`` is ``z``.

    The circle of curvature ``kappa`` through the chord's two points, followed back to the
    body's y axis (closed form); the parabola's inverse where that circle does not exist or
    turns too far.

    >>> x = arc_from_chord(np.array([-0.2782, 0.3625, 0.2]), 1.0, 2.5)
    >>> [round(float(v), 3) for v in x]
    [0.0, 0.0, 0.2]
    """
    off, head, kappa = float(z[0]), float(z[1]), float(z[2])
    b = max(b, a + 1e-3)
    parabola = np.array(
        [off + 0.5 * kappa * a * b, math.atan(math.tan(head) - 0.5 * kappa * (a + b)), kappa]
    )
    if abs(kappa) < 1e-9:
        return np.array([off, head, kappa])
    t = math.tan(head)
    ya, yb = off + t * a, off + t * b
    half = 0.5 * math.hypot(b - a, yb - ya)
    r = 1.0 / abs(kappa)
    if r <= half:
        return parabola
    sgn = 1.0 if kappa > 0 else -1.0
    hh = math.sqrt(r * r - half * half)
    cx = 0.5 * (a + b) - sgn * math.sin(head) * hh
    cy = 0.5 * (ya + yb) + sgn * math.cos(head) * hh
    if r * r <= cx * cx:
        return parabola
    root = math.sqrt(r * r - cx * cx)
    d, psi = cy - sgn * root, math.atan2(-sgn * cx, root)
    return np.array([d, psi, kappa]) if _reaches(psi, kappa, b) else parabola
