"""`trailnav run --branch` on a folder of frames of a Y-fork: the left and the right intent steer
to opposite sides, and without one the robot goes slowly with status `degraded` and "fork".

The frames are the default camera's view of a fork drawn on the ground
(``tests/helpers/forks.py``), in colours the 1x1-convolution test model reads back as that
class map, with a camera's sensor noise; each is written as a PNG, as a user replays a
recorded camera.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from tests.helpers.forks import fork_image
from tests.helpers.onnxtools import conv_model

from trailnav.cli.main import main
from trailnav.config import NavigationConfig


def commands(tmp_path: Path, *flags: str) -> list[dict]:
    frames = tmp_path / "frames"
    if not frames.exists():
        frames.mkdir()
        base = fork_image(320, 240).astype(np.float64)
        rng = np.random.default_rng(0)
        for k in range(12):
            noisy = np.clip(base + rng.normal(0.0, 1.0, base.shape), 0, 255).astype(np.uint8)
            assert cv2.imwrite(str(frames / f"frame_{k:03d}.png"), noisy[:, :, ::-1])
    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(240, 320))
    out = tmp_path / ("out" + "_".join(flags).replace(":", "_"))
    argv = ["run", "--source", str(frames), "--model", str(model), "--fps", "4"]
    assert main([*argv, "--out", str(out), "--no-video", *flags]) == 0
    return json.loads((out / "commands.json").read_text())["commands"]


def test_the_left_and_the_right_intent_steer_to_opposite_sides(tmp_path: Path) -> None:
    left = commands(tmp_path, "--branch", "left")
    right = commands(tmp_path, "--branch", "right")
    for cmds, side in ((left, "left"), (right, "right")):
        assert all(f"took {side} (asked {side})" in c["reason"] for c in cmds[2:]), cmds
    yaw_left = np.mean([c["yaw_rate_rad_s"] for c in left[-6:]])
    yaw_right = np.mean([c["yaw_rate_rad_s"] for c in right[-6:]])
    assert yaw_left > 0.1 and yaw_right < -0.1, (yaw_left, yaw_right)


def test_without_an_intent_the_straightest_branch_slowly(tmp_path: Path) -> None:
    cmds = commands(tmp_path)
    speed = NavigationConfig().controller.speed_m_s
    assert all(c["status"] == "degraded" and "no intent" in c["reason"] for c in cmds[1:])
    assert max(c["vx_m_s"] for c in cmds) <= 0.5 * speed + 1e-9
    assert all("took right" in c["reason"] for c in cmds[1:])  # 20 deg right, 25 left


def test_a_bad_intent_is_refused_naming_the_flag(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    frames = tmp_path / "frames"
    frames.mkdir()
    rc = main(["run", "--source", str(frames), "--branch", "up", "--out", str(tmp_path / "o")])
    assert rc != 0
    err = capsys.readouterr().err
    assert "'up'" in err and "is not a branch" in err and "route:" in err
