"""The simulated person who drives a recorded walk weaves across the trail and stays on it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from trailnav.config import NavigationConfig
from trailnav.errors import ConfigError
from trailnav.sim.operator import WeaveConfig
from trailnav.sim.world import ClosedLoopConfig, run_closed_loop, run_network

LOOP = ClosedLoopConfig(run_length_m=20.0, render_width_px=160, render_height_px=120)
NAV = replace(NavigationConfig(), controller=replace(NavigationConfig().controller, speed_m_s=0.6))


def offsets(seed, weave):
    """The run and the body's offset from the centreline, as a fraction of the half width."""
    res = run_closed_loop(seed, LOOP, NAV, keep_trajectory=True, operator=weave)
    trail = run_network(seed, LOOP, NAV).route
    xy = np.array(res.trajectory)
    pr = trail.project(xy[:, 0], xy[:, 1])
    half = 0.5 * np.interp(pr.s_m, trail.s_m, trail.width_m)
    return res, pr.lateral_m / half


@pytest.mark.parametrize("seed", [0, 3])
def test_a_weaving_walk_swings_to_both_sides_and_reaches_the_end(seed):
    res, frac = offsets(seed, WeaveConfig(amplitude=0.5))
    assert res.success, res
    assert frac.max() > 0.35 and frac.min() < -0.35  # both sides, near the asked swing
    assert np.abs(frac).max() < 0.8  # never near the edge
    # it swings several times over 20 m (one swing each 6 m), not once
    crossings = np.count_nonzero(np.diff(np.sign(frac[np.abs(frac) > 0.1])))
    assert crossings >= 4


def test_no_weave_keeps_the_centreline():
    res, frac = offsets(0, WeaveConfig(amplitude=0.0))
    assert res.success
    assert np.abs(frac).max() < 0.25


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("amplitude", 1.0, r"amplitude: expected a finite number in \[0, 0.9\]"),
        ("amplitude", -0.1, "amplitude"),
        ("wavelength_m", 1.0, r"wavelength_m: expected a finite number in \[2, 50\] m"),
        ("lookahead_m", float("nan"), "lookahead_m"),
        ("max_yaw_rate_rad_s", 5.0, "max_yaw_rate_rad_s"),
    ],
)
def test_weave_settings_outside_their_range_are_refused(field, value, match):
    with pytest.raises(ConfigError, match=match):
        WeaveConfig(**{field: value})
