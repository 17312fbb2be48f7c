"""The trail geometry's configuration: from a class map to edges, midpoints, heading, offset."""

from __future__ import annotations

from dataclasses import dataclass

from trailnav.config.checks import check_number
from trailnav.config.params import check_params, param

__all__ = ["GeometryConfig"]

_W = (0.0, 1.0)  # a weight or a fraction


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

    downsample_width_px: int = param(
        160, "px", (2, None), help="the class map is subsampled to about this width first"
    )
    row_step_px: int = param(2, "px", (1, None), help="sampled rows, downsampled px apart")
    min_run_width_px: int = param(
        2, "px", (1, None), help="narrower traversable runs (downsampled px) are noise"
    )
    join_tolerance_px: int = param(
        1, "px", (0, None), help="a run continues the run below if it overlaps it widened by this"
    )
    max_edge_jump_frac: float = param(
        0.35, "", (0.0, None), help="an edge jumping by more of the run width is inconsistent"
    )
    min_rows: int = param(5, "", (1, None), help="fewer tracked rows: the trail is not found")
    max_range_m: float = param(
        4.0, "m", (0.0, None), lo_open=True, help="midpoints farther ahead are not fitted"
    )
    fit_order: int = param(2, "", (0, None), help="polynomial order of the metric fit y(x)")
    border_weight: float = param(0.3, "", _W, help="weight of rows touching the image border")
    inconsistent_weight: float = param(
        0.3, "", _W, help="weight of rows flagged by the edge-jump test"
    )
    reconstructed_weight: float = param(
        0.7, "", _W, help="weight of one-edge rows rebuilt from the trail width (0: no rebuild)"
    )
    fallback_width_m: float = param(
        1.0, "m", (0.0, None), help="trail width for the rebuild when none is known (0: none)"
    )
    width_memory_weight: float = param(
        0.3, "", _W, help="weight of the newest frame in the remembered trail width"
    )
    near_m: float = param(1.0, "m", (0.0, None), help="the heading chord starts this far ahead")
    far_m: float = param(
        2.5, "m", (0.0, None), lo_open=True, help="the heading chord ends this far ahead"
    )
    start_search_fraction: float = param(
        0.25, "", _W, lo_open=True, help="the start run is looked for in this bottom fraction"
    )
    expected_rows_fraction: float = param(
        0.5, "", _W, help="confidence is full with trail in this fraction of the rows in range"
    )
    min_trail_width_m: float = param(
        0.25, "m", (0.0, None), help="a narrower trail is not walkable (doubted)"
    )
    max_trail_width_m: float = param(
        3.0, "m", (0.0, None), lo_open=True, help="a wider trail is open ground (doubted)"
    )
    max_width_change_ratio: float = param(
        2.0, "", (1.0, None), help="a width changed by more, either way, is doubted"
    )
    min_width_rows_fraction: float = param(
        0.25, "", _W, help="the width is judged only with both edges in this fraction of rows"
    )
    max_ground_fill_fraction: float = param(
        0.7, "", _W, help="more ground called traversable is doubted"
    )
    zero_ground_fill_fraction: float = param(
        0.85, "", _W, help="ground fill at which the doubt is complete"
    )
    min_seen_length_m: float = param(
        1.0, "m", (0.0, None), help="trail seen over less ground is a patch, not a path"
    )
    max_trail_curvature_1_m: float = param(
        1.0,
        "1/m",
        (0.0, 2.0),
        hi_open=True,
        help="a trail bending tighter is doubted; 0 (not judged) or below the fit's limit of 2 1/m",
    )
    min_pixel_confidence: float = param(
        0.5, "", _W, help="mean pixel confidence in the trail at which the term is 0"
    )
    full_pixel_confidence: float = param(
        0.7, "", _W, help="mean pixel confidence in the trail at which the term is 1"
    )
    start_rows_weight: float = param(
        1.0, "", _W, help="weight of the start term (the trail must reach the bottom rows)"
    )

    def __post_init__(self) -> None:
        check_params(self)
        check_number(
            "far_m", self.far_m, lo=self.near_m, lo_open=True, hint=f"beyond near_m {self.near_m!r}"
        )
        check_number(
            "max_trail_width_m",
            self.max_trail_width_m,
            lo=self.min_trail_width_m,
            lo_open=True,
            hint=f"wider than min_trail_width_m {self.min_trail_width_m!r}",
        )
        check_number(
            "zero_ground_fill_fraction",
            self.zero_ground_fill_fraction,
            lo=self.max_ground_fill_fraction,
            hi=1.0,
            lo_open=True,
            hint=f"above max_ground_fill_fraction {self.max_ground_fill_fraction!r}",
        )
        check_number(
            "full_pixel_confidence",
            self.full_pixel_confidence,
            lo=self.min_pixel_confidence,
            hi=1.0,
            lo_open=True,
            hint=f"above min_pixel_confidence {self.min_pixel_confidence!r}",
        )
