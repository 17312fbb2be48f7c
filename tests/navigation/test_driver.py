"""The one driver loop under every front end: latency, hold, watchdog, admission, fail-safe."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.navigation.conftest import draw_ground_trail

from trailnav.camera import Camera
from trailnav.errors import ConfigError
from trailnav.navigation.driver import Driver
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.types import BodyMotion, CommandStatus, Frame, SegmentationResult, VelocityCommand

W, H = 160, 120


class Trail:
    """A segmenter that sees a straight trail slightly to the left, whatever the image."""

    def __init__(self, camera: Camera) -> None:
        self.map = draw_ground_trail(camera, W, H, 0.2, 0.0)

    def segment(self, image: np.ndarray) -> SegmentationResult:
        return SegmentationResult(self.map.copy())


class Sink:
    def __init__(self) -> None:
        self.sent: list[tuple[float, VelocityCommand, PipelineOutput | None]] = []
        self.now = lambda: 0.0

    def send(self, command, output, frame) -> None:  # type: ignore[no-untyped-def]
        self.sent.append((self.now(), command, output))


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def frame(stamp: float, i: int = 0) -> Frame:
    return Frame(np.zeros((H, W, 3), np.uint8), stamp, i)


def make(camera: Camera, **kw):  # type: ignore[no-untyped-def]
    clock, sink = Clock(), Sink()
    sink.now = clock
    pipe = NavigationPipeline(Trail(camera), image_checks=False)
    return Driver(pipe, sink, clock=clock, **kw), clock, sink


def walk(driver: Driver, clock: Clock, until_s: float, period_s: float = 0.25) -> None:
    """Frames every ``period_s`` (stamped when processed), the driver checked every 20 ms."""
    next_frame, i = 0.0, 0
    while clock.t < until_s - 1e-9:
        if clock.t >= next_frame - 1e-9:
            driver.step(frame(clock.t, i))
            next_frame, i = next_frame + period_s, i + 1
        driver.check()
        clock.t = round(clock.t + 0.02, 9)


def test_a_frames_command_takes_effect_latency_later_and_is_held(camera) -> None:
    driver, clock, sink = make(camera, latency_s=0.3)
    out = driver.step(frame(0.0))
    assert out.command.status is CommandStatus.TRACKING
    assert sink.sent == [] and driver.command.status is CommandStatus.STOPPED  # not yet
    clock.t = 0.29
    driver.check()
    assert sink.sent == []
    clock.t = 0.3
    assert driver.check() is out.command  # in effect now, with the output behind it
    assert sink.sent == [(0.3, out.command, out)]
    clock.t = 5.0  # no watchdog configured: the command is held
    assert driver.check() is out.command and len(sink.sent) == 1


def test_the_watchdog_zeroes_after_the_timeout_not_while_a_command_waits(camera) -> None:
    driver, clock, sink = make(camera, no_frame_timeout_s=0.5, latency_s=0.7)
    walk(driver, clock, 1.0)  # frames at 0, 0.26, 0.5, 0.76; their commands 0.7 s later
    assert [(t, c.status) for t, c, _ in sink.sent] == [
        (0.7, CommandStatus.TRACKING),
        (0.96, CommandStatus.TRACKING),
    ]
    while clock.t < 1.7:  # frames stopped at 0.76: the watchdog expires at 1.26
        driver.check()
        clock.t = round(clock.t + 0.02, 9)
    times = [(t, c.status) for t, c, _ in sink.sent]
    # ... but waits until no command is waiting to take effect: the last one, at 1.46
    stopped = [t for t, s in times if s is CommandStatus.STOPPED]
    assert times[3] == (1.46, CommandStatus.TRACKING) and stopped[0] == 1.46
    assert all(s is CommandStatus.STOPPED for _, s in times[4:]) and len(times) > 8
    assert driver.command.reason == "no frame for 0.5 s on the camera"
    assert driver.command.vx == driver.command.vy == driver.command.yaw_rate == 0.0


def test_stale_frames_are_dropped_and_the_watchdog_says_how_old(camera) -> None:
    logs: list[tuple[str, str]] = []
    driver, clock, sink = make(
        camera, no_frame_timeout_s=0.5, max_frame_age_s=0.2, log=lambda *a: logs.append(a)
    )
    clock.t = 1.0
    assert driver.admit(0.9) and not driver.admit(0.7)  # 0.3 s old: dropped, no command
    assert driver.dropped_old == 1 and sink.sent == []
    clock.t = 1.2
    zero = driver.check()
    assert zero.status is CommandStatus.STOPPED
    assert "but are stale: 0.30 s old when picked up, more than max_frame_age_s 0.2" in zero.reason
    assert [lvl for lvl, m in logs if "stale" in m] == ["warn"]
    driver.check()  # the same reason again: not warned again
    assert [lvl for lvl, m in logs if "stale" in m] == ["warn"]
    driver.step(frame(1.2))
    assert ("info", "frames are back") in logs


def test_a_frame_stamped_ahead_is_a_clock_fault_that_ramps_up_again(camera) -> None:
    logs: list[tuple[str, str]] = []
    driver, clock, sink = make(
        camera, no_frame_timeout_s=0.5, max_clock_skew_s=0.1, log=lambda *a: logs.append(a)
    )
    walk(driver, clock, 2.0)
    walking = driver.command
    assert walking.status is CommandStatus.TRACKING and walking.vx > 0.1
    for _ in range(2):
        assert not driver.admit(clock.t + 3.0)
    fault = driver.command
    assert fault.status is CommandStatus.FAULT and fault.vx == 0.0
    assert "stamped 3.00 s ahead" in fault.reason and "max_clock_skew_s 0.1 s" in fault.reason
    assert sum("clock fault" in m for _, m in logs) == 1  # warned once while ahead
    assert driver.admit(clock.t + 0.05)  # within the skew: a frame like any other
    assert ("info", "frame stamps are in step with this clock again") in logs
    clock.t += 0.25
    again = driver.step(frame(clock.t)).command
    assert 0.0 < again.vx < walking.vx  # from standstill, under the acceleration limit


def test_a_refused_frame_counts_for_the_watchdog(camera) -> None:
    driver, clock, sink = make(camera, no_frame_timeout_s=0.5)
    clock.t = 0.4
    cmd = driver.refuse(0.4, "image 160x120, but camera_info says 320x240")
    assert cmd.status is CommandStatus.FAULT and sink.sent[-1][1] is cmd
    clock.t = 0.8  # 0.4 s after the refusal: the watchdog waits
    assert driver.check() is cmd
    clock.t = 0.95
    assert driver.check().status is CommandStatus.STOPPED


def test_nothing_is_sent_after_the_final_zero(camera) -> None:
    driver, clock, sink = make(camera, no_frame_timeout_s=0.5)
    driver.final_zero("shutdown (SIGINT)")
    last = sink.sent[-1][1]
    assert (last.status, last.reason, last.vx) == (CommandStatus.STOPPED, "shutdown (SIGINT)", 0)
    driver.step(frame(0.1))
    clock.t = 2.0
    driver.check()
    driver.final_zero("again")
    assert len(sink.sent) == 1 and driver.command is last


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"no_frame_timeout_s": 0.5, "clock": None}, "no_frame_timeout_s: a watchdog needs a"),
        ({"latency_s": -0.1}, "latency_s: expected a non-negative number of seconds"),
        ({"max_frame_age_s": 0.0}, "max_frame_age_s: expected a positive number"),
        ({"no_frame_timeout_s": math.nan}, "no_frame_timeout_s: expected a non-negative"),
    ],
)
def test_bad_timing_is_refused_naming_the_setting(camera, kw, match) -> None:
    pipe = NavigationPipeline(Trail(camera), image_checks=False)
    with pytest.raises(ConfigError, match=match):
        Driver(pipe, Sink(), **{"clock": Clock(), **kw})


def test_a_replay_runs_on_frame_time_and_sends_every_frames_command(camera) -> None:
    """Without a clock the driver runs on the frames' stamps; a frame with a NaN stamp still
    gets its command (a FAULT or not), and the final zero carries the last stamp."""
    sink = Sink()
    driver = Driver(NavigationPipeline(Trail(camera), image_checks=False), sink)
    driver.run([frame(0.0, 0), frame(0.25, 1), frame(math.nan, 2), frame(0.5, 3)])
    assert [o.command.stamp for _, c, o in sink.sent if o is not None][:2] == [0.0, 0.25]
    assert len(sink.sent) == 4
    driver.final_zero("end", CommandStatus.FAULT)
    assert sink.sent[-1][1].stamp == 0.5 and sink.sent[-1][2] is None


class Source:
    """Two frames, then nothing; the odometry of a robot walking at 0.4 m/s."""

    def __init__(self) -> None:
        self.frames = [frame(0.0, 0), frame(0.25, 1)]

    def poll(self) -> Frame | None:
        return self.frames.pop(0) if self.frames else None

    def motion(self) -> BodyMotion:
        return BodyMotion(0.4, 0.0, 0.0)


def test_tick_takes_the_sources_frame_with_its_motion(camera, monkeypatch) -> None:
    clock, sink = Clock(), Sink()
    pipe = NavigationPipeline(Trail(camera), image_checks=False)
    seen = []
    step = pipe.step
    monkeypatch.setattr(pipe, "step", lambda f, m=None: seen.append((f.frame_id, m)) or step(f, m))
    driver = Driver(pipe, sink, source=Source(), clock=clock)
    outs = [driver.tick() for _ in range(3)]
    assert [o is not None for o in outs] == [True, True, False]
    assert seen == [(0, BodyMotion(0.4, 0.0, 0.0)), (1, BodyMotion(0.4, 0.0, 0.0))]
    assert driver.processed == 2 and len(sink.sent) == 2
