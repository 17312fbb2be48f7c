"""The paper's trajectory compensation (Sec. V), registered as ``filter.kind: paper``.

Each frame the midpoint sequence is fitted with a polynomial, and the coefficients and the yaw
are blended with the previous frame's:

    beta_t  = w1 * beta_new + w2 * beta_{t-1},        w1 + w2 = 1
    alpha_t = w_hat * alpha_new + w * alpha_{t-1},    w_hat + w = 1

where ``w1`` and ``w_hat`` are attenuated when the new estimate deviates from the mean of the last
``history`` blended estimates (see :class:`~trailnav.config.CompensationConfig`).

Readings of the paper where its text is ambiguous (documented choices):

- **Fit space and P matrix.** The paper's ``P`` is an ``n x n`` Vandermonde matrix of the point
  index ``p = 0..n-1`` whose rows run from ``p^1`` to ``p^n`` while ``beta`` starts at
  ``beta_0``, and ``n`` is both the number of points and the order. We read it as the usual
  least-squares polynomial fit with columns ``p^0..p^order`` over all ``N`` tracked midpoints
  (``beta = pinv(P) y``; ``P^-1`` only exists for ``N = order + 1``). In **pixel** space the
  abscissa is the paper's index ``p`` (0 at the bottom tracked row, +1 per sampled row upwards)
  and the ordinate is the midpoint's lateral pixel position ``(W - 1) / 2 - u`` (left +, so a
  mirrored image gives exactly negated coefficients). In **metric** space it is ``y(x)`` of the
  ground-plane midpoints (body frame), the same quantity trailnav's own fit uses.
- **Index shift.** Eq. (4) ``beta_p^{t+1} = w1 beta_{p+1}^{t+1} + w2 beta_{p+1}^t`` shifts the
  index on the right-hand side; we read it as a typo (same index ``p`` on both sides).
- **alpha-hat.** In eq. (5) ``alpha_hat_{t_j}`` is the new frame's yaw from eq. (1) and ``alpha``
  the previous blended value, mirroring eq. (4).
- **Attenuation.** "If alpha or y deviates a lot from the history records, the weight for this
  updated term will be attenuated": one attenuation factor from both deviations (a frame where
  grass is taken for trail usually moves both), applied to both ``w1`` and ``w_hat``.
- **Outputs.** ``heading_error_rad`` is the blended alpha in REP 103 sign (left +; the pixel
  formula's sign is flipped since it is positive to the right of the image). Metric space:
  ``lateral_offset_m`` is the blended polynomial at the body origin ``y(0)`` and
  ``curvature_1_m`` its curvature there. Pixel space: the blended polynomial at the bottom row
  ``p = 0`` in pixels, times ``pixel_offset_scale_m / (W / 2)`` (metres at half the image width);
  curvature 0 (a pixel polynomial has no metric curvature). Pixel space is the paper
  experiment's (:class:`~trailnav.config.PixelGeometryConfig`, given to the filter as
  ``pixel``); without it the filters fit on the ground plane, as on the robot.
- **Missing frames.** The paper does not say; the last blended estimate is held for
  ``max_hold_s`` (the robot keeps its last command), then the estimate becomes invalid and the
  next observation restarts the blend. "Learning only" has no memory: no trail, no estimate.

The robot's own motion is not used (that is what trailnav's improved filter adds). The
"learning only" baseline (:mod:`~trailnav.navigation.filters.learning`) is the same per-frame
computation without blending.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt

from trailnav.config import FilterConfig, GeometryConfig, PixelGeometryConfig
from trailnav.navigation.filters.registry import register_filter
from trailnav.navigation.fits import chord_span, fit_path, path_at_body
from trailnav.types import BodyMotion, PathEstimate, TrailObservation

__all__ = [
    "PaperCompensation",
    "PaperMeasurement",
    "attenuation",
    "paper_measurement",
]

_REFERENCE_WIDTH_PX = 160.0  # sigma_offset_px is given per 160 px of image width


def attenuation(dev_offset: float, sigma_offset: float, dev_yaw: float, sigma_yaw: float) -> float:
    """Attenuation of a new estimate's weight, in (0, 1]: 1 inside the dead zone, then 1 / q2.

    ``q2 = (d_y / sigma_y) ** 2 + (d_alpha / sigma_alpha) ** 2`` is the squared deviation from
    the mean of the recent estimates, normalised by the deviations a normal frame may have.

    >>> attenuation(0.0, 0.1, 0.0, 0.1)
    1.0
    >>> attenuation(0.1, 0.1, 0.0, 0.1)
    1.0
    >>> round(attenuation(0.3, 0.1, 0.0, 0.1), 4)
    0.1111
    """
    q2 = (dev_offset / sigma_offset) ** 2 + (dev_yaw / sigma_yaw) ** 2
    return 1.0 if q2 <= 1.0 else 1.0 / q2


class PaperMeasurement:
    """One frame's polynomial and yaw in the filter's space (before blending).

    Attributes:
        coeffs: (order + 1,) polynomial coefficients, lowest order first.
        alpha: yaw, REP 103 sign (left +).
        scale_m: metres per unit of the polynomial's value (1 in metric space).
    """

    __slots__ = ("alpha", "coeffs", "scale_m", "x_range")

    def __init__(
        self,
        coeffs: npt.NDArray[np.float64],
        alpha: float,
        scale_m: float,
        x_range: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.coeffs = coeffs
        self.alpha = alpha
        self.scale_m = scale_m
        self.x_range = x_range  # metric space: the forward distances the fit saw


def _lstsq_poly(
    p: npt.NDArray[np.float64], q: npt.NDArray[np.float64], order: int
) -> npt.NDArray[np.float64]:
    """Unweighted least squares with the paper's P (columns p^0..p^order), order fallback."""
    return fit_path(p, q, np.ones_like(p), order)


def paper_measurement(
    obs: TrailObservation, order: int, pixel: PixelGeometryConfig | None = None
) -> PaperMeasurement | None:
    """The paper's per-frame polynomial fit and yaw, or None if the observation is unusable.

    Unweighted least squares, as in the paper. Metric space (``pixel`` None) uses the midpoints
    that are on the ground within range and carry weight (rows cut by both image borders carry
    no centre information); pixel space uses every tracked midpoint.
    """
    if not obs.found:
        return None
    p_order = order
    if pixel is None:
        sel = obs.ground_valid & (obs.weights > 0)
        if np.count_nonzero(sel) < 2:
            sel = obs.ground_valid
        if np.count_nonzero(sel) < 2:
            return None
        pts = obs.mid_body_m[sel]
        x_range = (float(pts[:, 0].min()), float(pts[:, 0].max()))
        # A fit is trusted only over the distances it saw; blended into later frames it is
        # evaluated elsewhere, so a frame that saw a short stretch (a chunk of trail missing,
        # a sharp bend) must not contribute a curvature it could not measure.
        span = x_range[1] - x_range[0]
        order = min(order, 2 if span >= 1.2 else (1 if span >= 0.4 else 0))
        coeffs = np.zeros(p_order + 1)
        coeffs[: order + 1] = _lstsq_poly(pts[:, 0], pts[:, 1], order)
        return PaperMeasurement(coeffs, obs.heading_error_rad, 1.0, x_range)
    n = obs.mid_u.size
    if n < 2:
        return None
    p = np.arange(n, dtype=np.float64)
    q = (obs.image_width - 1) / 2.0 - obs.mid_u  # lateral pixels, left +
    coeffs = _lstsq_poly(p, q, order)
    return PaperMeasurement(
        coeffs, -obs.yaw_pixel_rad, pixel.pixel_offset_scale_m / (obs.image_width / 2)
    )


def _median(values: list[float]) -> float:
    """The median of a short list (``np.median``'s call overhead is a hundred times more)."""
    v = sorted(values)
    m = len(v)
    return 0.5 * (v[(m - 1) // 2] + v[m // 2])


@register_filter("paper")
class PaperCompensation:
    """The paper's trajectory compensation with deviation attenuation.

    Args:
        cfg: filter settings; ``cfg.paper`` holds the weights.
        geometry: the geometry settings; their ``near_m, far_m`` are the reference distances
            of the metric fit (default: :class:`~trailnav.config.GeometryConfig`'s).
        blend: False gives "learning only": the same per-frame computation without memory.
        pixel: fit in the paper's pixel space with these settings (None: on the ground plane).

    Attributes:
        last_weights: ``(w1, w2, w_hat, w)`` used in the latest update (for logging and tests).
    """

    PIXEL_SPACE = True  # make_filter passes it an experiment's pixel geometry

    def __init__(
        self,
        cfg: FilterConfig,
        geometry: GeometryConfig | None = None,
        *,
        blend: bool = True,
        pixel: PixelGeometryConfig | None = None,
    ) -> None:
        self.cfg = cfg
        self.geometry = geometry or GeometryConfig()
        self.pixel = pixel
        self.blend = blend
        self.reset()

    def reset(self) -> None:
        """Forget everything (the next observation starts afresh)."""
        self._coeffs: npt.NDArray[np.float64] | None = None
        self._alpha = 0.0
        self._scale_m = 1.0
        self._x_range = (0.0, 0.0)
        self._conf = 0.0
        self._last_used_s: float | None = None
        self._history: deque[tuple[float, float]] = deque(maxlen=self.cfg.paper.history)
        self.last_weights = (1.0, 0.0, 1.0, 0.0)

    def _estimate(self, stamp_s: float, accepted: bool) -> PathEstimate:
        if self._coeffs is None:
            return PathEstimate(False, 0.0, 0.0, 0.0, 0.0, stamp_s, accepted=False)
        c = self._coeffs
        offset, curvature = self._offset_curvature(c)
        g = self.geometry
        return PathEstimate(
            valid=True,
            lateral_offset_m=offset,
            heading_error_rad=self._alpha,
            curvature_1_m=curvature,
            confidence=self._conf,
            stamp_s=stamp_s,
            accepted=accepted,
            coeffs=tuple(float(v) for v in c),
            chord_m=chord_span(g.near_m, g.far_m, *self._x_range)
            if self.pixel is None
            else (g.near_m, g.far_m),
        )

    def _offset_curvature(self, c: npt.NDArray[np.float64]) -> tuple[float, float]:
        """The polynomial's lateral offset at the body (m) and curvature.

        Pixel space: the value at the bottom tracked row (p = 0), scaled to metres. Metric
        space: the fit at ``near_m`` carried back to the body along the fit's chord (see
        :func:`~trailnav.navigation.fits.path_at_body`; the fit's own value at ``x = 0``
        is an extrapolation beyond what the camera sees).
        """
        if self.pixel is not None:
            return float(c[0]) * self._scale_m, 0.0
        lo, hi = self._x_range
        g = self.geometry
        offset, _, curvature = path_at_body(c, g.near_m, g.far_m, lo, hi)
        return offset, curvature

    def update(
        self, obs: TrailObservation | None, stamp_s: float, motion: BodyMotion | None = None
    ) -> PathEstimate:
        """Fuse one frame's observation (None: no frame or no segmentation) at ``stamp_s``.

        ``motion`` is accepted for interface compatibility and not used (the paper does not).
        """
        del motion
        p = self.cfg.paper
        meas = paper_measurement(obs, p.poly_order, self.pixel) if obs is not None else None
        if meas is not None and not all(
            math.isfinite(v) for v in (*meas.coeffs.tolist(), meas.alpha)
        ):
            meas = None
        if meas is None:
            held = (
                self.blend
                and self._coeffs is not None
                and self._last_used_s is not None
                and 0.0 <= stamp_s - self._last_used_s <= p.max_hold_s
            )
            if not held:
                self.reset()
            return self._estimate(stamp_s, accepted=False)

        assert obs is not None
        self._x_range = meas.x_range
        new_off = self._offset_curvature(meas.coeffs)[0] / meas.scale_m
        if not self.blend or self._coeffs is None or not self._history:
            w1 = w_hat = 1.0
        elif len(self._history) < p.history:
            # No history record yet to judge a deviation by (just started, or after the trail
            # was lost): plain blending. Judging against one or two frames locks onto an
            # outlier that happens to come first.
            w1, w_hat = p.w_new, p.yaw_w_new
        else:
            sigma_off = (
                p.sigma_offset_m
                if self.pixel is None
                else self.pixel.sigma_offset_px * obs.image_width / _REFERENCE_WIDTH_PX
            )
            # The reference: the median of the last N per-frame estimates (robust to the very
            # outliers it is there to catch; blended values would lock out a real change).
            ref_off = _median([h[0] for h in self._history])
            ref_yaw = _median([h[1] for h in self._history])
            att = attenuation(new_off - ref_off, sigma_off, meas.alpha - ref_yaw, p.sigma_yaw_rad)
            w1 = max(min(p.min_weight, p.w_new), p.w_new * att)
            w_hat = max(min(p.min_weight, p.yaw_w_new), p.yaw_w_new * att)
        if self._coeffs is None or w1 >= 1.0:
            coeffs = meas.coeffs.copy()
        else:
            coeffs = w1 * meas.coeffs + (1.0 - w1) * self._coeffs
        alpha = meas.alpha if w_hat >= 1.0 else w_hat * meas.alpha + (1.0 - w_hat) * self._alpha
        self.last_weights = (w1, 1.0 - w1, w_hat, 1.0 - w_hat)
        self._coeffs = coeffs
        self._alpha = alpha
        self._scale_m = meas.scale_m
        self._x_range = meas.x_range
        self._conf = obs.confidence
        self._last_used_s = stamp_s
        self._history.append((new_off, meas.alpha))
        return self._estimate(stamp_s, accepted=True)
