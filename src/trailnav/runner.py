"""Replay: the navigation pipeline over a recorded or simulated source, with its outputs.

``trailnav run`` is this module's command line; from Python::

    from trailnav.navigation import NavigationPipeline
    from trailnav.runner import open_source, replay
    from trailnav.segmentation import load_segmenter

    pipeline = NavigationPipeline(load_segmenter(""))          # the bundled int8 model
    result = replay(open_source("walk.mp4"), pipeline, Path("runs/walk"))
    print(result.summary["statuses"], result.rc)

Every frame's command goes to ``commands.csv`` / ``commands.json``; the annotated frames to
``overlay.mp4``; optionally the images and Twists to a ROS 1 bag (``out.bag``) or a ROS 2 MCAP
bag folder (``out_mcap/``); rates and statuses to ``summary.json``. Whatever goes wrong (the
source, a sink, an interrupt), the last command written is a zero one with the reason, and what
was written so far is kept.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from trailnav.errors import TrailnavError
from trailnav.io import SourceError
from trailnav.io import open_source as open_io_source
from trailnav.io.images import SinkError
from trailnav.io.overlay import annotate
from trailnav.io.sinks import BagSink, CommandLog, VideoSink
from trailnav.io.sources import FrameSource, check_fps
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.types import CommandStatus, VelocityCommand

__all__ = ["BAG_NAMES", "OUTPUTS", "Replay", "open_source", "prepare_out", "replay"]

log = logging.getLogger(__name__)

OUTPUTS = (
    "commands.csv", "commands.json", "summary.json", "overlay.mp4", "out.bag", "out_mcap"
)  # fmt: skip
BAG_NAMES = {"ros1": "out.bag", "mcap": "out_mcap"}


def open_source(spec: str | Path, topic: str | None = None, fps: float = 4.0) -> FrameSource:
    """Any frame source by name, the simulator included.

    ``sim:SEED`` is the simulator's camera along trail SEED; anything else is what
    :func:`trailnav.io.open_source` opens (image folder, video, bag, ``realsense``).

    Raises:
        SourceError: the name is of no known kind, or its file does not exist.
    """
    text = str(spec)
    if text.startswith("sim:"):
        try:
            seed = int(text[4:])
        except ValueError:
            raise SourceError(f"{text}: expected sim:SEED with an integer seed") from None
        try:  # the simulator (and its scipy) only when a simulated source is asked for
            from trailnav.sim.source import SimSource
        except ImportError as err:
            raise SourceError(
                f"{text}: the simulator needs the 'sim' extra (pip install 'trailnav[sim]'): {err}"
            ) from err
        return SimSource(seed, fps=fps)
    return open_io_source(spec, topic=topic, fps=fps)


def prepare_out(out: Path, video: bool, bag: str | None) -> None:
    """Create the output folder; remove a previous run's outputs that this run does not write.

    Raises:
        SinkError: the folder cannot be created (an existing file, a read-only parent).
    """
    if out.exists() and not out.is_dir():
        raise SinkError(f"--out {out}: exists and is not a folder; choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SinkError(
            f"--out {out}: cannot create the output folder ({err.strerror or err}); "
            "choose a writable --out"
        ) from err
    writes = {"commands.csv", "commands.json", "summary.json"}
    writes |= {"overlay.mp4"} if video else set()
    writes |= {BAG_NAMES[bag]} if bag else set()
    old = [name for name in OUTPUTS if (out / name).exists()]
    stale = [name for name in old if name not in writes]
    for name in stale:
        try:
            if (out / name).is_dir():
                shutil.rmtree(out / name)
            else:
                (out / name).unlink()
        except OSError as err:
            raise SinkError(
                f"{out / name}: cannot remove this output of a previous run ({err.strerror})"
            ) from err
    if old:
        log.warning(
            "--out %s holds a previous run's outputs: %s%s",
            out,
            "replacing " + ", ".join(n for n in old if n in writes) if set(old) & writes else "",
            ("; removed " + ", ".join(stale) + " (this run does not write them)") if stale else "",
        )


@dataclass(frozen=True)
class Replay:
    """What :func:`replay` did.

    Attributes:
        summary: as written to ``summary.json`` (frames, rates, statuses, the error if any).
        rc: the exit status: 0 every frame processed, 1 a failure, 130 interrupted.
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

    Args:
        source: the frames (their stamps drive the filter, so a replay is deterministic).
        pipeline: the segmenter and planner.
        out: output folder; a previous run's outputs there are replaced or removed.
        video: write ``overlay.mp4`` (at the source's frame rate where it has one, else ``fps``).
        bag: ``"ros1"`` (``out.bag``), ``"mcap"`` (``out_mcap/``) or None.
        fps: the overlay's frame rate for sources without one.
        progress: show a progress bar.

    Raises:
        SinkError: the output folder or the bag cannot be created (nothing has been sent).
    """
    prepare_out(out, video=video, bag=bag)
    # The bag first: a folder where no bag can be written fails before commands.csv exists.
    bag_sink = BagSink(out / BAG_NAMES[bag], fmt=bag) if bag else None
    video_fps = float(getattr(source, "fps", fps) or fps)
    try:
        video_fps = check_fps(video_fps, f"{source.name}: frame rate")
    except SourceError as err:
        log.warning("%s; the overlay video plays at %g frames/s", err, fps)
        video_fps = fps
    video_sink = VideoSink(out / "overlay.mp4", fps=video_fps) if video else None
    commands = CommandLog(out / "commands.csv", out / "commands.json")
    statuses: Counter[str] = Counter()
    seg_ms: list[float] = []
    plan_ms: list[float] = []
    n = 0
    last_stamp = 0.0
    error: str | None = None
    rc = 0
    t0 = time.perf_counter()
    try:
        for frame in tqdm(source, total=len(source) or None, disable=not progress, unit="frame"):
            res = pipeline.step(frame)
            cmd = res.command
            last_stamp = frame.stamp_s
            commands.write(frame.frame_id, cmd)
            statuses[cmd.status.value] += 1
            seg_ms.append(res.segment_ms)
            plan_ms.append(res.plan_ms)
            n += 1
            if video_sink is not None:  # every frame, faults included (dimmed, with the reason)
                video_sink.write(annotate(frame.image, res, pipeline.planner.camera))
            if bag_sink is not None:
                bag_sink.write(frame.image, frame.stamp_s, cmd)
    except (Exception, KeyboardInterrupt) as err:
        # Fail safe, whatever went wrong (the source, a sink, a bug): the last command is a
        # zero one with the reason, and what was written so far is kept.
        if isinstance(err, KeyboardInterrupt):
            error, rc = f"interrupted after {n} frames", 130
        elif isinstance(err, SourceError):
            error, rc = f"source {source.name} failed after {n} frames: {err}", 1
        elif isinstance(err, TrailnavError | OSError):
            error, rc = f"failed after {n} frames: {err}", 1
        else:
            error, rc = f"failed after {n} frames: {type(err).__name__}: {err}", 1
            log.exception("unexpected error")
        log.error("%s -> zero velocity", error)
        stop = VelocityCommand.zero(last_stamp, CommandStatus.FAULT, error)
        # Each fail-safe write on its own: a sink that just failed may fail again.
        writes = [("commands", lambda: commands.write(-1, stop))]
        if bag_sink is not None:
            writes.append(("bag", lambda: bag_sink.write_command(last_stamp, stop)))
        for what, write in writes:
            try:
                write()
            except Exception as err2:  # reported; the other outputs are still written
                log.error("could not write the zero command to the %s: %s", what, err2)
    finally:
        for sink in (commands, video_sink, bag_sink):
            if sink is None:
                continue
            try:
                sink.close()
            except Exception as err3:  # reported; the other sinks are still closed
                log.error("could not close %s: %s", type(sink).__name__, err3)
                error = error or f"could not close {type(sink).__name__}: {err3}"
                rc = rc or 1
    wall = time.perf_counter() - t0
    summary: dict[str, Any] = {
        "source": source.name,
        "frames": n,
        "wall_s": round(wall, 3),
        "frames_per_s": round(n / wall, 2) if wall > 0 else 0.0,
        "segment_ms_median": round(sorted(seg_ms)[len(seg_ms) // 2], 2) if seg_ms else None,
        "plan_ms_median": round(sorted(plan_ms)[len(plan_ms) // 2], 3) if plan_ms else None,
        "statuses": dict(statuses),
        "error": error,
    }
    if video_sink is not None:
        summary["video_frames"] = video_sink.frames
        summary["video_frames_resized"] = video_sink.resized
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return Replay(summary, rc if error else 0)
