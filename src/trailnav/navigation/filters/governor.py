"""How far the improved filter may walk on its prediction: the coast limit and the speed governor.

Between two accepted observations the robot walks on the prediction alone.

- :class:`Coasting`: the estimate is valid for at most ``max_coast_m`` travelled,
  ``max_coast_heading_rad`` turned or ``max_coast_s`` (a robot that barely moves) since the last
  accepted observation, whichever comes first; :meth:`Coasting.fraction` says how far it is
  towards the nearest of these limits (its confidence falls linearly with it).
- :class:`SpeedGovernor`: the speed limit ``walk_per_observation_m`` over the mean interval
  between accepted observations (time-weighted, time constant ``observation_interval_tc_s``),
  or over the time since the last one once that is longer, so that the robot walks about the
  same distance on prediction per accepted observation whatever the rate of dropped and
  rejected frames.
"""

from __future__ import annotations

import math

from trailnav.config import ImprovedFilterConfig

__all__ = ["Coasting", "SpeedGovernor"]


class Coasting:
    """The distance and the turn since the last accepted observation, against their limits.

    Args:
        cfg: the limits ``max_coast_m``, ``max_coast_heading_rad`` and ``max_coast_s``.

    Attributes:
        distance_m: distance travelled since the last accepted observation.
        turn_rad: heading change since then (absolute, summed per step).

    >>> from trailnav.config import ImprovedFilterConfig
    >>> c = Coasting(ImprovedFilterConfig(max_coast_m=1.0))
    >>> c.move(0.5, -0.1)
    >>> c.fraction(age_s=0.5) == max(0.5 / 1.0, 0.1 / c.max_rad, 0.5 / c.max_s)
    True
    """

    def __init__(self, cfg: ImprovedFilterConfig) -> None:
        self.max_m = cfg.max_coast_m
        self.max_rad = cfg.max_coast_heading_rad
        self.max_s = cfg.max_coast_s
        self.restart()

    def restart(self) -> None:
        """An observation was accepted: nothing coasted yet."""
        self.distance_m = 0.0
        self.turn_rad = 0.0

    def move(self, distance_m: float, turn_rad: float) -> None:
        """The body travelled ``distance_m`` and turned by ``turn_rad`` (either way)."""
        self.distance_m += distance_m
        self.turn_rad += abs(turn_rad)

    def fraction(self, age_s: float) -> float:
        """How far the estimate has coasted, as a fraction of its nearest limit (> 1: beyond).

        ``age_s``: the time since the last accepted observation.
        """
        return max(self.distance_m / self.max_m, self.turn_rad / self.max_rad, age_s / self.max_s)


class SpeedGovernor:
    """The observation-rate governor's speed limit.

    Args:
        cfg: ``walk_per_observation_m`` (0: no limit) and ``observation_interval_tc_s``.

    Attributes:
        interval_s: the mean interval between accepted observations (0: none yet).

    >>> from trailnav.config import ImprovedFilterConfig
    >>> g = SpeedGovernor(ImprovedFilterConfig(walk_per_observation_m=0.4))
    >>> g.accepted(None, 0.0); g.accepted(0.0, 0.5)
    >>> g.max_speed(age_s=0.0), g.max_speed(age_s=1.0)
    (0.8, 0.4)
    """

    def __init__(self, cfg: ImprovedFilterConfig) -> None:
        self.walk_per_observation_m = cfg.walk_per_observation_m
        self.interval_tc_s = cfg.observation_interval_tc_s
        self.reset()

    def reset(self) -> None:
        """Forget the intervals."""
        self.interval_s = 0.0

    def accepted(self, prev_s: float | None, stamp_s: float) -> None:
        """An observation accepted at ``stamp_s``; the previous one at ``prev_s`` (None: none).

        The mean is time-weighted: a long interval weighs as much as the short ones it spans
        would.
        """
        if prev_s is None:
            return
        gap = stamp_s - prev_s
        if self.interval_s <= 0.0:
            self.interval_s = gap
            return
        a = 1.0 - math.exp(-gap / self.interval_tc_s)
        self.interval_s += a * (gap - self.interval_s)

    def max_speed(self, age_s: float) -> float:
        """The speed limit ``age_s`` after the last accepted observation (inf: none)."""
        interval = max(self.interval_s, age_s)
        if self.walk_per_observation_m <= 0.0 or interval <= 0.0:
            return math.inf
        return self.walk_per_observation_m / interval
