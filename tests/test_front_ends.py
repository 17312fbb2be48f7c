"""One driver under every front end: the simulator, ``trailnav run`` and both ROS nodes.

The closed loop measures what the robot runs only if the same loop runs in both: each front
end steps :class:`~trailnav.navigation.driver.Driver`, the simulator keeps no watchdog or
latency queue of its own, and a frame sequence recorded in the simulator gives exactly the same
commands when it is replayed through the runner.
"""

from __future__ import annotations

import ast
import threading
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pytest
from tests.helpers.onnxtools import conv_model
from tests.helpers.scenes import scene

from trailnav.camera import Camera
from trailnav.config import NavigationConfig
from trailnav.navigation.driver import Driver
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.types import BodyMotion, Frame, VelocityCommand

SRC = Path(__file__).resolve().parents[1] / "src" / "trailnav"
NAV = replace(NavigationConfig(), controller=replace(NavigationConfig().controller, speed_m_s=0.8))


class Recording(Driver):
    """The driver, recording what it stepped: each frame, its motion and its command."""

    made: ClassVar[list[Recording]] = []

    def __init__(self, *args, **kw) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kw)
        self.steps: list[tuple[Frame, BodyMotion | None, VelocityCommand]] = []
        self.stepped = threading.Event()  # set once a step is recorded (its command may be out)
        Recording.made.append(self)

    def step(self, frame, motion=None):  # type: ignore[no-untyped-def]
        out = super().step(frame, motion)
        self.steps.append((frame, motion, out.command))
        self.stepped.set()
        return out


@pytest.fixture
def recording(monkeypatch):  # type: ignore[no-untyped-def]
    """Every front end's driver, recorded."""
    from trailnav import runner
    from trailnav.ros import core
    from trailnav.sim import world

    Recording.made = []
    for module in (world, runner, core):
        monkeypatch.setattr(module, "Driver", Recording)
    return Recording.made


class Recorded:
    """Frames (and the body's motion with each) recorded in the simulator, as a run source."""

    name = "recorded"
    fps = 4.0

    def __init__(self, steps: list[tuple[Frame, BodyMotion | None, VelocityCommand]]) -> None:
        self.steps = steps
        self._motion: BodyMotion | None = None

    def __len__(self) -> int:
        return len(self.steps)

    def __iter__(self):  # type: ignore[no-untyped-def]
        for frame, motion, _ in self.steps:
            self._motion = motion
            yield frame

    def motion(self) -> BodyMotion | None:
        return self._motion


def sim_camera(loop) -> Camera:  # type: ignore[no-untyped-def]
    return Camera.from_config(NAV.camera).scaled_to(loop.render_width_px, loop.render_height_px)


@pytest.mark.parametrize("perception", ["oracle", "model"])
def test_a_recorded_sim_run_replays_to_the_same_commands_through_the_runner(
    tmp_path, recording, perception
) -> None:
    from trailnav.runner import replay
    from trailnav.segmentation.backends import load_segmenter
    from trailnav.sim.perception import OracleSegmenter
    from trailnav.sim.world import ClosedLoopConfig, run_closed_loop

    loop = ClosedLoopConfig(run_length_m=4.0, latency_s=0.0)
    model = load_segmenter("") if perception == "model" else None
    res = run_closed_loop(3, loop, NAV, segmenter=model)
    (sim,) = recording
    assert res.success and len(sim.steps) == res.frames > 10
    assert len({round(c.yaw_rate, 3) for _, _, c in sim.steps}) > 5  # the commands vary
    assert all(m is not None for _, m, _ in sim.steps)  # the filter moved with odometry

    # The runner, with the pipeline the simulator built (its camera, its segmenter).
    segmenter = OracleSegmenter() if model is None else model
    pipeline = NavigationPipeline(
        segmenter, NAV, camera=sim_camera(loop), image_checks=model is not None
    )
    result = replay(Recorded(sim.steps), pipeline, tmp_path / "out", video=False)
    assert result.rc == 0, result.summary
    ran = recording[1]
    assert type(ran) is type(sim) and ran is not sim
    assert [c for _, _, c in ran.steps] == [c for _, _, c in sim.steps]  # exactly
    assert [f.stamp_s for f, _, _ in ran.steps] == [f.stamp_s for f, _, _ in sim.steps]


def test_the_simulator_keeps_no_watchdog_or_latency_queue_of_its_own() -> None:
    text = (SRC / "sim" / "world.py").read_text()
    assert "Watchdog(" not in text and "pending" not in text
    assert "Driver(" in text


def test_both_ros_nodes_build_their_core_on_the_driver() -> None:
    """node.py and node2.py import ROS: read them, each builds its core with node_core."""
    for name, cls in (("node.py", "TrailnavNode"), ("node2.py", "TrailnavNode2")):
        tree = ast.parse((SRC / "ros" / name).read_text())
        (node,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls]
        calls = {
            c.func.id
            for c in ast.walk(node)
            if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)
        }
        assert "node_core" in calls, name


class Transport:
    def __init__(self) -> None:
        self.published: list[VelocityCommand] = []
        self.new = threading.Event()

    def now(self) -> float:
        return time.time()

    def ok(self) -> bool:
        return True

    def log(self, level: str, message: str) -> None:
        pass

    def publish(self, cmd, status, detail) -> None:  # type: ignore[no-untyped-def]
        self.published.append(cmd)
        self.new.set()


def test_the_ros_core_steps_the_driver_and_publishes_its_command(tmp_path, recording) -> None:
    from trailnav.ros.config import NodeConfig
    from trailnav.ros.core import node_core
    from trailnav.segmentation.backends import load_segmenter

    model = conv_model(tmp_path / "colours.onnx", 10 * np.eye(3), input_size=(60, 80))
    rec = Transport()
    cfg = NodeConfig(no_frame_timeout_s=5.0, max_frame_age_s=5.0, camera_info_topic="none")
    core = node_core(NavigationPipeline(load_segmenter(str(model), "cpu")), rec, cfg)
    try:
        assert recording == [core.driver]
        img = scene("left", 160, 120)
        msg = SimpleNamespace(encoding="rgb8", height=120, width=160, step=480, data=img.tobytes())
        core.offer(msg, time.time())
        assert rec.new.wait(timeout=10), "nothing published"
        assert core.driver.stepped.wait(timeout=10), "the step was not recorded"
        ((frame, motion, cmd),) = core.driver.steps
        assert rec.published == [cmd] and motion is None  # no odometry topic: the last command
        assert frame.image.shape == (120, 160, 3) and cmd.vx > 0.0
    finally:
        core.stopping = True
