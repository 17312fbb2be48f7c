import itertools
import math
from dataclasses import replace

import pytest

from trailnav.config import NavigationConfig
from trailnav.errors import SimError
from trailnav.sim.faults import FaultConfig
from trailnav.sim.world import ClosedLoopConfig, FrameRecord, run_closed_loop

SHORT = ClosedLoopConfig(
    run_length_m=12.0, speed_m_s=0.8, render_width_px=160, render_height_px=120
)


def test_smoke_oracle_run_follows_the_trail():
    res = run_closed_loop(3, SHORT, NavigationConfig())
    assert res.success, res
    assert res.distance_m == pytest.approx(12.0)
    assert res.mean_abs_lateral_m < 0.15
    # perception at 4 Hz over the run's duration
    assert res.frames == pytest.approx(res.time_s * 4.0, abs=2)


def test_same_seed_same_run_and_seeds_differ():
    a = run_closed_loop(5, SHORT, NavigationConfig())
    b = run_closed_loop(5, SHORT, NavigationConfig())
    c = run_closed_loop(6, SHORT, NavigationConfig())
    assert a.row() == b.row()
    assert a.row() != c.row()


def test_all_frames_dropped_fails_safe_by_never_moving():
    loop = replace(SHORT, perception="oracle+faults")
    res = run_closed_loop(1, loop, NavigationConfig(), faults=FaultConfig(drop_rate=1.0))
    assert not res.success and res.outcome == "stuck"
    assert res.distance_m < 0.3


def test_record_sees_every_frame_with_its_pose():
    frames: list[FrameRecord] = []
    loop = replace(SHORT, run_length_m=3.0)
    res = run_closed_loop(2, loop, NavigationConfig(), record=frames.append)
    assert len(frames) == res.frames
    assert frames[0].rendered.image is not None  # recording renders RGB
    ts = [f.t_s for f in frames]
    assert all(math.isclose(b - a, 0.25, abs_tol=0.021) for a, b in itertools.pairwise(ts))


def test_latency_delays_the_first_command():
    loop = replace(SHORT, run_length_m=3.0, latency_s=0.5)
    res = run_closed_loop(2, loop, NavigationConfig())
    slow = replace(SHORT, run_length_m=3.0, latency_s=0.0)
    fast = run_closed_loop(2, slow, NavigationConfig())
    assert res.time_s > fast.time_s


@pytest.mark.parametrize(
    "loop, match",
    [
        (replace(SHORT, speed_m_s=0.0), "speed_m_s"),
        (replace(SHORT, speed_m_s=-1.0), "speed_m_s"),
        (replace(SHORT, speed_m_s=float("nan")), "speed_m_s"),
        (replace(SHORT, perception_hz=0.0), "perception_hz"),
        (replace(SHORT, perception="model"), "segmenter"),
    ],
)
def test_exception_bad_loop_config(loop, match):
    with pytest.raises(SimError, match=match):
        run_closed_loop(0, loop, NavigationConfig())
