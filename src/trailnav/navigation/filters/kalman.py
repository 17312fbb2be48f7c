"""The improved filter's Kalman core: the arc's state, its prediction, innovation and update.

State ``x = (d, psi, kappa)``: the trail centreline relative to the body, as a constant-curvature
arc that crosses the body's y axis at ``y = d`` (left +) with direction ``psi`` (left +) and
curvature ``kappa`` (left turn +), with its 3x3 covariance ``p``.

- Prediction (:func:`predict`): the arc seen from the moved body
  (:func:`~trailnav.navigation.filters.arc.predict_path`); the covariance is propagated with
  the Jacobian of the linearised lane-keeping model ``F = [[1, s, s^2/2], [0, 1, s], [0, 0, 1]]``
  (``s`` the arc length travelled along the trail) and grows by the process noise ``q``.
- Measurement: the look-ahead chord of the arc between ``a`` and ``b`` ahead
  (:func:`~trailnav.navigation.filters.arc.chord_measurement`), with its Jacobian (an extended
  Kalman filter). :func:`innovation` gives the gate terms of one measurement,
  :func:`update` fuses it (Joseph form), :func:`initial_state` starts the state from one.

The functions are pure; :class:`ArcKalman` only holds the state and the process noise.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from trailnav.config import ImprovedFilterConfig
from trailnav.navigation.filters.arc import arc_from_chord, chord_measurement, predict_path
from trailnav.navigation.linalg3 import sym3_adjugate

__all__ = [
    "ArcKalman",
    "Innovation",
    "initial_state",
    "innovation",
    "inv_sym3",
    "predict",
    "update",
]

_F64 = npt.NDArray[np.float64]
_EYE3 = np.eye(3)


class Innovation(NamedTuple):
    """The gate terms of one measurement against the state.

    Attributes:
        h: (3, 3) the measurement's Jacobian at the state.
        innov: (3,) the measurement less its prediction.
        s_inv: (3, 3) the inverse of the innovation covariance ``H P H^T + diag(r)``.
        m2: the squared Mahalanobis distance ``innov^T S^-1 innov``.
    """

    h: _F64
    innov: _F64
    s_inv: _F64
    m2: float


def inv_sym3(m: _F64) -> _F64:
    """Inverse of a symmetric positive definite 3x3 matrix (closed form: no solver call).

    A matrix that is not positive definite goes to the general solver (which raises
    ``numpy.linalg.LinAlgError`` when it is singular).

    >>> inv_sym3(np.diag([2.0, 4.0, 0.5])).diagonal().tolist()
    [0.5, 0.25, 2.0]
    """
    (a, b, c), (_, d, e), (_, _, f) = m.tolist()
    (c00, c01, c02, c11, c12, c22), det = sym3_adjugate(a, b, c, d, e, f)
    if not (math.isfinite(det) and det > 0.0):
        return np.asarray(np.linalg.inv(m), dtype=np.float64)
    k = 1.0 / det
    a00, a01, a02, a11, a12, a22 = c00 * k, c01 * k, c02 * k, c11 * k, c12 * k, c22 * k
    return np.array([[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]], dtype=np.float64)


def predict(x: _F64, p: _F64, dx: float, dy: float, dth: float, q: _F64) -> tuple[_F64, _F64]:
    """The state and covariance seen from the body moved by ``(dx, dy, dth)``.

    ``q`` (3,): the process noise variances added to the diagonal.
    """
    d, psi, kappa, sig = predict_path(float(x[0]), float(x[1]), float(x[2]), dx, dy, dth)
    f = np.array([[1.0, sig, 0.5 * sig * sig], [0.0, 1.0, sig], [0.0, 0.0, 1.0]])
    p_new = f @ p @ f.T
    p_new.ravel()[::4] += q  # the diagonal (p_new is a fresh C-ordered array)
    return np.array([d, psi, kappa]), p_new


def innovation(x: _F64, p: _F64, z: _F64, chord: tuple[float, float], r: _F64) -> Innovation:
    """Gate terms of measurement ``z`` (noise variances ``r``) of the chord ``chord``."""
    z_pred, h = chord_measurement(x, *chord)
    innov = z - z_pred
    s_mat = h @ p @ h.T
    s_mat.ravel()[::4] += r
    s_inv = inv_sym3(s_mat)
    return Innovation(h, innov, s_inv, float(innov @ s_inv @ innov))


def update(x: _F64, p: _F64, gate: Innovation, r: _F64) -> tuple[_F64, _F64]:
    """The state and covariance after fusing the measurement of ``gate`` (noise ``r``)."""
    gain = p @ gate.h.T @ gate.s_inv  # (3, 3)
    i_k = _EYE3 - gain @ gate.h
    return x + gain @ gate.innov, i_k @ p @ i_k.T + (gain * r) @ gain.T  # Joseph form


def initial_state(
    z: _F64,
    r: _F64,
    chord: tuple[float, float],
    nominal: tuple[float, float],
    curvature_prior_1_m: float,
) -> tuple[_F64, _F64]:
    """The state and covariance that measurement ``z`` (noise ``r``) of ``chord`` alone gives.

    One frame's curvature is the least determined of the three, the more so the shorter the
    stretch it saw (a bend leaving the view, a chunk misread): with a prior
    (``curvature_prior_1_m`` > 0) its noise grows as ``(nominal span / span seen) ** 4``, as a
    fitted second derivative's does, and it is combined with the prior ``N(0, prior^2)`` of the
    trail's curvature (a Kalman update of that component), so that a first frame cannot start
    the estimate on a hairpin.
    """
    sp = curvature_prior_1_m
    if sp > 0:
        ref = nominal[1] - nominal[0]
        r2 = float(r[2]) * max(1.0, ref / max(chord[1] - chord[0], 1e-3)) ** 4
        k = sp * sp / (sp * sp + r2)
        z = np.array([z[0], z[1], k * z[2]])
        r = np.array([r[0], r[1], k * r2])
    x = arc_from_chord(z, *chord)
    _, h = chord_measurement(x, *chord)
    h_inv = np.linalg.inv(h)
    return x, h_inv @ np.diag(r) @ h_inv.T


class ArcKalman:
    """The state of the arc and its covariance (None until the first measurement).

    Args:
        cfg: the improved filter's settings: the process noise per square root metre
            travelled and per square root second, and the curvature prior.
        nominal: the look-ahead chord ``(near_m, far_m)`` the curvature prior refers to.
    """

    def __init__(self, cfg: ImprovedFilterConfig, nominal: tuple[float, float]) -> None:
        self.q_dist = (
            np.array(
                [
                    cfg.process_offset_m_per_sqrt_m,
                    cfg.process_heading_rad_per_sqrt_m,
                    cfg.process_curvature_1_m_per_sqrt_m,
                ]
            )
            ** 2
        )
        self.q_time = cfg.process_per_sqrt_s**2
        self.curvature_prior_1_m = cfg.curvature_prior_1_m
        self.nominal = nominal
        self.x: _F64 | None = None
        self.p: _F64 | None = None

    def reset(self) -> None:
        """Forget the state."""
        self.x = self.p = None

    def predict(self, dx: float, dy: float, dth: float, dt_s: float) -> None:
        """Move the state by the body's displacement over ``dt_s`` (no state: nothing)."""
        if self.x is None or self.p is None:
            return
        q = self.q_dist * math.hypot(dx, dy) + self.q_time * dt_s
        self.x, self.p = predict(self.x, self.p, dx, dy, dth, q)

    def start(self, z: _F64, r: _F64, chord: tuple[float, float]) -> None:
        """Start the state from one measurement (see :func:`initial_state`)."""
        self.x, self.p = initial_state(z, r, chord, self.nominal, self.curvature_prior_1_m)

    def innovation(self, z: _F64, chord: tuple[float, float], r: _F64) -> Innovation:
        """Gate terms of ``z`` against the state (see :func:`innovation`)."""
        assert self.x is not None and self.p is not None
        return innovation(self.x, self.p, z, chord, r)

    def update(self, gate: Innovation, r: _F64) -> None:
        """Fuse the measurement of ``gate`` (see :func:`update`)."""
        assert self.x is not None and self.p is not None
        self.x, self.p = update(self.x, self.p, gate, r)
