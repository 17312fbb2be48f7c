"""``pip install 'trailnav[runtime]'`` is all that ``trailnav run`` and the ROS nodes need.

The simulator (and scipy, which only it uses) belongs to the ``sim`` extra: the runtime
commands import it only when a simulated source (``--source sim:SEED``) is asked for.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def test_runtime_commands_import_neither_the_simulator_nor_scipy():
    code = "\n".join(
        [
            "import sys",
            "import trailnav.runner, trailnav.cli.run, trailnav.cli.ros, trailnav.cli.ros2",
            "import trailnav.ros.config, trailnav.cli.eval",
            "from trailnav.cli.main import build_parser",
            "parser = build_parser()",
            "for command in ('run', 'ros', 'ros2', 'eval', 'bench'):",
            "    try:",
            "        parser.parse_args([command, '--help'])",
            "    except SystemExit:",
            "        pass",
            "loaded = [m for m in sys.modules if m.split('.')[0] == 'scipy'",
            "          or m == 'trailnav.sim' or m.startswith('trailnav.sim.')]",
            "print(loaded)",
        ]
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    assert out.splitlines()[-1] == "[]"


def test_a_simulated_source_loads_the_simulator_when_asked_for():
    code = "\n".join(
        [
            "import sys",
            "from trailnav.cli.run import open_run_source",
            "from trailnav.io.sources import registered_schemes",
            "before = registered_schemes(), 'trailnav.sim' in sys.modules",
            "source = open_run_source('sim:3', fps=4.0)",
            "print(before, registered_schemes(), type(source).__module__)",
        ]
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    assert out.splitlines()[-1] == "([], False) ['sim'] trailnav.sim.source"


def data_files(package: Path) -> set[str]:
    """Every file of the package that is not Python source or bytecode, relative to it."""
    return {
        p.relative_to(package).as_posix()
        for p in package.rglob("*")
        if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts
    }


def test_package_data_ships_every_data_file():
    """pyproject's package-data globs name folders that exist and cover every data file the
    runtime, the simulator and training read (models, assets, presets, mappings, profiles)."""
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["trailnav"]
    package = REPO / "src" / "trailnav"
    shipped: set[str] = set()
    for pattern in patterns:
        matched = {p.relative_to(package).as_posix() for p in package.glob(pattern) if p.is_file()}
        assert matched, f"pyproject.toml: package-data {pattern!r} matches no file"
        shipped |= matched
    assert data_files(package) <= shipped, sorted(data_files(package) - shipped)


def write_video(path: Path, frames: int = 6) -> Path:
    """A short 320x240 video of a grey path between grass under a sky."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 4.0, (320, 240))
    for i in range(frames):
        frame = np.full((240, 320, 3), (40, 140, 60), np.uint8)  # grass (BGR)
        path_px = np.array([[100 + i, 239], [220 + i, 239], [165, 90], [155, 90]])
        cv2.fillPoly(frame, [path_px], (90, 120, 150))
        frame[:80] = (235, 200, 150)  # sky
        writer.write(frame)
    writer.release()
    return path


@pytest.mark.slow
def test_a_fresh_runtime_only_venv_runs_trailnav_run_and_ros_help(tmp_path):
    """A new virtual environment, ``pip install '<checkout>[runtime]'`` (not editable), then
    ``trailnav run`` on a video with the bundled model and ``trailnav ros --help``.

    It needs PyPI (or the machine's pip index) and uses pip's cache, so a second run
    downloads nothing.
    """
    # A copy of what the wheel is built from, so that the build leaves nothing in the checkout.
    source = tmp_path / "trailnav_src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, source / name)
    shutil.copytree(
        REPO / "src",
        source / "src",
        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc"),
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    venv = tmp_path / "venv"
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=env)
    python, trailnav = venv / "bin" / "python", venv / "bin" / "trailnav"
    install = subprocess.run(
        [str(python), "-m", "pip", "install", "--quiet", "--progress-bar", "off",
         f"{source}[runtime]"],
        env=env, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert install.returncode == 0, install.stdout[-3000:] + install.stderr[-3000:]
    print(f"fresh venv with trailnav[runtime]: {time.monotonic() - t0:.0f} s")

    probe = subprocess.run(
        [str(python), "-c", "import trailnav, importlib.util as u; print(trailnav.__file__); "
         "print([m for m in ('scipy', 'torch', 'matplotlib', 'skimage') if u.find_spec(m)])"],
        env=env, cwd=tmp_path, check=True, capture_output=True, text=True,
    )  # fmt: skip
    where, extras = probe.stdout.splitlines()
    assert Path(where).is_relative_to(venv), where  # the installed copy, not the checkout
    # every data file of the checkout is installed (models, assets, presets, mappings, ...)
    missing = data_files(REPO / "src" / "trailnav") - data_files(Path(where).parent)
    assert not missing, sorted(missing)
    assert extras == "[]"  # the runtime only: none of the simulator's or training's packages

    video = write_video(tmp_path / "walk.mp4", frames=6)
    out = tmp_path / "out"
    run = subprocess.run(
        [str(trailnav), "run", "--source", str(video), "--out", str(out), "--quiet"],
        env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 6 and summary["error"] is None
    commands = json.loads((out / "commands.json").read_text())["commands"]
    assert [c["frame"] for c in commands[:6]] == list(range(6))  # one command a frame
    assert (out / "overlay.mp4").stat().st_size > 0

    ros = subprocess.run(
        [str(trailnav), "ros", "--help"], env=env, cwd=tmp_path, capture_output=True, text=True
    )
    assert ros.returncode == 0, ros.stderr[-3000:]
    assert ros.stdout.startswith("usage: trailnav ros") and "--image-topic" in ros.stdout
