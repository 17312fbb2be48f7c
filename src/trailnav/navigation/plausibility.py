"""Plausibility: whether what the geometry tracked looks like a walkable trail, and what follows.

A segmenter that calls a meadow, a floor or noise "traversable" still yields runs to track. Two
parts judge it, one stage of the data flow:

- **The rules** (:func:`trail_plausibility`): each frame's width (and its change against the
  remembered width), bend, length seen, fill of the ground, pixel confidence and start row,
  each a term in [0, 1] falling linearly from its threshold in
  :class:`~trailnav.config.GeometryConfig`; their product is the frame's
  ``TrailObservation.plausibility`` and the terms that fell its ``implausible`` text.
  :func:`~trailnav.navigation.observation.observe_trail` applies them to what it measured.
- **The stage** (:class:`PlausibilityStage`), which the planner runs between the filter and
  the controller: it holds the plausibility of the last frame that showed a trail (through
  frames without one, while the filter coasts), multiplies the estimate's confidence by it
  (the controller slows, and bounds the yaw rate by it), adds what was implausible to a
  DEGRADED command's reason, and, once no frame has shown a plausible trail for
  ``stop_after_s`` and one of them showed a doubted trail, stops the robot. The filters'
  weighting of the measurement is left as it is.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from trailnav.config import GeometryConfig
from trailnav.types import CommandStatus, PathEstimate, TrailObservation, VelocityCommand

__all__ = ["PlausibilityStage", "Verdict", "trail_plausibility"]


def trail_plausibility(
    cfg: GeometryConfig,
    *,
    width_m: float,
    width_rows_fraction: float,
    prior_width_m: float | None,
    fill_fraction: float,
    seen_length_m: float,
    pixel_confidence: float | None,
    start_row: int,
    start_rows: int,
    curvature_1_m: float,
) -> tuple[float, str]:
    """How far a tracked trail looks like a walkable trail: ``(plausibility, reasons)``.

    The product of the terms of :class:`~trailnav.config.GeometryConfig` (each in [0, 1],
    falling linearly from its threshold) and the terms that fell, as text.

    Args:
        cfg: the thresholds.
        width_m: median ground width of the rows showing both edges (0: none; not judged).
        width_rows_fraction: the fraction of the tracked rows that ``width_m`` comes from; below
            ``cfg.min_width_rows_fraction`` the width is judged only for being too wide.
        prior_width_m: the width remembered from earlier frames (None: none yet).
        fill_fraction: the traversable fraction of the ground in view, area-weighted.
        seen_length_m: how far the trail's midpoints on the ground reach, nearest to farthest.
        pixel_confidence: the segmenter's mean confidence inside the trail (None: no map).
        start_row: the sampled row (0 the bottom one) the trail starts in.
        start_rows: how many sampled rows the start is looked for in.
        curvature_1_m: the curvature of the frame's fitted path (left turn +).

    >>> from trailnav.config import GeometryConfig
    >>> p, why = trail_plausibility(GeometryConfig(), width_m=4.2, width_rows_fraction=0.5,
    ...     prior_width_m=None,
    ...     fill_fraction=0.5, seen_length_m=3.0, pixel_confidence=0.9, start_row=0,
    ...     start_rows=16, curvature_1_m=0.1)
    >>> round(p, 2), why
    (0.2, 'trail 4.20 m wide')
    """
    terms: list[tuple[float, str]] = []
    if width_m > 0:
        lo, hi = cfg.min_trail_width_m, cfg.max_trail_width_m
        measured = width_rows_fraction >= cfg.min_width_rows_fraction
        if width_m > hi:
            terms.append((1.0 - (width_m - hi) / (0.5 * hi), f"trail {width_m:.2f} m wide"))
        elif width_m < lo and measured:
            terms.append((2.0 * width_m / lo - 1.0, f"trail {width_m:.2f} m wide"))
        if measured and prior_width_m is not None and prior_width_m > 0:
            ratio = max(width_m / prior_width_m, prior_width_m / width_m)
            r = cfg.max_width_change_ratio
            if ratio > r:
                terms.append(
                    (2.0 - ratio / r, f"width {width_m:.2f} m against {prior_width_m:.2f} m")
                )
    k_max, k_abs = cfg.max_trail_curvature_1_m, abs(curvature_1_m)
    if k_max > 0 and k_abs > k_max:
        terms.append((2.0 - k_abs / k_max, f"bends at {1.0 / k_abs:.2f} m radius"))
    if seen_length_m < cfg.min_seen_length_m:
        terms.append(
            (seen_length_m / cfg.min_seen_length_m, f"seen {seen_length_m:.2f} m ahead only")
        )
    f, f0 = cfg.max_ground_fill_fraction, cfg.zero_ground_fill_fraction
    if fill_fraction > f:
        terms.append(
            (
                (f0 - fill_fraction) / (f0 - f),
                f"traversable {100 * fill_fraction:.0f} % of the ground",
            )
        )
    if pixel_confidence is not None and pixel_confidence < cfg.full_pixel_confidence:
        lo = cfg.min_pixel_confidence
        terms.append(
            (
                (pixel_confidence - lo) / (cfg.full_pixel_confidence - lo),
                f"pixel confidence {pixel_confidence:.2f}",
            )
        )
    if start_row > 0 and cfg.start_rows_weight > 0:
        terms.append(
            (
                1.0 - cfg.start_rows_weight * start_row / max(1, start_rows),
                f"starts {start_row} rows above the bottom",
            )
        )
    p = 1.0
    for t, _ in terms:
        p *= min(1.0, max(0.0, t))
    return p, "; ".join(why for _, why in terms)


@dataclass(frozen=True)
class Verdict:
    """The plausibility stage's verdict on one frame.

    Attributes:
        plausibility: the plausibility the command is held to: the last frame's that showed a
            trail (1: nothing implausible, or no trail seen yet).
        implausible: what was implausible about that frame ("" when nothing).
        stop: why the robot stops (a doubted view for ``stop_after_s``); "" when it does not.
    """

    plausibility: float
    implausible: str
    stop: str

    def weigh(self, est: PathEstimate) -> PathEstimate:
        """The estimate the controller follows: its confidence times the plausibility.

        An estimate is unchanged while the plausibility is 1.
        """
        if self.plausibility < 1.0:
            return replace(
                est, confidence=est.confidence * self.plausibility, plausibility=self.plausibility
            )
        return est

    def explain(self, cmd: VelocityCommand) -> VelocityCommand:
        """A DEGRADED command's reason, with what does not look like a trail."""
        if cmd.status is CommandStatus.DEGRADED and self.plausibility < 1.0:
            return replace(cmd, reason=f"{cmd.reason} (not like a trail: {self.implausible})")
        return cmd


class PlausibilityStage:
    """The planner's plausibility stage: one :meth:`judge` per measured frame.

    Args:
        implausible_plausibility: a frame whose trail has a plausibility below this is doubted
            (``controller.implausible_plausibility``).
        stop_after_s: the robot stops after this long without a plausible trail when one of
            those frames showed a doubted trail (``scene.stop_after_s``).

    >>> from trailnav.navigation.observation import empty_observation
    >>> from dataclasses import replace
    >>> stage = PlausibilityStage(implausible_plausibility=0.5, stop_after_s=1.0)
    >>> doubted = replace(empty_observation(8, 8), found=True, plausibility=0.2,
    ...                   implausible="trail 4.20 m wide")
    >>> stage.judge(doubted, 0.0)
    Verdict(plausibility=0.2, implausible='trail 4.20 m wide', stop='')
    >>> stage.judge(empty_observation(8, 8), 1.0).stop
    'not like a trail for 1.00 s: trail 4.20 m wide'
    """

    def __init__(self, implausible_plausibility: float, stop_after_s: float) -> None:
        self.implausible_plausibility = implausible_plausibility
        self.stop_after_s = stop_after_s
        self.reset()

    def reset(self) -> None:
        """Forget the frames seen (a new run)."""
        self._plausibility = 1.0  # of the last frame that showed a trail
        self._implausible = ""
        # since when no frame has shown a plausible trail (lost or doubted frames alike), and
        # whether one of those frames showed a trail that does not look like one
        self._no_trail_since: float | None = None
        self._doubted = False

    def judge(self, obs: TrailObservation, stamp_s: float) -> Verdict:
        """The verdict on the frame ``obs`` taken at ``stamp_s``."""
        if obs.found:
            self._plausibility, self._implausible = obs.plausibility, obs.implausible
        if obs.found and obs.plausibility >= self.implausible_plausibility:
            self._no_trail_since, self._doubted = None, False
        else:
            if self._no_trail_since is None or stamp_s < self._no_trail_since:
                self._no_trail_since = stamp_s
            self._doubted = self._doubted or obs.found
        stop = ""
        if self._doubted and self._no_trail_since is not None:
            # a doubted trail, lost or not before: the stop counts from the last plausible one
            lasted = stamp_s - self._no_trail_since
            if lasted >= self.stop_after_s:
                stop = f"not like a trail for {lasted:.2f} s: {self._implausible}"
        return Verdict(self._plausibility, self._implausible, stop)
