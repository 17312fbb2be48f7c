"""The ground beside the walked trail, labelled from the trail's width measured along the walk."""

from __future__ import annotations

import numpy as np
import pytest

from trailnav.adapt.beside import BesideConfig, WidthProfile, beside_mask
from trailnav.errors import ConfigError


def _frame(half_width_m: float, h: int = 40, w: int = 60):
    """A straight walk seen from above: offsets across the columns, arc length down the rows."""
    offset = np.tile(np.linspace(-3.0, 3.0, w, dtype=np.float32), (h, 1))
    along = np.tile(np.linspace(6.0, 0.5, h, dtype=np.float32)[:, None], (1, w))
    trail = np.abs(offset) <= half_width_m
    return offset, along, trail


def test_the_band_starts_outside_the_measured_edge_and_follows_each_side():
    cfg = BesideConfig(min_frames=2, margin_m=0.2, margin_per_m=0.0, band_m=1.0, edge_gap_px=0)
    prof = WidthProfile(cfg, max_lateral_m=2.5)
    offset, along, trail = _frame(0.6)
    for s0 in (0.0, 0.5, 1.0):  # three frames walking on: each measures what is 0.5-2.5 m ahead
        m = trail & (along >= cfg.measure_from_m) & (along <= cfg.measure_to_m)
        prof.add(s0 + along[m].astype(float), offset[m].astype(float))
    edges = prof.edges()
    assert np.nanmax(np.abs(edges[1] - 0.6)) < 0.1 and np.nanmax(np.abs(edges[2] - 0.6)) < 0.1
    mask = beside_mask(0.0 + along, offset, along, trail, edges, cfg)
    d = np.abs(offset)
    measured = (along >= 1.0) & (along < 3.0)  # bins at least two of the frames saw
    assert not (mask & (d < 0.75)).any()  # never on the trail nor within the margin
    assert not (mask & (d > 1.95)).any()  # nor past the band
    band = measured & (d >= 0.85) & (d <= 1.75)
    assert mask[band].mean() > 0.95  # the band is labelled where the width is known
    assert not (mask & (along > 4.0)).any()  # ground whose width no frame measured: nothing


def test_an_open_side_or_a_rarely_seen_bin_gets_no_labels():
    cfg = BesideConfig(min_frames=2, edge_gap_px=0)
    prof = WidthProfile(cfg, max_lateral_m=1.2)
    s = np.full(4, 5.1)
    prof.add(s, np.array([1.15, 1.18, -0.5, -0.52]))  # left reached the growth limit
    prof.add(s, np.array([1.17, 1.19, -0.5, -0.52]))
    prof.add(np.array([9.0]), np.array([0.4]))  # seen once only
    bins, left, right = prof.edges()
    assert bins.tolist() == [20]
    assert np.isnan(left[0]) and right[0] == pytest.approx(0.52, abs=0.01)


def test_settings_are_checked():
    with pytest.raises(ConfigError, match="measure_from_m"):
        BesideConfig(measure_from_m=3.0, measure_to_m=2.0)
    with pytest.raises(ConfigError, match="percentile"):
        BesideConfig(percentile=20.0)
    with pytest.raises(ConfigError, match="band_m"):
        BesideConfig(band_m=0.0)
