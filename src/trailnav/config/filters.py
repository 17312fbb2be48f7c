"""The path filters' configuration: which filter runs, and each filter's settings.

:class:`PixelGeometryConfig` is not part of it: the paper's pixel-space geometry is an
experiment's setting (the paper experiment's geometry ablation), which the experiment passes to
the filters it builds; the robot's filters work on the ground plane.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, field
from typing import ClassVar, Literal

from trailnav.config.params import check_params, param

__all__ = [
    "FILTERS",
    "CompensationConfig",
    "FilterConfig",
    "FilterKind",
    "ImprovedFilterConfig",
    "PixelGeometryConfig",
]

_W = (0.0, 1.0)  # a weight or a fraction
_POSITIVE = (0.0, None)  # with lo_open=True
# Where the paper-only switches went (a navigation YAML naming one is refused with this).
_PIXEL_MOVED = (
    "moved out of the navigation configuration: the paper's pixel-space geometry is an "
    "experiment's setting, not the robot's; give the experiment pixel_geometry{key} instead "
    "(ExperimentConfig, or trailnav sim --geometry pixel)"
)


@dataclass(frozen=True)
class CompensationConfig:
    """The paper's trajectory compensation (Sec. V).

    ``beta = w1 * beta_new + w2 * beta_prev`` with ``w2 = 1 - w1`` and
    ``alpha = w_hat * alpha_new + w * alpha_prev`` with ``w = 1 - w_hat``. Both new-term weights
    are multiplied by one attenuation factor of the normalised deviation
    ``q2 = (d_y / sigma_offset) ** 2 + (d_alpha / sigma_yaw) ** 2``: 1 while ``q2 <= 1`` and
    ``1 / q2`` beyond (a dead zone, then a Cauchy-like fall-off), where ``d_y`` and ``d_alpha``
    are the new frame's offset and yaw minus the median of the last ``history`` per-frame
    (unblended) estimates: "the history records" of the paper, read as the network's own
    recent estimates, so that one outlier barely moves the reference and a real change of the
    trail is followed within ``history`` frames (a reference made of blended values locks out
    a real change once the blend has drifted). Until ``history`` estimates exist (at the start,
    after the trail was lost) there is no record to judge by and the blend is plain.
    The sigmas are thus the deviations a normal frame may have at full weight; a frame with
    three times that weighs a ninth. The result is floored at ``min_weight`` so the filter can
    still follow a real change. Without a usable frame the last estimate is held for
    ``max_hold_s``, then it is invalid.

    The fall-off is not Gaussian: ``exp(-q2 / 2)`` attenuates the ordinary changes of a
    curving trail as well (the history is not moved by the robot's own motion) and makes the
    filter lag until the robot leaves the trail, at 1 m/s even with perfect perception.

    The paper gives no magnitudes. The defaults (0.4 m / 0.5 rad, floor 0.3) attenuate only
    frames far from the recent median, and never below a weight of 0.3: the blended estimate is
    in the body frame and is not moved by the robot's motion, so a frame weighted far down
    leaves a stale estimate in force while the robot walks on. Tighter settings (0.2 m /
    0.25 rad, floor 0.05) make the blend stand nearly still (docs/navigation.md).
    """

    poly_order: int = param(2, "", (0, None), help="polynomial order of the per-frame fit")
    w_new: float = param(0.7, "", _W, help="w1: the new frame's weight in the coefficients")
    yaw_w_new: float = param(0.7, "", _W, help="w_hat: the new frame's weight in the yaw")
    history: int = param(
        3, "", (1, None), help="N: per-frame estimates the deviation is measured against"
    )
    sigma_yaw_rad: float = param(
        0.5, "rad", _POSITIVE, lo_open=True, help="yaw deviation a normal frame may have"
    )
    sigma_offset_m: float = param(
        0.4, "m", _POSITIVE, lo_open=True, help="offset deviation a normal frame may have"
    )
    min_weight: float = param(0.3, "", _W, help="the attenuated weights' floor")
    max_hold_s: float = param(
        1.0, "s", (0.0, 10.0), help="the paper's filter holds its estimate this long"
    )

    MOVED_KEYS: ClassVar[dict[str, str]] = {
        "sigma_offset_px": _PIXEL_MOVED.format(key=".sigma_offset_px")
    }

    def __post_init__(self) -> None:
        check_params(self)


@dataclass(frozen=True)
class ImprovedFilterConfig:
    """trailnav's filter: motion-predicted estimate, innovation gate, confidence, latency.

    State: lateral offset (m), heading (rad), curvature (1/m) of the trail relative to the body.
    Between frames the estimate is moved by the robot's own motion; a new observation is fused
    (Kalman update) unless its innovation's Mahalanobis distance exceeds the chi-square gate.
    Rejected observations re-initialise the estimate only when they agree with each other: more
    than ``max_rejections`` rejected frames (net of the accepted ones since, see the rival votes
    below), each within the gate of the one before it (moved by the robot's motion), mean the
    trail really is elsewhere (the estimate diverged); rejected frames that disagree with each
    other are faults and are ignored.

    Edge hypotheses: when the midline measurement falls beyond the gate, the trail is measured
    again from its left edge alone and from its right edge alone, with the width remembered from
    accepted midline and edge-point frames (``width_memory`` weighs each new one); the one
    nearer the prediction is fused instead of the midline, with its noise scaled by
    ``edge_sigma_scale`` squared, if it passes the gate. Grass taken for trail on one side (a
    patch against the edge, the verge along it) widens the trail and leaves the other edge in
    place; this is data association between the explanations of a too-wide trail, not a looser
    gate.

    Edge points: each row's left and right edge on the ground is also gated on its own against
    the predicted edge (the predicted centreline half the remembered width to its side; 1 dof,
    ``edge_point_gate_chi2``, with the prediction's variance at that distance plus
    ``edge_point_sigma_m`` squared), and the centreline is rebuilt from the edges inside (a
    row's midpoint where both are, half the width inside the one that is, weighed down by
    ``edge_sigma_scale`` squared). When the frame's midline passes the frame's gate, this
    cleaned centreline is fused instead, if it passes too: grass taken for trail near the robot
    moves some rows of one edge, and the filter keeps the rest of the frame instead of its bias.
    When the midline fails, the cleaned centreline is one more explanation beside the two edge
    hypotheses, and the one nearest the prediction that passes is fused. Far ahead the
    prediction is uncertain (its curvature), so false edges there pass their gate; that part of
    the frame is then no cleaner than its midline. The predicted edges use the near-body
    parabola of the arc (``y = d + tan(psi) x + kappa x^2 / 2``), which in a bend walked at an
    angle departs from the arc by a decimetre within 2 m. With fewer than half the rows that
    show an edge (or than ``min_rows``) inside, there is no cleaned centreline. 0 turns it off.

    Rival votes: the rejected observations that agree with each other form a rival estimate, and
    an accepted frame takes one vote from it instead of clearing it, so the rival wins when its
    votes, net of the accepted frames since it appeared, exceed ``max_rejections``, not only
    after more than that many rejected frames in a row. The case it is for: in a bend a
    segmenter sees the turned trail in two frames of three and the heading before the bend in
    the third, which the gate accepts each time, so rejections in a row never reach the limit
    and, without votes, the estimate stays on the heading before the bend until the robot leaves
    the trail. Alternating frames (one vote each way) never flip the estimate.

    Observation-rate governor: the estimate is only as good as the observations behind it, and
    between two accepted observations the robot walks on the prediction alone. The filter keeps
    the mean interval between accepted observations (time-weighted, time constant
    ``observation_interval_tc_s``; the current interval counts as soon as it is longer than the
    mean) and reports as its speed limit ``walk_per_observation_m`` divided by it: with every
    frame accepted at 4 Hz that is 1.6 m/s (no limit at the robot's speeds); when half the
    frames are dropped or rejected, the robot walks slower, so each accepted frame still covers
    the same distance of trail. 0 turns it off.

    ``curvature_prior_1_m``: at (re)initialisation the frame's curvature, whose noise is scaled
    by ``(chord / span seen) ** 4``, is combined with a zero-mean prior of this standard
    deviation. Without it, a frame that saw half a metre of trail can fit the 2 1/m bound, and a
    filter re-initialised on it steers off at a heading beyond 1 rad.
    """

    sigma_offset_m: float = param(
        0.05, "m", _POSITIVE, lo_open=True, help="observation noise of the offset at confidence 1"
    )
    sigma_heading_rad: float = param(
        0.05, "rad", _POSITIVE, lo_open=True, help="observation noise of the heading"
    )
    sigma_curvature_1_m: float = param(
        0.15, "1/m", _POSITIVE, lo_open=True, help="observation noise of the curvature"
    )
    process_offset_m_per_sqrt_m: float = param(
        0.03, "m/sqrt(m)", (0.0, None), help="random walk of the offset per metre travelled"
    )
    process_heading_rad_per_sqrt_m: float = param(
        0.04, "rad/sqrt(m)", (0.0, None), help="random walk of the heading per metre travelled"
    )
    process_curvature_1_m_per_sqrt_m: float = param(
        0.08, "1/m/sqrt(m)", (0.0, None), help="random walk of the curvature per metre"
    )
    process_per_sqrt_s: float = param(
        0.1, "1/sqrt(s)", (0.0, None), help="extra growth with time (unmodelled body motion)"
    )
    gate_chi2: float = param(
        11.34, "", _POSITIVE, lo_open=True, help="innovation gate, chi-square 3 dof (p = 0.99)"
    )
    max_rejections: int = param(
        3, "", (0, None), help="more mutually consistent rejected frames: re-initialise"
    )
    use_confidence: bool = param(True, help="scale the observation noise by the confidence")
    latency_s: float = param(0.0, "s", (0.0, 2.0), help="the estimate is predicted this far ahead")
    # Coasting without accepted observations ends at the first of: distance travelled, heading
    # turned, time (for a robot that barely moves); then the estimate is lost.
    max_coast_m: float = param(
        0.75, "m", (0.0, 5.0), lo_open=True, help="the estimate coasts at most this far"
    )
    max_coast_heading_rad: float = param(
        0.6,
        "rad",
        (0.0, math.pi),
        lo_open=True,
        help="the estimate coasts through at most this much turn",
    )
    max_coast_s: float = param(
        3.0, "s", (0.0, 10.0), lo_open=True, help="the estimate coasts at most this long"
    )
    edge_sigma_scale: float = param(
        1.5, "", (1.0, None), help="one edge measures the trail this much less precisely"
    )
    width_memory: float = param(
        0.3, "", _W, lo_open=True, help="weight of a new frame's width in the remembered width"
    )
    curvature_prior_1_m: float = param(
        0.5, "1/m", (0.0, None), help="prior std of the curvature at (re)initialisation (0: none)"
    )
    walk_per_observation_m: float = param(
        0.4, "m", (0.0, 5.0), help="the speed governor: this far per accepted frame (0: off)"
    )
    observation_interval_tc_s: float = param(
        2.0,
        "s",
        (0.0, 30.0),
        lo_open=True,
        help="time constant of the observation interval",
    )
    edge_point_gate_chi2: float = param(
        6.63, "", (0.0, None), help="gate of each edge point, chi-square 1 dof (0: off)"
    )
    edge_point_sigma_m: float = param(
        0.05, "m", _POSITIVE, lo_open=True, help="an edge point's lateral noise on the ground"
    )

    def __post_init__(self) -> None:
        check_params(self)


FilterKind = Literal["none", "paper", "improved"]
#: The path filters, by the name every CLI choice, grid, node parameter and report uses
#: (:func:`trailnav.navigation.make_filter` builds them), with the name a report prints.
FILTERS: dict[FilterKind, str] = {
    "none": "learning only",
    "paper": "paper's compensation",
    "improved": "improved filter",
}
assert tuple(FILTERS) == typing.get_args(FilterKind)


@dataclass(frozen=True)
class FilterConfig:
    """Which path filter runs (a name in :data:`FILTERS`) and each filter's settings."""

    kind: FilterKind = param(
        "improved", help="path filter: none (learning only), paper or improved"
    )
    paper: CompensationConfig = field(default_factory=CompensationConfig)
    improved: ImprovedFilterConfig = field(default_factory=ImprovedFilterConfig)

    MOVED_KEYS: ClassVar[dict[str, str]] = {
        "geometry_space": _PIXEL_MOVED.format(key=""),
        "pixel_offset_scale_m": _PIXEL_MOVED.format(key=".pixel_offset_scale_m"),
    }

    def __post_init__(self) -> None:
        check_params(self)


@dataclass(frozen=True)
class PixelGeometryConfig:
    """The paper's pixel-space geometry, for its two filters (learning only and compensation).

    The paper fits its polynomial to the midpoints' pixel columns against the row index and
    takes its yaw from the pixel formula; trailnav's filters work on the ground plane. This is
    the paper experiment's, not the robot's: an experiment that compares the two passes it to the
    filters it builds (``pixel_geometry`` of :class:`~trailnav.experiments.grid.ExperimentConfig`;
    None there, as on the robot, is the metric geometry).
    """

    pixel_offset_scale_m: float = param(
        0.5,
        "m",
        _POSITIVE,
        lo_open=True,
        help="lateral metres at half the image width (the pixel offset's scale)",
    )
    sigma_offset_px: float = param(
        24.0,
        "px",
        _POSITIVE,
        lo_open=True,
        help="the compensation's offset deviation in pixels, per 160 px of image width",
    )

    def __post_init__(self) -> None:
        check_params(self)
