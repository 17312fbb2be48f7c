"""Replay regression: the bundled model on stored camera frames gives the stored commands.

``tests/data/replay/frames`` holds 16 JPEG frames of a simulated garden trail (a robot weaving
across it, so the commands vary); ``reference_commands.json`` the commands ``trailnav run``
produced for them with the bundled int8 model when it was last changed on purpose. A change
to the model, the geometry, a filter or the controller that moves these commands fails here.
When the change is intended, regenerate the reference and say why in the commit:

    python tests/cli/test_replay_regression.py
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import pytest

from trailnav.cli.main import main

DATA = Path(__file__).resolve().parent.parent / "data" / "replay"
REFERENCE = DATA / "reference_commands.json"
FPS = "4"


def replay(out: Path) -> list[dict]:
    args = ["run", "--source", str(DATA / "frames"), "--fps", FPS, "--out", str(out)]
    rc = main([*args, "--no-video", "--quiet"])
    assert rc == 0
    return json.loads((out / "commands.json").read_text())["commands"]


def test_replay_matches_the_stored_reference(tmp_path: Path) -> None:
    got = replay(tmp_path)
    ref = json.loads(REFERENCE.read_text())["commands"]
    assert len(got) == len(ref) == 16
    assert len({round(r["yaw_rate_rad_s"], 2) for r in ref}) > 4  # the reference is not trivial
    for g, r in zip(got, ref, strict=True):
        assert g["frame"] == r["frame"] and g["status"] == r["status"], (g, r)
        # Tolerances: a few pixels of argmax may differ between CPUs' float kernels and between
        # OpenCV builds' JPEG decoders and resize kernels. The forward speed scales with the
        # segmentation confidence on degraded frames, which such differences move by a few per
        # cent (OpenCV 5.1.0 against the reference's build: 0.022 m/s on frame 3, nothing else
        # above 0.005), hence its wider tolerance.
        assert g["vx_m_s"] == pytest.approx(r["vx_m_s"], abs=0.04), (g, r)
        assert g["vy_m_s"] == pytest.approx(r["vy_m_s"], abs=0.02), (g, r)
        assert g["yaw_rate_rad_s"] == pytest.approx(r["yaw_rate_rad_s"], abs=0.03), (g, r)


if __name__ == "__main__":  # regenerate the reference
    with tempfile.TemporaryDirectory() as tmp:
        cmds = replay(Path(tmp))
    REFERENCE.write_text(json.dumps({"commands": cmds}, indent=1) + "\n")
    print(f"wrote {REFERENCE} ({len(cmds)} commands)", file=sys.stderr)
