import itertools
import math
from dataclasses import replace

import pytest

from trailnav.config import NavigationConfig
from trailnav.errors import ConfigError, SimError
from trailnav.sim.faults import FaultConfig
from trailnav.sim.world import ClosedLoopConfig, FrameRecord, run_closed_loop

SHORT = ClosedLoopConfig(run_length_m=12.0, render_width_px=160, render_height_px=120)
NAV = replace(NavigationConfig(), controller=replace(NavigationConfig().controller, speed_m_s=0.8))


def test_smoke_oracle_run_follows_the_trail():
    res = run_closed_loop(3, SHORT, NAV)
    assert res.success, res
    assert res.distance_m == pytest.approx(12.0)
    assert res.mean_abs_lateral_m < 0.15
    # perception at 4 Hz over the run's duration
    assert res.frames == pytest.approx(res.time_s * 4.0, abs=2)


def test_same_seed_same_run_and_seeds_differ():
    a = run_closed_loop(5, SHORT, NAV)
    b = run_closed_loop(5, SHORT, NAV)
    c = run_closed_loop(6, SHORT, NAV)
    assert a.row() == b.row()
    assert a.row() != c.row()


def test_all_frames_dropped_fails_safe_by_never_moving():
    res = run_closed_loop(1, SHORT, NAV, faults=FaultConfig(drop_rate=1.0))
    assert not res.success and res.outcome == "stuck"
    assert res.distance_m < 0.3


def test_record_sees_every_frame_with_its_pose():
    frames: list[FrameRecord] = []
    loop = replace(SHORT, run_length_m=3.0)
    res = run_closed_loop(2, loop, NAV, record=frames.append)
    assert len(frames) == res.frames
    assert frames[0].rendered.image is not None  # recording renders RGB
    ts = [f.t_s for f in frames]
    assert all(math.isclose(b - a, 0.25, abs_tol=0.021) for a, b in itertools.pairwise(ts))


def test_latency_delays_the_first_command():
    loop = replace(SHORT, run_length_m=3.0, latency_s=0.5)
    res = run_closed_loop(2, loop, NAV)
    slow = replace(SHORT, run_length_m=3.0, latency_s=0.0)
    fast = run_closed_loop(2, slow, NAV)
    assert res.time_s > fast.time_s


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"perception_hz": 0.0}, "perception_hz: expected a finite number > 0"),
        ({"dt_s": float("nan")}, "dt_s: expected a finite number > 0"),
        ({"latency_s": -0.1}, "latency_s: expected a finite number >= 0"),
        ({"render_width_px": 4}, "render_width_px"),
    ],
)
def test_bad_loop_config_is_refused_with_its_field(changes, match):
    with pytest.raises(ConfigError, match=match):
        replace(SHORT, **changes)


def test_faults_and_a_segmenter_together_are_refused():
    with pytest.raises(SimError, match="either faults or a segmenter"):
        run_closed_loop(0, SHORT, NAV, faults=FaultConfig(), segmenter=object())


def test_the_run_drives_the_navigation_pipeline_with_the_given_config(monkeypatch):
    """The navigation configuration reaches the pipeline unchanged (no hidden overrides)."""
    from trailnav.sim import world

    seen = []

    class Spy(world.NavigationPipeline):
        def __init__(self, segmenter, cfg, **kw):
            seen.append((segmenter, cfg))
            super().__init__(segmenter, cfg, **kw)

    monkeypatch.setattr(world, "NavigationPipeline", Spy)
    nav = replace(NAV, filter=replace(NAV.filter, kind="paper"))
    res = run_closed_loop(2, replace(SHORT, run_length_m=3.0, latency_s=0.3), nav)
    assert res.success
    ((segmenter, cfg),) = seen
    assert cfg is nav  # speed, filter and latency compensation as given, not overwritten
    assert type(segmenter).__name__ == "OracleSegmenter"


def test_recorded_faults_are_the_ones_drawn_on_the_class_map():
    frames: list[FrameRecord] = []
    faults = FaultConfig(blob_rate=1.0, blob_duration_s=(10.0, 10.0), drop_rate=0.3)
    run_closed_loop(4, replace(SHORT, run_length_m=3.0), NAV, faults=faults, record=frames.append)
    kinds = [f.faults for f in frames]
    assert ("drop",) in kinds and ("blob",) in kinds
    for f in frames:
        if f.faults == ("drop",):
            assert f.class_map is None and f.output is None  # never reached the pipeline
        else:
            assert f.class_map is not None and f.output is not None
            # the blob adds trail pixels to the rendered labels
            assert (f.class_map == 0).sum() > (f.rendered.labels == 0).sum()
