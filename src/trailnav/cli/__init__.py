"""The ``trailnav`` command line."""

__all__ = ["main"]

from trailnav.cli.main import main
