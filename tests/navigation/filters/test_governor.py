"""The coast limit and the observation-rate governor, on their own."""

from __future__ import annotations

import math

import pytest

from trailnav.config import ImprovedFilterConfig
from trailnav.navigation.filters.governor import Coasting, SpeedGovernor

CFG = ImprovedFilterConfig(
    max_coast_m=0.75, max_coast_heading_rad=0.6, max_coast_s=3.0, walk_per_observation_m=0.4
)


def test_coasting_fraction_is_the_nearest_limit() -> None:
    c = Coasting(CFG)
    assert c.fraction(0.0) == 0.0
    c.move(0.3, 0.0)
    assert c.fraction(0.1) == pytest.approx(0.3 / 0.75)  # distance is nearest its limit
    c.move(0.0, -0.3)  # a right turn counts as much as a left one
    c.move(0.0, 0.24)
    assert c.turn_rad == pytest.approx(0.54)
    assert c.fraction(0.1) == pytest.approx(0.54 / 0.6)
    assert c.fraction(2.9) == pytest.approx(2.9 / 3.0)  # a robot that hardly moves: time
    c.move(0.5, 0.0)
    assert c.fraction(0.1) > 1.0  # beyond: the estimate is invalid
    c.restart()
    assert (c.distance_m, c.turn_rad, c.fraction(0.0)) == (0.0, 0.0, 0.0)


def test_governor_limit_follows_the_mean_interval_and_the_age() -> None:
    g = SpeedGovernor(CFG)
    assert g.max_speed(0.0) == math.inf  # nothing accepted yet
    g.accepted(None, 0.0)  # the first observation: no interval yet
    assert g.interval_s == 0.0
    assert g.max_speed(0.5) == pytest.approx(0.4 / 0.5)  # the time since it, once longer
    g.accepted(0.0, 0.25)
    assert g.interval_s == pytest.approx(0.25) and g.max_speed(0.0) == pytest.approx(1.6)
    # A long gap weighs as much as the short ones it spans (time constant 2 s).
    g.accepted(0.25, 1.25)
    a = 1.0 - math.exp(-1.0 / CFG.observation_interval_tc_s)
    assert g.interval_s == pytest.approx(0.25 + a * (1.0 - 0.25))
    assert g.max_speed(0.0) == pytest.approx(0.4 / g.interval_s)
    assert g.max_speed(5.0) == pytest.approx(0.4 / 5.0)
    g.reset()
    assert g.interval_s == 0.0 and g.max_speed(0.0) == math.inf


def test_governor_off() -> None:
    g = SpeedGovernor(ImprovedFilterConfig(walk_per_observation_m=0.0))
    g.accepted(None, 0.0)
    g.accepted(0.0, 2.0)
    assert g.max_speed(10.0) == math.inf
