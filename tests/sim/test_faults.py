import numpy as np
import pytest

from trailnav.errors import ConfigError
from trailnav.sim.faults import FaultConfig, FaultInjector
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE


def scene() -> np.ndarray:
    labels = np.full((120, 160), UNTRAVERSABLE, np.uint8)
    labels[:20] = SKY
    labels[60:, 60:100] = TRAVERSABLE
    return labels


def test_no_faults_at_rate_zero():
    inj = FaultInjector(FaultConfig(), np.random.default_rng(0))
    labels = scene()
    for _ in range(20):
        out, faults = inj.apply(labels)
        assert faults == [] and out is labels


def test_blob_touches_the_trail_and_widens_it():
    inj = FaultInjector(FaultConfig(blob_rate=1.0), np.random.default_rng(1))
    labels = scene()
    out, faults = inj.apply(labels)
    assert faults == ["blob"] and out is not None
    added = (out == TRAVERSABLE) & (labels != TRAVERSABLE)
    assert added.sum() > 100
    assert (labels == scene()).all()  # the input is not modified


def test_missing_chunk_removes_trail_and_drop_returns_none():
    out, faults = FaultInjector(FaultConfig(missing_rate=1.0), np.random.default_rng(2)).apply(
        scene()
    )
    assert faults == ["missing"]
    assert out is not None and (out == TRAVERSABLE).sum() < (scene() == TRAVERSABLE).sum()
    out, faults = FaultInjector(FaultConfig(drop_rate=1.0), np.random.default_rng(2)).apply(scene())
    assert out is None and faults == ["drop"]


def test_rates_are_respected_statistically():
    inj = FaultInjector(FaultConfig.uniform(0.2), np.random.default_rng(5))
    n = 2000
    drops = sum(inj.apply(scene())[0] is None for _ in range(n))
    assert 0.16 < drops / n < 0.24


def test_exception_rate_outside_unit_interval():
    with pytest.raises(ConfigError, match="^blob_rate: "):
        FaultInjector(FaultConfig(blob_rate=1.5), np.random.default_rng(0))


def test_blob_episodes_persist_for_their_duration():
    cfg = FaultConfig(blob_rate=1.0, blob_duration_s=(1.0, 1.0))
    inj = FaultInjector(cfg, np.random.default_rng(3))
    labels = scene()
    outs = [inj.apply(labels, 0.25 * i) for i in range(4)]
    assert all(f == ["blob"] for _, f in outs)
    # the same blob (same side and size) while the episode lasts
    areas = [int(((o == TRAVERSABLE) & (labels != TRAVERSABLE)).sum()) for o, _ in outs]
    assert max(areas) - min(areas) <= 0.05 * max(areas)
    rare = FaultInjector(FaultConfig(blob_rate=0.0), np.random.default_rng(3))
    assert rare.apply(labels, 0.0)[1] == []


def test_wedge_widens_one_edge_more_with_distance():
    # A false edge leaves the real one low in the image and widens towards the far end, on one
    # side only; rows below its start are untouched; the trail stays one connected run.
    inj = FaultInjector(
        FaultConfig(wedge_rate=1.0, wedge_start_frac=(0.9, 0.9), wedge_spread_frac=(0.2, 0.2)),
        np.random.default_rng(4),
    )
    labels = scene()
    out, faults = inj.apply(labels)
    assert faults == ["wedge"] and out is not None
    added = (out == TRAVERSABLE) & (labels != TRAVERSABLE)
    per_row = added.sum(axis=1)
    assert per_row[108:].sum() == 0  # below the start row (0.9 * 120)
    assert per_row[60] > per_row[100] > 0  # wider further away
    cols = np.flatnonzero(added.any(axis=0))
    assert cols.min() >= 100 or cols.max() < 60  # one side
    for v in range(60, 120):
        row = np.flatnonzero(out[v] == TRAVERSABLE)
        assert row.size == row.max() - row.min() + 1  # no gap: the edge is smooth, not a blob
    with pytest.raises(ConfigError, match="^wedge_duration_s: "):
        FaultInjector(FaultConfig(wedge_duration_s=(1.0, 0.5)), np.random.default_rng(0))


def test_uniform_long_episodes_cover_more_frames_than_short_ones():
    # Long episodes (a grass patch that stays in view) keep a fault on many consecutive frames;
    # the default short ones last at most two frames at 4 Hz.
    def longest_run(duration: tuple[float, float]) -> int:
        inj = FaultInjector(FaultConfig.uniform(0.1, duration), np.random.default_rng(7))
        best = run = 0
        for i in range(400):
            out, faults = inj.apply(scene(), 0.25 * i)
            run = run + 1 if out is not None and ("blob" in faults or "wedge" in faults) else 0
            best = max(best, run)
        return best

    assert longest_run((0.0, 0.5)) <= 8
    assert longest_run((1.0, 2.0)) >= 10
