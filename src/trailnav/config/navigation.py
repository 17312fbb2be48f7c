"""The camera's and the navigation pipeline's configuration, one frozen dataclass per component."""

from __future__ import annotations

import typing
from dataclasses import dataclass, field
from typing import Literal

from trailnav.config.checks import (
    check_bool,
    check_choice,
    check_fields,
    check_instance,
    check_int,
    check_nonnegative,
    check_number,
    check_positive,
    check_probability,
)
from trailnav.config.limits import check_limits
from trailnav.config.scene import SceneConfig

__all__ = [
    "FILTERS",
    "CameraConfig",
    "CompensationConfig",
    "ControllerConfig",
    "FilterConfig",
    "FilterKind",
    "GeometryConfig",
    "GeometrySpace",
    "ImprovedFilterConfig",
    "NavigationConfig",
    "SceneConfig",
]


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole camera and its mounting on the body.

    Defaults: Intel RealSense D435 colour stream at 640x480 (horizontal field of view about
    69 degrees), 0.30 m above the ground at the front of a 0.40 m body, pitched 20 degrees down so
    that the trail ahead fills the lower image and the horizon sits in the top sixth.
    ``fx_px``... override the field of view when given (calibrated intrinsics).
    """

    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 69.0
    fx_px: float | None = None
    fy_px: float | None = None
    cx_px: float | None = None
    cy_px: float | None = None
    height_m: float = 0.30
    pitch_deg: float = 20.0  # positive: looking down
    roll_deg: float = 0.0  # positive: right side down (REP 103 roll about x)
    forward_offset_m: float = 0.20  # camera ahead of the body centre

    def __post_init__(self) -> None:
        check_int("width_px", self.width_px, lo=2)
        check_int("height_px", self.height_px, lo=2)
        check_number("hfov_deg", self.hfov_deg, lo=1.0, hi=179.0, hi_open=True)
        for name in ("fx_px", "fy_px"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name))
        for name in ("cx_px", "cy_px"):
            if getattr(self, name) is not None:
                check_number(name, getattr(self, name))
        check_positive("height_m", self.height_m, "the camera must be above the ground")
        check_number("pitch_deg", self.pitch_deg, lo=-90.0, hi=90.0, lo_open=True, hi_open=True)
        check_number("roll_deg", self.roll_deg, lo=-90.0, hi=90.0, lo_open=True, hi_open=True)
        check_number("forward_offset_m", self.forward_offset_m)


@dataclass(frozen=True)
class GeometryConfig:
    """Trail geometry: from a class map to edges, midpoints, heading and offset.

    Attributes:
        downsample_width_px: the class map is subsampled (nearest) to about this width first,
            as the paper does, to bound the cost whatever the input resolution.
        row_step_px: distance between sampled rows in the downsampled map.
        min_run_width_px: narrower traversable runs (downsampled px) are noise.
        join_tolerance_px: a run continues the run below if it overlaps it widened by this.
        max_edge_jump_frac: an edge moving by more than this fraction of the run width between
            sampled rows is flagged inconsistent (a blob touching the trail, a gap).
        min_rows: fewer rows than this and the trail counts as not found.
        max_range_m: midpoints farther than this on the ground are not used in metric fits.
        fit_order: polynomial order of the metric fit y(x) used for offset/heading/curvature.
        border_weight: weight of rows whose run touches the image border (edge unknown).
        inconsistent_weight: weight of rows flagged by the edge-jump test.
        reconstructed_weight: weight of rows cut by one image border whose ground midpoint is
            rebuilt from the visible edge and the trail width of the nearest fully visible rows
            (0 disables the rebuild; such rows then keep the biased midpoint at border_weight).
        near_m, far_m: the heading is the chord of the fitted path between these distances
            ahead (clamped into the seen range) and the offset is the path at ``near_m``
            carried back to the body along it: the fit is well determined there and not at the
            body itself, which the camera does not see.
        width_memory_weight: the geometry remembers the trail width from frames that show both
            edges (exponential average with this weight for the newest) and rebuilds one-edge
            rows from it when a frame shows no row with both edges.
        fallback_width_m: trail width assumed for that rebuild when no row shows both edges
            (0: keep the biased midpoints); such rows weigh ``min(reconstructed, border)``.
        start_search_fraction: the start run is looked for in this bottom fraction of the image
            (the first sampled row from the bottom that has a run, nearest the image centre).
        expected_rows_fraction: confidence is full when at least this fraction of the sampled
            rows between the bottom and ``max_range_m`` hold trail (a trail narrows and bends
            out of view before the range limit, so 1.0 would be too strict).
        min_trail_width_m: plausibility terms follow (their product, 1 for a frame that looks
            like a trail, multiplies the command's confidence in the planner; each falls
            linearly to 0; ``TrailObservation.implausible`` names the ones that fell). A trail
            narrower than this (the median width of the rows that show both edges) is not
            walkable (the robot's footprint is 0.25 m wide, and worn meadow and forest trails
            are 0.25-0.6 m); 0 at half of it.
        max_trail_width_m: wider than this it is a meadow, a yard or a floor called traversable,
            not a trail; 0 at 1.5 times it. The simulator's trails are 0.6-2.0 m wide.
        max_width_change_ratio: the width against the one remembered from earlier frames
            (``width_memory_weight``): a ratio (either way) above this falls to 0 at twice it.
        min_width_rows_fraction: the width is judged too narrow, or changed, only when at least
            this fraction of the tracked rows show both edges: a few rows at the far end, where
            the trail narrows behind an occluder or into the distance, do not measure it (with
            the bundled model in closed loop, such frames measured 0.1-0.3 m on trails of
            0.6-2.0 m). Too wide is judged on any rows.
        max_ground_fill_fraction: the traversable fraction of the ground in view, judged on
            the sampled rows within ``max_range_m`` whose view is wider than
            ``max_trail_width_m`` (all rows in range if none is), averaged over the distance
            ahead; above this it falls to 0 at ``zero_ground_fill_fraction``. In the
            simulator's closed loop (oracle, 1.0 m/s) trails fill 0.22-0.69 (median 0.51); a
            meadow called traversable, with a few bushes in the distance, 0.7 or more
            (docs/navigation.md).
        max_trail_curvature_1_m: a trail that bends tighter than this (the curvature of the
            frame's fit, 1 / radius) is taken for one only with doubt, 0 at twice it (the fit's
            own limit is 2 1/m): open ground or grass called traversable, cut by a ragged
            edge, fits as a hairpin. The simulator's trails bend at up to 0.35 1/m and the
            tightest real trail photo in tests/data/real_photos fits at 0.46; with perfect
            perception in closed loop 37 of 396,000 frames fit tighter than 1 1/m (200 trails
            at 0.2-1.0 m/s, docs/results.md). 0: not judged.
        min_seen_length_m: trail seen over less ground than this (nearest to farthest midpoint
            on the ground) is a patch, not a path to follow; 0 at none. In the simulator's
            closed loop (oracle) a trail is seen over 2.2 m or more.
        min_pixel_confidence, full_pixel_confidence: the segmenter's mean per-pixel confidence
            (max softmax probability; 1/3 is chance for 3 classes) inside the tracked trail;
            the term is 0 below the first, 1 above the second (no confidence map: 1).
        start_rows_weight: weight of the start term, ``1 - start_rows_weight * k / K``, where the
            trail starts ``k`` sampled rows above the bottom row and the start is looked for in
            ``K`` rows (``start_search_fraction``): a blob that does not reach the bottom rows is
            not the trail the robot stands on.
    """

    downsample_width_px: int = 160
    row_step_px: int = 2
    min_run_width_px: int = 2
    join_tolerance_px: int = 1
    max_edge_jump_frac: float = 0.35
    min_rows: int = 5
    max_range_m: float = 4.0
    fit_order: int = 2
    border_weight: float = 0.3
    inconsistent_weight: float = 0.3
    reconstructed_weight: float = 0.7
    fallback_width_m: float = 1.0
    width_memory_weight: float = 0.3
    near_m: float = 1.0
    far_m: float = 2.5
    start_search_fraction: float = 0.25
    expected_rows_fraction: float = 0.5
    min_trail_width_m: float = 0.25
    max_trail_width_m: float = 3.0
    max_width_change_ratio: float = 2.0
    min_width_rows_fraction: float = 0.25
    max_ground_fill_fraction: float = 0.7
    zero_ground_fill_fraction: float = 0.85
    min_seen_length_m: float = 1.0
    max_trail_curvature_1_m: float = 1.0
    min_pixel_confidence: float = 0.5
    full_pixel_confidence: float = 0.7
    start_rows_weight: float = 1.0

    def __post_init__(self) -> None:
        check_int("downsample_width_px", self.downsample_width_px, lo=2)
        check_int("row_step_px", self.row_step_px, lo=1)
        check_int("min_run_width_px", self.min_run_width_px, lo=1)
        check_int("join_tolerance_px", self.join_tolerance_px, lo=0)
        check_int("min_rows", self.min_rows, lo=1)
        check_int("fit_order", self.fit_order, lo=0)
        check_positive("max_range_m", self.max_range_m)
        check_fields(
            self,
            check_nonnegative,
            "max_edge_jump_frac",
            "fallback_width_m",
            "near_m",
            "min_trail_width_m",
            "min_seen_length_m",
        )
        check_fields(
            self,
            check_probability,
            "border_weight",
            "inconsistent_weight",
            "reconstructed_weight",
            "width_memory_weight",
            "expected_rows_fraction",
            "min_width_rows_fraction",
            "start_rows_weight",
        )
        check_number(
            "far_m", self.far_m, lo=self.near_m, lo_open=True, hint=f"beyond near_m {self.near_m!r}"
        )
        check_number("start_search_fraction", self.start_search_fraction, 0.0, 1.0, lo_open=True)
        check_number(
            "max_trail_curvature_1_m",
            self.max_trail_curvature_1_m,
            0.0,
            2.0,
            hi_open=True,
            hint="0 (not judged) or below the fit's limit of 2 1/m",
        )
        check_number(
            "max_trail_width_m",
            self.max_trail_width_m,
            lo=self.min_trail_width_m,
            lo_open=True,
            hint=f"wider than min_trail_width_m {self.min_trail_width_m!r}",
        )
        check_number(
            "max_width_change_ratio",
            self.max_width_change_ratio,
            lo=1.0,
            hint="a ratio: 1.5 is half again as wide or narrow",
        )
        check_probability("max_ground_fill_fraction", self.max_ground_fill_fraction)
        check_number(
            "zero_ground_fill_fraction",
            self.zero_ground_fill_fraction,
            lo=self.max_ground_fill_fraction,
            hi=1.0,
            lo_open=True,
            hint=f"above max_ground_fill_fraction {self.max_ground_fill_fraction!r}",
        )
        check_probability("min_pixel_confidence", self.min_pixel_confidence)
        check_number(
            "full_pixel_confidence",
            self.full_pixel_confidence,
            lo=self.min_pixel_confidence,
            hi=1.0,
            lo_open=True,
            hint=f"above min_pixel_confidence {self.min_pixel_confidence!r}",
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

    poly_order: int = 2
    w_new: float = 0.7  # w1 (coefficients)
    yaw_w_new: float = 0.7  # w_hat (yaw)
    history: int = 3  # N: estimates the deviation is measured against
    sigma_yaw_rad: float = 0.5
    sigma_offset_m: float = 0.4
    sigma_offset_px: float = 24.0  # the same, in pixel space (per 160 px of width)
    min_weight: float = 0.3
    max_hold_s: float = 1.0

    def __post_init__(self) -> None:
        check_int("poly_order", self.poly_order, lo=0)
        check_int("history", self.history, lo=1)
        check_fields(self, check_probability, "w_new", "yaw_w_new", "min_weight")
        check_fields(self, check_positive, "sigma_yaw_rad", "sigma_offset_m", "sigma_offset_px")
        check_limits(self, "filter.paper")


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

    sigma_offset_m: float = 0.05  # observation noise at confidence 1
    sigma_heading_rad: float = 0.05
    sigma_curvature_1_m: float = 0.15
    process_offset_m_per_sqrt_m: float = 0.03  # random walk per metre travelled
    process_heading_rad_per_sqrt_m: float = 0.04
    process_curvature_1_m_per_sqrt_m: float = 0.08
    process_per_sqrt_s: float = 0.1  # extra growth with time (unmodelled body motion)
    gate_chi2: float = 11.34  # chi-square, 3 dof, p = 0.99
    max_rejections: int = 3  # more rejected frames than this, mutually consistent: re-initialise
    use_confidence: bool = True
    latency_s: float = 0.0  # predict the estimate forward by this much for the controller
    # Coasting without accepted observations ends at the first of: distance travelled, heading
    # turned, time (for a robot that barely moves); then the estimate is lost.
    max_coast_m: float = 0.75
    max_coast_heading_rad: float = 0.6
    max_coast_s: float = 3.0
    edge_sigma_scale: float = 1.5  # one edge measures the trail this much less precisely
    width_memory: float = 0.3  # weight of a new frame's width in the remembered width
    curvature_prior_1_m: float = 0.5  # prior std of the curvature at (re)initialisation (0: none)
    walk_per_observation_m: float = 0.4  # speed limit: this far per accepted observation (0: off)
    observation_interval_tc_s: float = 2.0  # time constant of the mean interval between them
    edge_point_gate_chi2: float = 6.63  # chi-square, 1 dof, p = 0.99, per edge point (0: off)
    edge_point_sigma_m: float = 0.05  # an edge point's lateral noise on the ground

    def __post_init__(self) -> None:
        check_fields(
            self,
            check_positive,
            "sigma_offset_m",
            "edge_point_sigma_m",
            "sigma_heading_rad",
            "sigma_curvature_1_m",
            "gate_chi2",
        )
        check_fields(
            self,
            check_nonnegative,
            "process_offset_m_per_sqrt_m",
            "process_heading_rad_per_sqrt_m",
            "process_curvature_1_m_per_sqrt_m",
            "process_per_sqrt_s",
            "curvature_prior_1_m",
            "edge_point_gate_chi2",
        )
        check_int("max_rejections", self.max_rejections, lo=0)
        check_bool("use_confidence", self.use_confidence)
        check_number("edge_sigma_scale", self.edge_sigma_scale, lo=1.0)
        check_number("width_memory", self.width_memory, 0.0, 1.0, lo_open=True)
        check_limits(self, "filter.improved")


FilterKind = Literal["none", "paper", "improved"]
#: The path filters, by the name every CLI choice, grid, node parameter and report uses
#: (:func:`trailnav.navigation.make_filter` builds them), with the name a report prints.
FILTERS: dict[str, str] = {
    "none": "learning only",
    "paper": "paper's compensation",
    "improved": "improved filter",
}
assert tuple(FILTERS) == typing.get_args(FilterKind)
GeometrySpace = Literal["metric", "pixel"]


@dataclass(frozen=True)
class FilterConfig:
    """Which path filter runs (a name in :data:`FILTERS`) and each filter's settings."""

    kind: FilterKind = "improved"
    geometry_space: GeometrySpace = "metric"
    pixel_offset_scale_m: float = 0.5  # pixel space: lateral metres at half the image width
    paper: CompensationConfig = field(default_factory=CompensationConfig)
    improved: ImprovedFilterConfig = field(default_factory=ImprovedFilterConfig)

    def __post_init__(self) -> None:
        check_choice("kind", self.kind, FILTERS)
        check_choice("geometry_space", self.geometry_space, typing.get_args(GeometrySpace))
        check_positive("pixel_offset_scale_m", self.pixel_offset_scale_m)
        check_instance("paper", self.paper, CompensationConfig)
        check_instance("improved", self.improved, ImprovedFilterConfig)


@dataclass(frozen=True)
class ControllerConfig:
    """Velocity controller and trail-lost behaviour.

    Attributes:
        speed_m_s: forward speed asked by the user (0.2-1.0 m/s for the paper's robot).
        k_lateral_1_s: lateral velocity per metre of offset.
        k_heading_1_s: yaw rate per radian of heading error.
        k_offset_yaw_1_ms: yaw rate per metre of offset per m/s of speed (steers back gently).
        curvature_feedforward: fraction of vx * curvature added to the yaw rate.
        heading_lookahead_m: where an estimate gives the path at the body (the improved
            filter), the heading is taken this far along the arc (0: the tangent at the body).
            0.8 m and 0.4 m give the same mean lateral error, 0.8 m the smaller largest
            errors, both less than the tangent (perfect perception; docs/navigation.md).
        max_lateral_accel_m_s2: curves are taken at v <= sqrt(a / |curvature|).
        min_confidence: below this the command is marked degraded and slowed.
        implausible_speed_fraction, implausible_plausibility: an estimate whose plausibility
            is below ``implausible_plausibility`` (the frame does not look like a trail) walks
            at most ``implausible_speed_fraction`` of ``speed_m_s``, DEGRADED. Milder doubt
            slows through the confidence, which the plausibility multiplies.
        yaw_floor_fraction, full_yaw_confidence: the yaw rate is at most
            ``max_yaw_rate_rad_s * max(yaw_floor_fraction, min(p, c / full_yaw_confidence))``
            with ``p`` the estimate's plausibility (the geometry's: how far the frame looks
            like a trail) and ``c`` its confidence (which ``p`` multiplies): what does not look
            like a trail, or is barely seen, is never steered hard (0.36 rad/s at 0). A
            plausible trail at ``c >= full_yaw_confidence`` is steered as hard as it needs:
            the bundled model is unsure of real trails too (confidence 0.1-0.3 on hard ones),
            and a bound that falls with ``c`` up to ``min_confidence`` (0.3) holds the robot to
            0.56 rad/s in a bend that needs 1.0 (docs/navigation.md).
        lost_slow_fraction: speed fraction while searching for a lost trail.
        lost_stop_after_s: trail lost longer than this: stop (zero velocity).
        lost_yaw_decay_s: while searching, the last yaw rate decays with this time constant.
        nominal_period_s: time step assumed for the rate limits of the first command (and after
            the clock goes backwards); 0.25 s is the paper's 4 Hz perception.
        max_lateral_m_s, max_yaw_rate_rad_s: command limits.
        max_lateral_per_forward: while tracking, |vy| is also at most this times the forward
            speed the command walks at, after slowing for curves and low confidence (0: no such
            limit), so the body side-steps at most this far per metre walked, at any speed.
            At 0.2 m/s the lateral term (up to 0.35 m/s) would outrun the walk and, fed a
            look-ahead offset (learning only, the paper's filter: the chord's offset, 0.3-0.4 m
            outwards in a 0.3 1/m bend), step the body off the outside of S-bends
            (docs/navigation.md). The speed is taken before the rate limit, not the forward
            speed still ramping up from standstill (a start, a reset): a robot started off the
            centreline needs to side-step faster than that.
        max_forward_accel_m_s2, max_lateral_accel_cmd_m_s2, max_yaw_accel_rad_s2: rate limits
            of the vx, vy and yaw-rate commands (per second of frame time).
    """

    speed_m_s: float = 0.6
    k_lateral_1_s: float = 0.8
    k_heading_1_s: float = 1.8
    k_offset_yaw_1_ms: float = 0.3
    curvature_feedforward: float = 1.0
    heading_lookahead_m: float = 0.8
    max_lateral_m_s: float = 0.35
    max_yaw_rate_rad_s: float = 1.2
    max_forward_accel_m_s2: float = 1.0
    max_lateral_accel_cmd_m_s2: float = 2.0  # rate limit of the vy command
    max_yaw_accel_rad_s2: float = 4.0  # rate limit of the yaw-rate command
    max_lateral_per_forward: float = 0.5  # |vy| <= this * vx while tracking (0: off)
    max_lateral_accel_m_s2: float = 0.6
    min_speed_fraction: float = 0.3
    implausible_speed_fraction: float = 0.5
    implausible_plausibility: float = 0.5
    min_confidence: float = 0.3
    yaw_floor_fraction: float = 0.3
    full_yaw_confidence: float = 0.15
    lost_slow_fraction: float = 0.3
    lost_stop_after_s: float = 1.5
    lost_yaw_decay_s: float = 0.5
    nominal_period_s: float = 0.25

    def __post_init__(self) -> None:
        check_limits(self, "controller")
        check_fields(
            self,
            check_probability,
            "min_speed_fraction",
            "implausible_speed_fraction",
            "implausible_plausibility",
            "min_confidence",
            "yaw_floor_fraction",
            "lost_slow_fraction",
            "full_yaw_confidence",
        )


@dataclass(frozen=True)
class NavigationConfig:
    """Everything between a class map and a velocity command."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    geometry: GeometryConfig = field(default_factory=GeometryConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)

    def __post_init__(self) -> None:
        check_instance("camera", self.camera, CameraConfig)
        check_instance("geometry", self.geometry, GeometryConfig)
        check_instance("filter", self.filter, FilterConfig)
        check_instance("controller", self.controller, ControllerConfig)
        check_instance("scene", self.scene, SceneConfig)
