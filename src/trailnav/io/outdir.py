"""An output folder written through a staging folder, so that a run never leaves a half file.

:func:`prepare_out` creates ``OUT/.trailnav-partial-XXXX/``, where a run writes its outputs
under their final names; :func:`commit_outputs` renames the finished ones into ``OUT`` and
removes a previous run's that this run did not write; :func:`check_out` refuses an output
folder that is, or holds, the source.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from pathlib import Path

from trailnav.io.images import SinkError
from trailnav.io.sources import FrameSource

__all__ = ["BAG_NAMES", "OUTPUTS", "STAGING_PREFIX", "check_out", "commit_outputs", "prepare_out"]

log = logging.getLogger(__name__)

OUTPUTS = (
    "commands.csv", "commands.json", "summary.json", "overlay.mp4", "out.bag", "out_mcap"
)  # fmt: skip
BAG_NAMES = {"ros1": "out.bag", "mcap": "out_mcap"}
STAGING_PREFIX = ".trailnav-partial-"  # OUT/.trailnav-partial-XXXX: outputs being written


def check_out(out: Path, source: FrameSource) -> None:
    """Refuse an output folder that is, or holds, the source's file or folder.

    ``--source d/out.bag --out d`` would replace or remove its own input; ``--source
    d/overlay.mp4 --out d`` would write over the video it reads. Sources without a path
    (``sim:SEED``, ``realsense``) pass.

    Raises:
        SinkError: naming both paths, before anything is written or removed.
    """
    path = getattr(source, "path", None)
    if path is None:
        return
    src, dst = Path(path).resolve(), out.resolve()
    if src == dst:
        raise SinkError(
            f"--out {out} is the source {path}: the run would write into its own input; "
            "choose an --out outside the source"
        )
    if dst in src.parents:
        raise SinkError(
            f"--out {out} holds the source {path}: the run could write over, replace or "
            "remove its own input; choose an --out that does not hold the source"
        )


def prepare_out(out: Path) -> Path:
    """Create the output folder and, in it, the staging folder this run writes into.

    Outputs are written in ``OUT/.trailnav-partial-XXXX/`` under their final names and renamed
    into ``OUT`` at the end, so a run that dies never leaves a half-written file under a final
    name; a staging folder left by a killed run is reported, not removed.

    Raises:
        SinkError: the folder cannot be created (an existing file, a read-only parent).
    """
    if out.exists() and not out.is_dir():
        raise SinkError(f"--out {out}: exists and is not a folder; choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        left = sorted(p.name for p in out.glob(STAGING_PREFIX + "*"))
        staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out))
    except OSError as err:
        raise SinkError(
            f"--out {out}: cannot create the output folder ({err.strerror or err}); "
            "choose a writable --out"
        ) from err
    if left:
        log.warning(
            "--out %s holds %s, left by a run that did not finish (killed?); remove it when "
            "its partial outputs are not needed",
            out,
            ", ".join(left),
        )
    return staging


def commit_outputs(out: Path, staging: Path, names: list[str]) -> dict[str, str]:
    """Rename the finished outputs ``names`` from ``staging`` into ``out``; remove the others.

    A previous run's output that this run did not write (another bag format, ``--no-video``,
    an output that failed) is removed, so ``out`` never mixes two runs. ``summary.json``,
    written last, is left to the caller.

    Returns:
        for each output that could not be put in place, why.
    """
    failed: dict[str, str] = {}
    old = [
        name
        for name in OUTPUTS
        if name != "summary.json" and ((out / name).exists() or (out / name).is_symlink())
    ]
    for name in names:
        src, dst = staging / name, out / name
        try:
            if dst.is_dir() and not dst.is_symlink():
                shutil.rmtree(dst)
            elif src.is_dir() and (dst.exists() or dst.is_symlink()):
                dst.unlink()
            os.replace(src, dst)
        except OSError as err:
            failed[name] = f"{dst}: cannot put it in place ({err.strerror or err})"
    stale = [name for name in old if name not in names]
    for name in stale:
        try:
            if (out / name).is_dir() and not (out / name).is_symlink():
                shutil.rmtree(out / name)
            else:
                (out / name).unlink()
        except OSError as err:
            failed[name] = f"{out / name}: cannot remove this output of a previous run ({err})"
    replaced = [name for name in old if name in names]
    if old:
        log.warning(
            "--out %s holds a previous run's outputs: %s%s",
            out,
            "replacing " + ", ".join(replaced) if replaced else "",
            ("; " if replaced else "")
            + ("removed " + ", ".join(stale) + " (this run does not write them)")
            if stale
            else "",
        )
    return failed
