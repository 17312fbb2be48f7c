"""Runtime fault injection: the NavigationPipeline every driver uses, under broken segmenters
and broken sources.

For every fault the command is zero (a FAULT) within the 0.5 s watchdog of the frame's stamp, or,
where the design says so (a change of frame size), bounded and reduced; a non-finite or
mis-shaped segmentation never gives a ``tracking`` command; and a log line names the cause.
The stall is driven by a fake clock the segmenter advances, so no test waits.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from trailnav.camera import Camera
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.segmentation.backends import ModelInfo, Segmenter
from trailnav.types import CommandStatus, Frame, SegmentationResult, VelocityCommand

from .conftest import draw_ground_trail

WATCHDOG_S = 0.5
PERIOD_S = 0.25


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class FaultySegmenter:
    """The trail class map at the frame's size, with a confidence of 0.9; ``fault`` (when set)
    replaces the result or raises."""

    def __init__(self, class_map: np.ndarray, clock: FakeClock) -> None:
        self.class_map, self.clock = class_map, clock
        self.fault: Callable[[np.ndarray, SegmentationResult], SegmentationResult] | None = None

    def segment(self, image: np.ndarray) -> SegmentationResult:
        h, w = image.shape[:2]
        cm = self.class_map
        if cm.shape != (h, w):
            cm = cv2.resize(cm, (w, h), interpolation=cv2.INTER_NEAREST)
        res = SegmentationResult(cm, np.full((h, w), 0.9, np.float32))
        self.clock.t += 0.02  # a normal 20 ms inference
        return res if self.fault is None else self.fault(image, res)


class NanLogits(Segmenter):
    """The real backend path (preprocess -> logits -> checks -> postprocess) with NaN logits."""

    def __init__(self) -> None:
        self.info = ModelInfo(input_size=(24, 32))

    def logits(self, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        out = np.zeros((1, 3, 24, 32), np.float32)
        out[0, 0, :12] = np.nan
        return out


def _raise(err: BaseException) -> Callable[..., SegmentationResult]:
    def f(image: np.ndarray, res: SegmentationResult) -> SegmentationResult:
        raise err

    return f


def _stall(clock: FakeClock, s: float) -> Callable[..., SegmentationResult]:
    def f(image: np.ndarray, res: SegmentationResult) -> SegmentationResult:
        clock.t += s
        return res

    return f


def _conf(value: float) -> Callable[..., SegmentationResult]:
    def f(image: np.ndarray, res: SegmentationResult) -> SegmentationResult:
        c = res.confidence.copy()  # type: ignore[union-attr]
        c[: c.shape[0] // 3] = value
        return SegmentationResult(res.class_map, c)

    return f


def _class_map(make: Callable[[np.ndarray], object]) -> Callable[..., SegmentationResult]:
    def f(image: np.ndarray, res: SegmentationResult) -> SegmentationResult:
        return SegmentationResult(make(res.class_map), None)  # type: ignore[arg-type]

    return f


@pytest.fixture
def trail_left(camera: Camera) -> np.ndarray:
    return draw_ground_trail(camera, 640, 480, 0.3, 0.0)


@pytest.fixture
def rig(trail_left: np.ndarray):  # type: ignore[no-untyped-def]
    clock = FakeClock()
    seg = FaultySegmenter(trail_left, clock)
    pipe = NavigationPipeline(seg, segment_time_limit_s=WATCHDOG_S, clock=clock, image_checks=False)
    img = np.zeros((480, 640, 3), np.uint8)
    cmds = [pipe.step(Frame(img, PERIOD_S * i, i)).command for i in range(8)]
    assert cmds[-1].status is CommandStatus.TRACKING and cmds[-1].vx > 0.1  # walking
    return pipe, seg, clock, img


def assert_zero_fault(cmd: VelocityCommand, stamp_s: float) -> None:
    assert cmd.status is CommandStatus.FAULT, cmd
    assert (cmd.vx, cmd.vy, cmd.yaw_rate) == (0.0, 0.0, 0.0)
    assert abs(cmd.stamp - stamp_s) <= WATCHDOG_S


SEGMENTER_FAULTS = {
    "raises RuntimeError": (lambda c: _raise(RuntimeError("CUDA error 700")), "CUDA error 700"),
    "raises KeyError": (lambda c: _raise(KeyError("output")), "KeyError"),
    "raises MemoryError": (lambda c: _raise(MemoryError("out of memory")), "MemoryError"),
    "stalls 3 s": (lambda c: _stall(c, 3.0), "took 3.02 s"),
    "stalls just past the watchdog": (lambda c: _stall(c, WATCHDOG_S), "more than the 0.5 s"),
    "NaN confidence": (lambda c: _conf(np.nan), "non-finite"),
    "inf confidence": (lambda c: _conf(np.inf), "non-finite"),
    "confidence above 1": (lambda c: _conf(3.0), "expected [0, 1]"),
    "class map of half height": (lambda c: _class_map(lambda m: m[::2]), "shape (240, 640)"),
    "class map transposed": (lambda c: _class_map(lambda m: m.T.copy()), "shape (640, 480)"),
    "class map with a channel axis": (
        lambda c: _class_map(lambda m: np.repeat(m[:, :, None], 3, axis=2)),
        "shape (480, 640, 3)",
    ),
    "class map of floats": (lambda c: _class_map(lambda m: m.astype(np.float32)), "float32"),
    "class map with NaN": (
        lambda c: _class_map(lambda m: np.where(m == 0, np.nan, m.astype(np.float64))),
        "float64",
    ),
    "class map with unknown ids": (lambda c: _class_map(lambda m: m * 7), "ids [7, 14]"),
    "a list, not an array": (lambda c: _class_map(lambda m: m.tolist()), "shape list"),
    "not a SegmentationResult": (lambda c: lambda image, res: res.class_map, "ndarray"),
}


@pytest.mark.parametrize("name", list(SEGMENTER_FAULTS))
def test_segmenter_faults_give_a_zero_command_and_say_why(rig, caplog, name) -> None:
    pipe, seg, clock, img = rig
    make, words = SEGMENTER_FAULTS[name]
    seg.fault = make(clock)
    with caplog.at_level(logging.WARNING, logger="trailnav.navigation.pipeline"):
        for i in range(8, 12):  # frame by frame, not only the first
            stamp = PERIOD_S * i
            cmd = pipe.step(Frame(img, stamp, i)).command
            assert_zero_fault(cmd, stamp)
            assert words in cmd.reason, cmd.reason
    assert words in caplog.text and f"frame {i}" in caplog.text
    # The fault clears: good frames give commands again, ramping up from standstill.
    seg.fault = None
    first = pipe.step(Frame(img, PERIOD_S * 12, 12)).command
    ramp = pipe.cfg.controller.max_forward_accel_m_s2 * PERIOD_S
    assert first.status is not CommandStatus.FAULT and 0.0 < first.vx <= ramp + 1e-9


def test_nan_logits_through_the_real_backend_path_never_track(caplog) -> None:
    pipe = NavigationPipeline(NanLogits(), image_checks=False)
    img = np.zeros((48, 64, 3), np.uint8)
    with caplog.at_level(logging.WARNING, logger="trailnav.navigation.pipeline"):
        for i in range(6):
            assert_zero_fault(pipe.step(Frame(img, PERIOD_S * i, i)).command, PERIOD_S * i)
    assert "not finite" in caplog.text


def test_repeated_stamps_are_dropped_with_a_zero_command(rig, caplog) -> None:
    pipe, seg, clock, img = rig
    last = PERIOD_S * 7
    with caplog.at_level(logging.WARNING, logger="trailnav.navigation.pipeline"):
        for i in range(8, 12):
            out = pipe.step(Frame(img, last, i))
            assert_zero_fault(out.command, last)
            assert "repeats the previous frame's" in out.command.reason
            assert out.segmentation is None  # not fed to the filter
    assert "repeats the previous frame's" in caplog.text
    cmd = pipe.step(Frame(img, last + PERIOD_S, 12)).command  # time moves on: frames again
    assert cmd.status is not CommandStatus.FAULT


def test_a_bag_whose_frames_share_one_stamp_does_not_gain_confidence(trail_left) -> None:
    clock = FakeClock()
    pipe = NavigationPipeline(FaultySegmenter(trail_left, clock), clock=clock, image_checks=False)
    img = np.zeros((480, 640, 3), np.uint8)
    cmds = [pipe.step(Frame(img, 12.5, i)).command for i in range(8)]
    for c in cmds[1:]:  # the first frame is the only one with a stamp of its own
        assert_zero_fault(c, 12.5)


def test_a_clock_that_jumps_back_gives_zero_then_starts_afresh(rig, caplog) -> None:
    pipe, seg, clock, img = rig
    with caplog.at_level(logging.WARNING, logger="trailnav.navigation.pipeline"):
        out = pipe.step(Frame(img, 0.5, 8))  # 1.25 s before frame 7
    assert_zero_fault(out.command, 0.5)
    assert "1.250 s before the previous frame's" in out.command.reason
    assert "jumped back" in caplog.text
    nxt = pipe.step(Frame(img, 0.75, 9)).command  # the new time base is followed
    ramp = pipe.cfg.controller.max_forward_accel_m_s2 * PERIOD_S
    assert nxt.status is not CommandStatus.FAULT and 0.0 <= nxt.vx <= ramp + 1e-9


def test_a_change_of_frame_size_resets_and_ramps_up(rig, caplog) -> None:
    pipe, seg, clock, img = rig
    before = pipe.step(Frame(img, PERIOD_S * 8, 8)).command
    small = np.zeros((240, 320, 3), np.uint8)
    with caplog.at_level(logging.WARNING, logger="trailnav.navigation.pipeline"):
        cmd = pipe.step(Frame(small, PERIOD_S * 9, 9)).command
    assert "size changed from 640x480 to 320x240" in caplog.text
    ramp = pipe.cfg.controller.max_forward_accel_m_s2 * PERIOD_S
    assert 0.0 <= cmd.vx <= ramp + 1e-9 < before.vx  # from standstill
    assert abs(cmd.yaw_rate) <= pipe.cfg.controller.max_yaw_rate_rad_s
    assert abs(cmd.stamp - PERIOD_S * 9) <= WATCHDOG_S


@pytest.mark.parametrize(
    "image",
    [np.zeros((480, 640), np.uint8), np.zeros((480, 640, 3), np.float32), np.zeros((1, 1, 3))],
    ids=["grey", "float", "one pixel"],
)
def test_bad_images_give_zero(rig, image) -> None:
    pipe, seg, clock, img = rig
    assert_zero_fault(pipe.step(Frame(image, PERIOD_S * 8, 8)).command, PERIOD_S * 8)


def test_a_non_finite_stamp_gives_zero(rig) -> None:
    pipe, seg, clock, img = rig
    cmd = pipe.step(Frame(img, float("nan"), 8)).command
    assert cmd.status is CommandStatus.FAULT and (cmd.vx, cmd.vy, cmd.yaw_rate) == (0, 0, 0)
    assert "non-finite" in cmd.reason
