"""``trailnav bench``: benchmarks, each with its baseline measured in the same process."""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path
from typing import Any

from trailnav.cli.arguments import FieldFlag, FieldFlags
from trailnav.config import SegmenterConfig

__all__ = ["add_parser", "cmd_bench"]

EPILOG = """\
examples:
  trailnav bench sim --json sim.json
  trailnav bench planner --json planner.json
  trailnav bench segment --json segment.json               # all models, 320x240 and 640x480
  trailnav bench segment --models erfnet_pegasus_fast --sizes 320x240 --frames 50
  trailnav bench segment --models efficientnet_lite0_fpn efficientnet_lite1_fpn \
      efficientnet_lite2_fpn --baseline efficientnet_lite0_fpn --backends onnx_fp32 onnx_int8 \
      --sizes 320x240 --threads 2 --images tests/data/real_photos/images
  trailnav bench pipeline --json pipeline.json             # bundled int8 model, 640x480 + 320x240
  trailnav bench pipeline --model model_fp32.onnx --sizes 640x480
  trailnav bench ros --json ros.json                       # starts its own roscore and node
  trailnav bench ros2 --json ros2.json                     # in an environment with rclpy
  trailnav bench ros --rates 15 --ros2-python .venv-ros2/bin/python --json ros.json  # both
"""


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w <= 0 or h <= 0 or w % 8 or h % 8:
        raise argparse.ArgumentTypeError(f"{text}: expected positive multiples of 8")
    return w, h


def add_parser(sub: Any) -> None:
    """Register ``bench``."""
    p = sub.add_parser(
        "bench",
        help="benchmarks (renderer, planner, segmenters); ratios against a same-process baseline",
        description="Measure a component; print a table and, with --json, write "
        '{"results": [{"name", "value", "unit"}], "machine": ...}.',
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "target",
        choices=("sim", "planner", "segment", "pipeline", "ros", "ros2"),
        help="sim: renderer; planner: geometry + filter + controller; segment: segmenters; "
        "pipeline: whole pipeline vs segmenter alone; ros: image published -> Twist received "
        "through a real roscore and the trailnav node; ros2: the same over DDS with the ROS 2 "
        "node (needs rclpy)",
    )
    p.add_argument("--frames", type=int, default=0, help="frames per measurement (0: default)")
    p.add_argument(
        "--models", nargs="+", help="segment: registry names (default: all; erfnet always)"
    )
    p.add_argument(
        "--backends",
        nargs="+",
        choices=("onnx_fp32", "onnx_int8", "torch"),
        help="segment: backends to time (default: all; the baseline's onnx_fp32 always)",
    )
    p.add_argument(
        "--baseline",
        default="erfnet",
        help="segment: the model every ratio refers to (its onnx_fp32; default erfnet)",
    )
    p.add_argument(
        "--images",
        type=Path,
        help="segment: a folder of images, spread over for the timed frame and the int8 "
        "calibration (default: rendered trails)",
    )
    p.add_argument(
        "--sizes",
        type=_size,
        nargs="+",
        help="segment / pipeline: WxH sizes (default 320x240 640x480; ros: 640x480)",
    )
    p.add_argument(
        "--threads",
        type=int,
        help="segment / pipeline: intra-op threads (default: all cores); ros / ros2: the "
        "node's and the baseline's (default: ONNX Runtime's)",
    )
    FieldFlags(
        SegmenterConfig, FieldFlag("--model", "model", note="pipeline / ros / ros2: ")
    ).add_to(p)
    p.add_argument(
        "--rates", type=float, nargs="+", help="ros / ros2: camera rates, Hz (default 15 30)"
    )
    p.add_argument(
        "--seconds", type=float, help="ros / ros2: seconds measured per rate (default 20)"
    )
    p.add_argument(
        "--ros2-python",
        type=Path,
        help="ros: then run bench ros2 with this Python (one that has rclpy and trailnav, e.g. "
        ".venv-ros2/bin/python) and report both",
    )
    p.add_argument("--json", type=Path, help="write the results as JSON here")
    p.set_defaults(func=cmd_bench)


def machine() -> dict[str, Any]:
    """A description of the machine the numbers come from."""
    return {
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


_ROS_MISSING = {
    "ros": "rospy ({err}); on Debian/Ubuntu: apt-get install ros-core python3-rospy "
    "python3-sensor-msgs python3-geometry-msgs",
    "ros2": "rclpy ({err}): pip install 'trailnav[ros2]', or source /opt/ros/jazzy/setup.bash",
}


def _bench_ros(
    target: str, args: argparse.Namespace, model: str, size: tuple[int, int]
) -> list[dict[str, Any]]:
    """``bench ros`` or ``bench ros2`` in this interpreter; a missing ROS says how to get it."""
    from trailnav.errors import ConfigError

    try:
        if target == "ros":
            from trailnav.bench.ros1 import bench_ros as bench
            from trailnav.bench.ros1 import require_ros
        else:
            from trailnav.bench.ros2 import bench_ros2 as bench
            from trailnav.bench.ros2 import require_ros
        require_ros()
    except ImportError as err:
        raise ConfigError(f"bench {target} needs " + _ROS_MISSING[target].format(err=err)) from err
    from trailnav.bench.latency import LatencyRun

    rates = tuple(args.rates or (15.0, 30.0))
    return bench(LatencyRun(model, rates, args.seconds or 20.0, size, args.threads or 0))


def _bench_ros2_with(
    python: Path, args: argparse.Namespace, model: str, size: tuple[int, int]
) -> list[dict[str, Any]]:
    """``bench ros2`` run by another Python (ROS 1 and ROS 2 cannot share an interpreter)."""
    import subprocess
    import tempfile

    from trailnav.errors import ConfigError

    if not python.is_file():
        raise ConfigError(f"--ros2-python {python}: no such file")
    with tempfile.TemporaryDirectory(prefix="trailnav_bench_ros2_") as tmp:
        out = Path(tmp) / "ros2.json"
        cmd = [
            str(python), "-m", "trailnav", "bench", "ros2", "--model", model,
            "--sizes", f"{size[0]}x{size[1]}", "--json", str(out),
        ]  # fmt: skip
        if args.rates:
            cmd += ["--rates", *(f"{r:g}" for r in args.rates)]
        if args.seconds:
            cmd += ["--seconds", f"{args.seconds:g}"]
        if args.threads:
            cmd += ["--threads", str(args.threads)]
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
        # This interpreter's path (Debian's ROS 1 packages) would shadow ROS 2's messages; a
        # source checkout of trailnav goes along, so both halves measure the same code.
        env.pop("PYTHONPATH", None)
        src = Path(__file__).resolve().parents[2]
        if src.name == "src":
            env["PYTHONPATH"] = str(src)
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if proc.returncode != 0 or not out.is_file():
            raise ConfigError(
                f"bench ros2 with {python} failed (exit {proc.returncode}): {proc.stderr[-2000:]}"
            )
        rows: list[dict[str, Any]] = json.loads(out.read_text())["results"]
        return rows


def cmd_bench(args: argparse.Namespace) -> int:
    """Run one benchmark and report it."""
    extra: dict[str, Any] = {}
    if args.target in ("pipeline", "ros", "ros2"):
        from trailnav.segmentation.backends import bundled_model_path

        extra["model"] = str(args.model or bundled_model_path("int8"))
    if args.target == "pipeline":
        from trailnav.bench.planner import bench_pipeline

        results = bench_pipeline(
            model=extra["model"],
            sizes=tuple(args.sizes or ((640, 480), (320, 240))),
            frames=args.frames or 40,
            threads=args.threads,
        )
    elif args.target in ("ros", "ros2"):
        size = (args.sizes or [(640, 480)])[0]
        results = _bench_ros(args.target, args, extra["model"], size)
        if args.target == "ros" and args.ros2_python:
            results += _bench_ros2_with(args.ros2_python, args, extra["model"], size)
    elif args.target == "sim":
        from trailnav.bench.sim import bench_sim

        results = bench_sim(frames=args.frames) if args.frames else bench_sim()
    elif args.target == "segment":
        from trailnav.bench.segment import BACKENDS, DEFAULT_MODELS, DEFAULT_SIZES, bench_segment
        from trailnav.data.io import read_spread

        calibration_frames = 8
        results = bench_segment(
            models=args.models or DEFAULT_MODELS,
            sizes=args.sizes or DEFAULT_SIZES,
            frames=args.frames or 20,
            threads=args.threads,
            calibration_frames=calibration_frames,
            backends=args.backends or BACKENDS,
            baseline=args.baseline,
            images=read_spread(args.images, calibration_frames + 1) if args.images else None,
        )
    else:
        from trailnav.bench.planner import bench_planner

        results = bench_planner(n=args.frames) if args.frames else bench_planner()
    width = max(len(r["name"]) for r in results)
    for r in results:
        print(f"{r['name']:<{width}}  {r['value']:>12.4g} {r['unit']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        doc = {"results": results, "machine": machine(), **extra}
        args.json.write_text(json.dumps(doc, indent=2))
    return 0
