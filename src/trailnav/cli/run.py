"""``trailnav run``: the navigation pipeline over a video, an image folder or a bag."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import FieldFlag, FieldFlags
from trailnav.config import NavigationConfig, SegmenterConfig, load_yaml
from trailnav.io.images import SourceError
from trailnav.io.outdir import check_out
from trailnav.io.sources import FrameSource, check_fps, open_source
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.runner import replay
from trailnav.segmentation.backends import load_segmenter

__all__ = ["RUN_FLAGS", "add_parser", "cmd_run", "load_navigation_config", "open_run_source"]

EPILOG = """\
examples:
  trailnav run --source walk.mp4 --out runs/walk
  trailnav run --source frames/ --fps 4 --out runs/frames
  trailnav run --source garden.bag --topic /camera/color/image_raw --bag --out runs/bag
  trailnav run --source rosbag2_folder --bag mcap --out runs/mcap   # ROS 2 bag in, MCAP out
  trailnav run --source walk.mp4 --model my_site_int8.onnx --config nav.yaml
  trailnav run --source sim:3 --fps 4 --out runs/sim3          # the simulator's camera, trail 3
  trailnav run --source fork_photos/ --branch left --out runs/left   # the left branch at forks
  trailnav run --source realsense --out runs/live              # needs trailnav[realsense]
"""


# The segmenter's flags (its fields': the ROS nodes take the same).
RUN_FLAGS = FieldFlags(
    SegmenterConfig, FieldFlag("--model", "model"), FieldFlag("--providers", "providers")
)
# The navigation settings a flag sets (over --config's).
NAV_FLAGS = FieldFlags(NavigationConfig, FieldFlag("--branch", "fork.branch", metavar="INTENT"))


def add_parser(sub: Any) -> None:
    """Register ``run``."""
    p = sub.add_parser(
        "run",
        help="run the pipeline over a video, image folder or ROS bag; write commands and video",
        description="Process every frame of the source (frame stamps drive the filter, so a "
        "replay is deterministic); write commands.csv, commands.json, overlay.mp4 and, with "
        "--bag, a ROS 1 bag (or with --bag mcap a ROS 2 MCAP bag) with the images and /cmd_vel "
        "Twists; print rates and a summary. Outputs are written in a hidden staging folder in "
        "--out and renamed into place at the end. SIGINT and SIGTERM stop the run with a final "
        "zero command and finished outputs (exit 130 / 143); a failed write (a full disk) stops "
        "it with a zero command and an error naming the file; a run with no frame read, or "
        "whose every frame faulted, exits 1.",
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
    RUN_FLAGS.add_to(p)
    p.add_argument("--config", type=Path, help="YAML filling NavigationConfig")
    NAV_FLAGS.add_to(p)
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/run"),
        help="output folder, which must not be or hold the source (a previous run's outputs "
        "there are replaced or removed at the end)",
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


def load_navigation_config(path: Path | None) -> NavigationConfig:
    """NavigationConfig from a YAML file, or the defaults."""
    return load_yaml(NavigationConfig, path) if path else NavigationConfig()


def open_run_source(spec: str, topic: str | None = None, fps: float = 4.0) -> FrameSource:
    """``--source``: what :func:`trailnav.io.open_source` opens, the simulator's ``sim:SEED`` too.

    The simulator (and its scipy) is imported only when a simulated source is asked for; its
    module registers the ``sim`` scheme.

    Raises:
        SourceError: the simulator is not installed, or the source cannot be opened.
    """
    if spec.startswith("sim:"):
        try:
            import trailnav.sim.source  # noqa: F401  (registers sim:SEED)
        except ImportError as err:
            raise SourceError(
                f"{spec}: the simulator needs the 'sim' extra (pip install 'trailnav[sim]'): {err}"
            ) from err
    return open_source(spec, topic=topic, fps=fps)


def cmd_run(args: argparse.Namespace) -> int:
    """Run the pipeline over the source; 0 when every frame was processed.

    1 when the source or an output failed, no frame was read or every frame faulted (the
    reason on stderr and in the summary's ``error``), 130 / 143 after SIGINT / SIGTERM.
    """
    # Everything that can be wrong with the inputs fails here, before any command is sent.
    check_fps(args.fps, "--fps")
    nav = NAV_FLAGS.apply(load_navigation_config(args.config), args)
    seg = RUN_FLAGS.apply(SegmenterConfig(), args)
    source = open_run_source(args.source, topic=args.topic, fps=args.fps)
    check_out(args.out, source)
    pipeline = NavigationPipeline(load_segmenter(seg.model, seg.providers), nav)
    result = replay(
        source,
        pipeline,
        args.out,
        video=not args.no_video,
        bag=args.bag,
        fps=args.fps,
        progress=not args.quiet,
    )
    print(json.dumps(result.summary, indent=2))
    if result.rc:
        print(f"trailnav run: error: {result.summary['error']}", file=sys.stderr)
    return result.rc
