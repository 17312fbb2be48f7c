"""NavigationPipeline: segmenter -> geometry -> filter -> controller, driven by frame stamps."""

from __future__ import annotations

import numpy as np
import pytest

from trailnav.camera import Camera
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.types import CommandStatus, Frame, SegmentationResult

from .conftest import draw_ground_trail


class MapSegmenter:
    """Returns a fixed class map (a trail 0.3 m to the left); or raises, when told to."""

    def __init__(self, class_map: np.ndarray, fail: Exception | None = None) -> None:
        self.class_map, self.fail = class_map, fail

    def segment(self, image: np.ndarray) -> SegmentationResult:
        if self.fail is not None:
            raise self.fail
        return SegmentationResult(self.class_map)


@pytest.fixture
def trail_left(camera: Camera) -> np.ndarray:
    return draw_ground_trail(camera, 640, 480, 0.3, 0.0)


def frames(n: int, period_s: float = 0.25) -> list[Frame]:
    img = np.zeros((480, 640, 3), np.uint8)
    return [Frame(img, period_s * i, i) for i in range(n)]


def test_a_trail_to_the_left_steers_left(trail_left: np.ndarray) -> None:
    pipe = NavigationPipeline(MapSegmenter(trail_left), image_checks=False)
    outs = [pipe.step(f) for f in frames(8)]
    cmd = outs[-1].command
    assert cmd.status is CommandStatus.TRACKING
    assert cmd.vx > 0 and cmd.vy > 0 and cmd.yaw_rate > 0  # REP 103: left is +
    assert outs[-1].planner is not None and outs[-1].planner.observation is not None


def test_frame_stamps_drive_it_not_wall_time(trail_left: np.ndarray) -> None:
    a, b = (
        NavigationPipeline(MapSegmenter(trail_left), image_checks=False),
        NavigationPipeline(MapSegmenter(trail_left), image_checks=False),
    )
    ca = [a.step(f).command for f in frames(6)]
    cb = [b.step(f).command for f in frames(6)]
    assert [(c.vx, c.vy, c.yaw_rate, c.stamp) for c in ca] == [
        (c.vx, c.vy, c.yaw_rate, c.stamp) for c in cb
    ]
    # A slower camera (same frames, 0.5 s apart) gives other rate-limited commands.
    c = NavigationPipeline(MapSegmenter(trail_left), image_checks=False)
    cc = [c.step(f).command for f in frames(6, period_s=0.5)]
    assert cc[1].vx != ca[1].vx


def test_bad_frames_and_segmenter_errors_give_a_zero_fault_command(trail_left: np.ndarray) -> None:
    pipe = NavigationPipeline(MapSegmenter(trail_left), image_checks=False)
    bad = Frame(np.zeros((480, 640), np.float32), 0.0, 7)  # type: ignore[arg-type]
    out = pipe.step(bad)
    assert out.command.status is CommandStatus.FAULT and "frame 7" in out.command.reason
    assert (out.command.vx, out.command.vy, out.command.yaw_rate) == (0.0, 0.0, 0.0)
    broken = NavigationPipeline(
        MapSegmenter(trail_left, fail=RuntimeError("ORT failed")), image_checks=False
    )
    out = broken.step(frames(1)[0])
    assert out.command.status is CommandStatus.FAULT
    assert "segmentation failed: ORT failed" in out.command.reason
    assert out.command.vx == 0.0 and out.segmentation is None
