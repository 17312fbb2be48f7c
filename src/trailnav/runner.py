"""Replay: the navigation pipeline over a recorded or simulated source, with its outputs.

``trailnav run`` is this module's command line; from Python::

    from trailnav.io import open_source
    from trailnav.navigation import NavigationPipeline
    from trailnav.runner import replay
    from trailnav.segmentation import load_segmenter

    pipeline = NavigationPipeline(load_segmenter(""))          # the bundled int8 model
    result = replay(open_source("walk.mp4"), pipeline, Path("runs/walk"))
    print(result.summary["statuses"], result.rc)

A simulated source, ``sim:SEED``, opens once :mod:`trailnav.sim.source` is imported (it
registers the scheme; ``trailnav run`` imports it when asked for one): this module does not
depend on the simulator.

The frames go through the same :class:`~trailnav.navigation.driver.Driver` the ROS nodes and
the closed-loop simulator step, on the frames' own stamps (a recording has no live clock, so no
watchdog and no latency); a source that reports the body's motion with each frame (``motion()``)
gives it to the path filter. The outputs are the driver's command sink: every frame's command
goes to ``commands.csv`` / ``commands.json``; the annotated frames to
``overlay.mp4``; optionally the images and Twists to a ROS 1 bag (``out.bag``) or a ROS 2 MCAP
bag folder (``out_mcap/``); rates and statuses to ``summary.json``. An output folder that is or
holds the source is refused. The outputs are written in a staging folder inside ``out`` and
renamed into place at the end. Whatever goes wrong (the source, a failed write, SIGINT or
SIGTERM), the last command written is a zero one with the reason, and every output that could
be finished is kept; a source without a frame, or a run whose every frame faulted, is a failure
too (``rc`` 1).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from trailnav.errors import TrailnavError
from trailnav.io import SourceError
from trailnav.io.images import SinkError
from trailnav.io.outdir import BAG_NAMES, check_out, commit_outputs, prepare_out
from trailnav.io.overlay import annotate
from trailnav.io.sinks import BagSink, CommandLog, VideoSink, json_safe, write_json
from trailnav.io.sources import FrameSource, check_fps
from trailnav.navigation.driver import Driver
from trailnav.navigation.pipeline import NavigationPipeline, PipelineOutput
from trailnav.types import CommandStatus, Frame, VelocityCommand

__all__ = ["Interrupted", "Replay", "replay"]

log = logging.getLogger(__name__)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived during :func:`replay`."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _Signals:
    """SIGINT and SIGTERM raise :class:`Interrupted` while a replay runs.

    A signal that arrives while a frame's outputs are written (:meth:`shielded`) is raised
    once they are, so no sink is left halfway through a write; once the run is ``stopping``
    (writing its final zero command and finishing its outputs), further signals are logged
    and ignored. Handlers are installed from the main thread only, and a signal the process
    ignores (``nohup``) stays ignored.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.stopping = False
        self._pending: int | None = None
        self._shield = 0
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Signals:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                if signal.getsignal(sig) is not signal.SIG_IGN:
                    self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.stopping:
            log.warning("%s: already stopping; finishing the outputs", signal.Signals(signum).name)
        elif self._shield:
            self._pending = signum
        else:
            raise Interrupted(signum)

    @contextlib.contextmanager
    def shielded(self) -> Iterator[None]:
        self._shield += 1
        try:
            yield
        finally:
            self._shield -= 1
        if self._pending is not None and not self._shield:
            signum, self._pending = self._pending, None
            raise Interrupted(signum)


@dataclass(frozen=True)
class Replay:
    """What :func:`replay` did.

    Attributes:
        summary: as written to ``summary.json`` (frames, rates, statuses, the error if any,
            the outputs not written and why).
        rc: the exit status: 0 every frame processed; 1 a failure (the source, an output, no
            frame read, every frame a fault); 128 + the signal when interrupted (130 SIGINT,
            143 SIGTERM).
    """

    summary: dict[str, Any]
    rc: int


def replay(
    source: FrameSource,
    pipeline: NavigationPipeline,
    out: Path,
    *,
    video: bool = True,
    bag: str | None = None,
    fps: float = 4.0,
    progress: bool = False,
) -> Replay:
    """Run ``pipeline`` over every frame of ``source`` and write the outputs into ``out``.

    Whatever ends the run early (the source, a failed write, SIGINT or SIGTERM), the last
    command is a zero one with the reason, and every output that could be finished is
    renamed into place (the video playable, the bag indexed); an output whose writes failed
    is not, and ``summary["not_written"]`` says why.

    Args:
        source: the frames (their stamps drive the filter, so a replay is deterministic).
        pipeline: the segmenter and planner.
        out: output folder; a previous run's outputs there are replaced or removed at the end.
            It must not be, or hold, the source.
        video: write ``overlay.mp4`` (at the source's frame rate where it has one, else ``fps``).
        bag: ``"ros1"`` (``out.bag``), ``"mcap"`` (``out_mcap/``) or None.
        fps: the overlay's frame rate for sources without one.
        progress: show a progress bar.

    Raises:
        SinkError: ``out`` is or holds the source, or the output folder or the bag cannot be
            created (nothing has been sent or removed).
    """
    check_out(out, source)
    staging = prepare_out(out)
    try:
        with _Signals() as signals:
            return _replay(source, pipeline, out, staging, signals, video, bag, fps, progress)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


class _Outputs:
    """The runner's command sink: ``commands.csv``, the overlay video, the bag, the counts.

    A frame's command and what goes with it are written with signals held back
    (:meth:`_Signals.shielded`), so no sink is left halfway through a write. The final zero
    (no frame) goes to the commands and the bag, each on its own: a sink that just failed may
    fail again.
    """

    def __init__(
        self,
        commands: CommandLog,
        video: VideoSink | None,
        bag: BagSink | None,
        pipeline: NavigationPipeline,
        signals: _Signals,
        shown: Callable[[str], str],
    ) -> None:
        self.commands, self.video, self.bag = commands, video, bag
        self.pipeline, self.signals, self.shown = pipeline, signals, shown
        self.statuses: Counter[str] = Counter()
        self.first_fault: str | None = None
        self.seg_ms: list[float] = []
        self.plan_ms: list[float] = []
        self.n = 0
        self.closed: set[str] = set()  # sinks already finished ("bag" for the bag)

    def send(
        self, command: VelocityCommand, output: PipelineOutput | None, frame: Frame | None
    ) -> None:
        if output is None or frame is None:
            self._zero(command)
            return
        with self.signals.shielded():  # a signal now is raised after this frame's writes
            self.commands.write(frame.frame_id, command)
            self.statuses[command.status.value] += 1
            if command.status is CommandStatus.FAULT and self.first_fault is None:
                self.first_fault = command.reason
            self.seg_ms.append(output.segment_ms)
            self.plan_ms.append(output.plan_ms)
            self.n += 1
            if self.video is not None:  # every frame, faults included (dimmed, the reason)
                self.video.write(annotate(frame.image, output, self.pipeline.planner.camera))
            if self.bag is not None:
                self.bag.write(frame.image, frame.stamp_s, command)

    def _zero(self, zero: VelocityCommand) -> None:
        """The final zero command, to the commands and the bag if still open."""
        bag = self.bag
        writes: list[tuple[str, Callable[[], None]]] = [
            ("commands", lambda: self.commands.write(-1, zero))
        ]
        if bag is not None and not bag.failed and "bag" not in self.closed:
            writes.append(("bag", lambda: bag.write_command(zero.stamp, zero)))
        for what, write in writes:
            try:
                write()
            except Exception as err:  # reported; the other outputs are still written
                log.error(
                    "could not write the zero command to the %s: %s", what, self.shown(str(err))
                )


def _median(values: list[float], digits: int) -> float | None:
    return round(sorted(values)[len(values) // 2], digits) if values else None


def _replay(
    source: FrameSource,
    pipeline: NavigationPipeline,
    out: Path,
    staging: Path,
    signals: _Signals,
    video: bool,
    bag: str | None,
    fps: float,
    progress: bool,
) -> Replay:
    # The bag first: a folder where no bag can be written fails before commands.csv exists.
    bag_sink = BagSink(staging / BAG_NAMES[bag], fmt=bag) if bag else None
    video_fps = float(getattr(source, "fps", fps) or fps)
    try:
        video_fps = check_fps(video_fps, f"{source.name}: frame rate")
    except SourceError as err:
        log.warning("%s; the overlay video plays at %g frames/s", err, fps)
        video_fps = fps
    video_sink = VideoSink(staging / "overlay.mp4", fps=video_fps) if video else None
    commands = CommandLog(staging / "commands.csv")
    sinks: dict[str, CommandLog | VideoSink | BagSink] = {"commands.csv": commands}
    if video_sink is not None:
        sinks["overlay.mp4"] = video_sink
    if bag_sink is not None and bag is not None:
        sinks[BAG_NAMES[bag]] = bag_sink
    not_written: dict[str, str] = {}  # output -> why it is not in place
    error: str | None = None
    failure = ""  # what failed, for the output that failed
    rc = 0

    def shown(text: str) -> str:  # messages name the outputs' final paths
        return text.replace(f"{staging}{os.sep}", f"{out}{os.sep}")

    outputs = _Outputs(commands, video_sink, bag_sink, pipeline, signals, shown)
    # Recorded frames: the driver runs on their stamps (no live clock, so no watchdog), and
    # each command goes to the outputs as the frame is processed. A source that reports the
    # body's motion with each frame (motion(), as the driver's frame sources do) gives it to
    # the filter; otherwise the last command stands in.
    driver = Driver(pipeline, outputs)
    t0 = time.perf_counter()
    try:
        frames = tqdm(source, total=len(source) or None, disable=not progress, unit="frame")
        driver.run(frames, getattr(source, "motion", None))
    except (Exception, KeyboardInterrupt) as err:
        # Fail safe, whatever went wrong (the source, a sink, a bug, a signal): the last
        # command is a zero one with the reason, and what was written so far is kept.
        signals.stopping = True
        n = outputs.n
        if isinstance(err, Interrupted):
            name = signal.Signals(err.signum).name
            error, rc = f"interrupted ({name}) after {n} frames", 128 + err.signum
        elif isinstance(err, KeyboardInterrupt):
            error, rc = f"interrupted after {n} frames", 130
        elif isinstance(err, SourceError):
            error, rc = f"source {source.name} failed after {n} frames: {err}", 1
        elif isinstance(err, TrailnavError | OSError):
            error, rc = f"failed after {n} frames: {shown(str(err))}", 1
        else:
            error, rc = f"failed after {n} frames: {type(err).__name__}: {shown(str(err))}", 1
            log.exception("unexpected error")
        log.error("%s -> zero velocity", error)
        failure = shown(str(err))
    signals.stopping = True
    n, statuses, closed = outputs.n, outputs.statuses, outputs.closed
    if error is None and n == 0:
        error, rc = f"no frames read from {source.name}", 1
        log.error("%s -> zero velocity", error)

    if error is not None:
        # An output whose writes failed goes first: on a full disk that frees room for the
        # zero command and the summaries.
        for name, sink in sinks.items():
            if sink.failed and not isinstance(sink, CommandLog):
                sink.discard()
                not_written[name] = failure
        driver.final_zero(error, CommandStatus.FAULT)  # to the commands and the bag if open
    elif statuses[CommandStatus.FAULT.value] == n:
        error, rc = f"every one of {n} frames faulted: first reason: {outputs.first_fault}", 1
        log.error("%s", error)
    # The video and the bag are finished before the commands, so that a failure there (the
    # bag's index on a full disk) still ends the commands with a zero one.
    for name, sink in [*list(sinks.items())[1:], ("commands.csv", commands)]:
        if name in not_written:
            continue
        try:
            sink.close()
        except Exception as err3:  # reported; the other sinks are still closed
            not_written[name] = shown(str(err3))
            log.error("could not finish %s: %s", name, not_written[name])
            sink.discard()
            if error is None and sink is not commands:
                error, rc = not_written[name], 1
                driver.final_zero(error, CommandStatus.FAULT)
        closed.add("bag" if sink is bag_sink else name)
    try:
        write_json(staging / "commands.json", {"commands": commands.rows}, indent=1)
    except SinkError as err4:
        not_written["commands.json"] = shown(str(err4))
        log.error("%s", not_written["commands.json"])
    wall = time.perf_counter() - t0
    if video_sink is not None and "overlay.mp4" not in not_written and not video_sink.frames:
        not_written["overlay.mp4"] = "no frame to write"
    finished = [
        name
        for name in ("commands.csv", "commands.json", "overlay.mp4", BAG_NAMES.get(bag or ""))
        if name and name not in not_written and (staging / name).exists()
    ]
    not_written.update(commit_outputs(out, staging, finished))
    summary: dict[str, Any] = {
        "source": source.name,
        "frames": n,
        "wall_s": round(wall, 3),
        "frames_per_s": round(n / wall, 2) if wall > 0 else 0.0,
        "segment_ms_median": _median(outputs.seg_ms, 2),
        "plan_ms_median": _median(outputs.plan_ms, 3),
        "statuses": dict(statuses),
        "error": error,
        "not_written": not_written,
    }
    if video_sink is not None:
        summary["video_frames"] = video_sink.frames
        summary["video_frames_resized"] = video_sink.resized
    if not_written and error is None:
        error, rc = "outputs not written: " + "; ".join(not_written.values()), 1
        summary["error"] = error
    try:
        write_json(staging / "summary.json", summary)
        os.replace(staging / "summary.json", out / "summary.json")
    except (SinkError, OSError) as err5:
        not_written["summary.json"] = shown(str(err5))
        log.error("%s", not_written["summary.json"])
        with contextlib.suppress(OSError):  # a previous run's summary would be taken for this one's
            (out / "summary.json").unlink(missing_ok=True)
    if not_written and error is None:
        error, rc = "outputs not written: " + "; ".join(not_written.values()), 1
        summary["error"] = error
    return Replay(json_safe(summary), rc if error else 0)
