"""``trailnav run``: the navigation pipeline over a video, an image folder or a bag."""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import time
from collections import Counter
from pathlib import Path
from typing import Any

from trailnav.errors import TrailnavError

__all__ = ["add_parser", "cmd_run", "load_navigation_config"]

log = logging.getLogger(__name__)

EPILOG = """\
examples:
  trailnav run --source walk.mp4 --out runs/walk
  trailnav run --source frames/ --fps 4 --out runs/frames
  trailnav run --source garden.bag --topic /camera/color/image_raw --bag --out runs/bag
  trailnav run --source rosbag2_folder --bag mcap --out runs/mcap   # ROS 2 bag in, MCAP out
  trailnav run --source walk.mp4 --model my_site_int8.onnx --config nav.yaml
  trailnav run --source sim:3 --fps 4 --out runs/sim3          # the simulator's camera, trail 3
  trailnav run --source realsense --out runs/live              # needs trailnav[realsense]
"""


def add_parser(sub: Any) -> None:
    """Register ``run``."""
    p = sub.add_parser(
        "run",
        help="run the pipeline over a video, image folder or ROS bag; write commands and video",
        description="Process every frame of the source (frame stamps drive the filter, so a "
        "replay is deterministic); write commands.csv, commands.json, overlay.mp4 and, with "
        "--bag, a ROS 1 bag (or with --bag mcap a ROS 2 MCAP bag) with the images and /cmd_vel "
        "Twists; print rates and a summary.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--source",
        required=True,
        help="video file, image folder, bag, sim:SEED (simulated camera) or realsense[:SERIAL]",
    )
    p.add_argument("--topic", default=None, help="image topic in a bag")
    p.add_argument(
        "--fps",
        type=float,
        default=4.0,
        help="frame rate of an image folder or sim: source (above 0, at most 1000)",
    )
    p.add_argument("--model", default="", help="ONNX model (default: the bundled int8 model)")
    p.add_argument("--providers", default="cpu", help=PROVIDERS_HELP)
    p.add_argument("--config", type=Path, help="YAML filling NavigationConfig")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/run"),
        help="output folder (a previous run's outputs there are replaced or removed)",
    )
    p.add_argument("--no-video", action="store_true", help="do not write overlay.mp4")
    p.add_argument(
        "--bag",
        nargs="?",
        const="ros1",
        choices=("ros1", "mcap"),
        default=None,
        help="also write the images and Twists as a bag: ros1 (the default) writes out.bag, "
        "mcap a ROS 2 bag folder out_mcap/ whose out_mcap.mcap Foxglove opens directly",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)


def load_navigation_config(path: Path | None) -> Any:
    """NavigationConfig from a YAML file, or the defaults."""
    from trailnav.config import NavigationConfig, load_yaml

    return load_yaml(NavigationConfig, path) if path else NavigationConfig()


PROVIDERS_HELP = (
    "ONNX Runtime execution providers: cpu (default), auto (TensorRT, CUDA, CPU: those "
    "installed, e.g. onnxruntime-gpu on a Jetson), or a comma-separated list such as "
    "TensorrtExecutionProvider,CPUExecutionProvider"
)


OUTPUTS = (
    "commands.csv", "commands.json", "summary.json", "overlay.mp4", "out.bag", "out_mcap"
)  # fmt: skip
BAG_NAMES = {"ros1": "out.bag", "mcap": "out_mcap"}


def prepare_out(out: Path, video: bool, bag: str | None) -> None:
    """Create the output folder; remove a previous run's outputs that this run does not write.

    Raises:
        SinkError: the folder cannot be created (an existing file, a read-only parent).
    """
    from trailnav.io.images import SinkError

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


def cmd_run(args: argparse.Namespace) -> int:
    """Run the pipeline over the source; 0 when every frame was processed."""
    from tqdm import tqdm

    from trailnav.io import SourceError, open_source
    from trailnav.io.overlay import annotate
    from trailnav.io.sinks import BagSink, CommandLog, VideoSink
    from trailnav.io.sources import check_fps
    from trailnav.navigation.pipeline import NavigationPipeline
    from trailnav.segmentation.backends import load_segmenter
    from trailnav.types import CommandStatus, VelocityCommand

    # Everything that can be wrong with the inputs fails here, before any command is sent.
    check_fps(args.fps, "--fps")
    nav = load_navigation_config(args.config)
    source = open_source(args.source, topic=args.topic, fps=args.fps)
    segmenter = load_segmenter(args.model, args.providers)
    pipeline = NavigationPipeline(segmenter, nav)

    out: Path = args.out
    prepare_out(out, video=not args.no_video, bag=args.bag)
    # The bag first: a folder where no bag can be written fails before commands.csv exists.
    bag = BagSink(out / BAG_NAMES[args.bag], fmt=args.bag) if args.bag else None
    # The overlay plays at the source's own rate where it has one (a video file), else --fps.
    video_fps = float(getattr(source, "fps", args.fps) or args.fps)
    try:
        video_fps = check_fps(video_fps, f"{source.name}: frame rate")
    except SourceError as err:
        log.warning("%s; the overlay video plays at --fps %g", err, args.fps)
        video_fps = args.fps
    video = None if args.no_video else VideoSink(out / "overlay.mp4", fps=video_fps)
    log_ = CommandLog(out / "commands.csv", out / "commands.json")
    statuses: Counter[str] = Counter()
    seg_ms: list[float] = []
    plan_ms: list[float] = []
    n = 0
    last_stamp = 0.0
    error: str | None = None
    rc = 0
    t0 = time.perf_counter()
    try:
        for frame in tqdm(source, total=len(source) or None, disable=args.quiet, unit="frame"):
            res = pipeline.step(frame)
            cmd = res.command
            last_stamp = frame.stamp_s
            log_.write(frame.frame_id, cmd)
            statuses[cmd.status.value] += 1
            seg_ms.append(res.segment_ms)
            plan_ms.append(res.plan_ms)
            n += 1
            if video is not None:  # every frame, faults included (dimmed, with the reason)
                video.write(annotate(frame.image, res, pipeline.planner.camera))
            if bag is not None:
                bag.write(frame.image, frame.stamp_s, cmd)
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
        writes = [("commands", lambda: log_.write(-1, stop))]
        if bag is not None:
            writes.append(("bag", lambda: bag.write_command(last_stamp, stop)))
        for what, write in writes:
            try:
                write()
            except Exception as err2:  # reported; the other outputs are still written
                log.error("could not write the zero command to the %s: %s", what, err2)
    finally:
        for sink in (log_, video, bag):
            if sink is None:
                continue
            try:
                sink.close()
            except Exception as err3:  # reported; the other sinks are still closed
                log.error("could not close %s: %s", type(sink).__name__, err3)
                error = error or f"could not close {type(sink).__name__}: {err3}"
                rc = rc or 1
    wall = time.perf_counter() - t0
    summary = {
        "source": source.name,
        "frames": n,
        "wall_s": round(wall, 3),
        "frames_per_s": round(n / wall, 2) if wall > 0 else 0.0,
        "segment_ms_median": round(sorted(seg_ms)[len(seg_ms) // 2], 2) if seg_ms else None,
        "plan_ms_median": round(sorted(plan_ms)[len(plan_ms) // 2], 3) if plan_ms else None,
        "statuses": dict(statuses),
        "error": error,
    }
    if video is not None:
        summary["video_frames"] = video.frames
        summary["video_frames_resized"] = video.resized
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    return rc if error else 0
