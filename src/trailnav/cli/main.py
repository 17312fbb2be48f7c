"""``trailnav <command>``: every subcommand is a typed function that returns an exit code."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from trailnav import __version__
from trailnav.errors import TrailnavError

__all__ = ["build_parser", "main"]

log = logging.getLogger("trailnav")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    from trailnav.cli import (
        adapt,
        bench,
        demo,
        experiment,
        export,
        generate,
        ros,
        ros2,
        run,
        sim,
        train,
    )
    from trailnav.cli import eval as eval_

    parser = argparse.ArgumentParser(
        prog="trailnav",
        description="Vision-based trail following for small legged robots.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"trailnav {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in (
        demo,
        sim,
        run,
        ros,
        ros2,
        generate,
        train,
        adapt,
        eval_,
        export,
        bench,
        experiment,
    ):
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``trailnav`` console script; returns the exit code."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["ros"]:  # ROS remappings and private parameters (name:=value) are rospy's
        argv = [a for a in argv if ":=" not in a]
    ros_args: list[str] = []
    if argv[:1] == ["ros2"] and "--ros-args" in argv:  # everything from --ros-args is rclpy's
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    args = parser.parse_args(argv)
    if ros_args:
        args.ros_args = ros_args
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except TrailnavError as err:
        print(f"trailnav {args.command}: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"trailnav {args.command}: interrupted", file=sys.stderr)
        return 130
