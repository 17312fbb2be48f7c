"""The values that flow between the stages of the pipeline (frozen dataclasses).

Conventions (see DESIGN.md): body frame REP 103 (x forward, y left, z up, yaw positive to the
left); image u right, v down, origin top-left; classes 0 traversable, 1 untraversable, 2 sky,
255 ignore; SI units.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

__all__ = [
    "IGNORE",
    "SKY",
    "TRAVERSABLE",
    "UNTRAVERSABLE",
    "BodyMotion",
    "Branch",
    "CommandStatus",
    "Frame",
    "PathEstimate",
    "SegmentationResult",
    "TrailObservation",
    "VelocityCommand",
]

TRAVERSABLE = 0
UNTRAVERSABLE = 1
SKY = 2
IGNORE = 255
CLASS_NAMES = ("traversable", "untraversable", "sky")
# The paper's overlay colours (RGB): traversable blue, untraversable green, sky red.
CLASS_COLORS_RGB = ((40, 90, 255), (40, 200, 60), (230, 40, 40))


@dataclass(frozen=True)
class Frame:
    """One camera image with its capture time.

    Attributes:
        image: RGB uint8 array of shape (H, W, 3).
        stamp_s: capture time in seconds (frame clock, not wall time).
        frame_id: running number of the frame in its source.
    """

    image: npt.NDArray[np.uint8]
    stamp_s: float
    frame_id: int = 0


@dataclass(frozen=True)
class SegmentationResult:
    """Output of a segmenter: a class map and, optionally, a per-pixel confidence in [0, 1]."""

    class_map: npt.NDArray[np.uint8]  # (H, W) class ids
    confidence: npt.NDArray[np.float32] | None = None  # (H, W)
    stamp_s: float = 0.0


@dataclass(frozen=True)
class Branch:
    """One branch of a fork in view, measured as a trail of its own (body frame, metres).

    Attributes:
        lateral_offset_m, heading_error_rad, curvature_1_m, width_m, confidence: the
            branch's trail (the trunk and the branch) measured like a
            :class:`TrailObservation`'s.
        direction_rad: from the fork to the farthest midpoint seen of the branch (left +):
            where the branch leads.
        fork_m: how far ahead the fork is (the first row of the branch on the ground).
    """

    lateral_offset_m: float
    heading_error_rad: float
    curvature_1_m: float
    width_m: float
    confidence: float
    direction_rad: float
    fork_m: float


@dataclass(frozen=True)
class TrailObservation:
    """What the trail geometry found in one class map.

    Pixel quantities are in the coordinates of the class map given to the geometry (not the
    downsampled one). Body-frame quantities are metres on the ground plane.

    Attributes:
        found: whether enough rows of trail were found to trust the observation.
        rows_v: (N,) image row of each sampled row, bottom first.
        left_u, right_u, mid_u: (N,) left edge, right edge and midpoint column of the trail run.
        left_at_border, right_at_border: (N,) the edge is the image border, not the trail's.
        edge_consistent: (N,) the row's edges continue the row below without a jump.
        start_px: (u, v) of the start point p0 (the bottom-most midpoint).
        yaw_pixel_rad: the paper's formula alpha = arctan(sum(du) / sum(dv)), in the image;
            positive when the trail leads to the right (image convention, as in the paper).
        mid_body_m: (N, 2) midpoints on the ground plane, body frame (x forward, y left).
        weights: (N,) weight of each midpoint in fits (border rows and jumps weigh less).
        lateral_offset_m: where the trail's look-ahead line crosses the body's y axis (left +):
            the line through the fitted path at ``chord_m[0]`` and ``chord_m[1]`` ahead, carried
            back to the body. On a straight trail it is the centre's offset at the body; in a
            bend of curvature k it is that offset minus ``k * a * b / 2``.
        heading_error_rad: direction of that chord relative to the body x axis (left +): the
            trail's direction about ``(a + b) / 2`` ahead, not at the body.
        curvature_1_m: curvature of the trail centreline (left turn +).
        yaw_metric_rad: the paper's formula applied to ground-plane midpoints (left +).
        confidence: 0 (nothing) to 1 (many consistent rows with confident pixels).
        image_width, image_height: size of the class map this came from.
        stamp_s: capture time of the class map.
        width_m: median edge-to-edge width on the ground of rows showing both edges (0: none).
        ground_valid: (N,) the row's midpoint is on the ground within range (used in metric
            fits); ``mid_body_m`` and ``weights`` are 0 where it is False (never NaN).
        edges_body_m: (N, 4) the left and right edge of each row on the ground, body frame
            (x_left, y_left, x_right, y_right); 0 where ``edge_valid`` is False.
        edge_valid: (N, 2) the left / right edge is the trail's (not the image border), on
            the ground within range and without a jump from the row below. With a remembered
            width, one edge alone measures the trail (:func:`~trailnav.navigation.filters.
            association.one_edge_measurement`): a grass patch taken for trail moves one edge
            only.
        plausibility: 0 (does not look like a trail) to 1 (nothing implausible): how far the
            frame's segmentation looks like a walkable trail (pixel confidence, width, fill of
            the ground, length seen, start at the bottom rows). Not a factor of ``confidence``
            (which weighs the measurement in the filters); the planner multiplies the command's
            confidence by it.
        implausible: what lowered ``plausibility`` (empty when it is 1), for logs and commands.
        branches: at a fork, each branch (left to right in the image); empty without one. The
            observation's own fields are then those of the branch taken.
        branch_index: the branch taken (index into ``branches``; -1: no fork in view).
        kept_side: where no row splits but the trail widens, as where a T-junction's or a
            crossing's arms leave sideways, the side whose edge the wide rows were measured
            from (``left``, ``right``, or ``straight`` about the trunk's line; empty: none).
        kept_open: kept so, the ground measured plainly is mostly traversable (more than
            ``max_ground_fill_fraction``): the frame looks like a trail only kept to a side.
    """

    found: bool
    rows_v: npt.NDArray[np.float64]
    left_u: npt.NDArray[np.float64]
    right_u: npt.NDArray[np.float64]
    mid_u: npt.NDArray[np.float64]
    left_at_border: npt.NDArray[np.bool_]
    right_at_border: npt.NDArray[np.bool_]
    edge_consistent: npt.NDArray[np.bool_]
    start_px: tuple[float, float] | None
    yaw_pixel_rad: float
    mid_body_m: npt.NDArray[np.float64]
    weights: npt.NDArray[np.float64]
    lateral_offset_m: float
    heading_error_rad: float
    curvature_1_m: float
    yaw_metric_rad: float
    confidence: float
    image_width: int
    image_height: int
    stamp_s: float = 0.0
    ground_valid: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    width_m: float = 0.0
    chord_m: tuple[float, float] = (1.0, 2.5)
    edges_body_m: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))
    edge_valid: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 2), dtype=bool))
    plausibility: float = 1.0
    implausible: str = ""
    branches: tuple[Branch, ...] = ()
    branch_index: int = -1
    kept_side: str = ""
    kept_open: bool = False


@dataclass(frozen=True)
class PathEstimate:
    """The filtered path relative to the body, which the controller follows.

    Attributes:
        valid: False when there is no usable estimate (trail lost).
        lateral_offset_m, heading_error_rad: the trail's look-ahead line, as in
            :class:`TrailObservation`: the chord of the path between ``chord_m[0]`` and
            ``chord_m[1]`` ahead, carried back to the body (left +).
        curvature_1_m: centreline curvature (left turn +). Near the body the path is
            ``y(x) = d + tan(psi) x + kappa (x - a) (x - b) / 2`` (``a, b = chord_m``).
        confidence: 0..1.
        stamp_s: time the estimate refers to.
        accepted: whether the latest observation was used (False: rejected by a gate / absent).
        coeffs: polynomial coefficients (lowest order first) of the path used by the filter,
            in the filter's space (metres or pixels); for drawing and logging.
        at_body: ``(offset_m, heading_rad)`` of the path at the body itself, where the filter
            knows it (the improved filter's state); None where only the chord is known.
        plausibility: how far the frames behind it look like a trail (the planner sets it from
            the geometry's ``TrailObservation.plausibility``; 1: nothing implausible). Below 1
            the controller bounds the yaw rate.
        max_speed_m_s: the fastest forward speed at which the path is observed often enough
            for this estimate (the improved filter's observation-rate governor); the controller
            walks no faster. Infinite: no such limit.
    """

    valid: bool
    lateral_offset_m: float
    heading_error_rad: float
    curvature_1_m: float
    confidence: float
    stamp_s: float
    accepted: bool = True
    coeffs: tuple[float, ...] = field(default_factory=tuple)
    chord_m: tuple[float, float] = (1.0, 2.5)
    at_body: tuple[float, float] | None = None
    plausibility: float = 1.0
    max_speed_m_s: float = math.inf


@dataclass(frozen=True)
class BodyMotion:
    """Planar velocity of the body (body frame) over an interval, from commands or odometry."""

    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0


class CommandStatus(str, enum.Enum):
    """Why a command is what it is."""

    TRACKING = "tracking"  # following a confident estimate
    DEGRADED = "degraded"  # low confidence: slowed down
    SEARCHING = "searching"  # trail lost recently: slow, holding heading
    STOPPED = "stopped"  # trail lost for longer than the timeout: zero velocity
    FAULT = "fault"  # bad input or an internal error: zero velocity


@dataclass(frozen=True)
class VelocityCommand:
    """Velocity command for the locomotion controller (body frame, REP 103).

    ``vx`` -> geometry_msgs/Twist linear.x, ``vy`` -> linear.y, ``yaw_rate`` -> angular.z.
    """

    vx: float
    vy: float
    yaw_rate: float
    stamp: float
    status: CommandStatus
    reason: str = ""

    @classmethod
    def zero(cls, stamp: float, status: CommandStatus, reason: str) -> VelocityCommand:
        """A fail-safe zero-velocity command with the reason it was sent."""
        return cls(0.0, 0.0, 0.0, stamp, status, reason)
