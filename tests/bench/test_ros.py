"""``trailnav bench ros`` end to end: its own roscore, the node, a camera at a fixed rate."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rospy", reason="needs Debian's python3-rospy (make test installs it)")


def test_bench_ros_measures_image_to_twist_latency(tmp_path: Path, tiny_onnx_model: Path) -> None:
    out = tmp_path / "ros.json"
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
    proc = subprocess.run(
        [
            sys.executable, "-m", "trailnav", "bench", "ros", "--model", str(tiny_onnx_model),
            "--rates", "10", "--seconds", "3", "--json", str(out),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads(out.read_text())
    res = {r["name"]: r["value"] for r in doc["results"]}
    assert doc["model"] == str(tiny_onnx_model)
    # Every frame's command comes back later than the frame was stamped, and most frames
    # published at 10 Hz produce a command (the node keeps up with a tiny model).
    assert 0.0 < res["latency_median_ms_10hz"] <= res["latency_p99_ms_10hz"]
    assert res["latency_p99_ms_10hz"] <= res["latency_max_ms_10hz"]
    assert 0.3 < res["commands_per_frame_10hz"] <= 1.0
    assert res["baseline_pipeline_ms"] > 0.0 and res["baseline_pipeline_ms_10hz"] > 0.0
    # the node's own share (frame received -> command published) is part of the latency
    assert 0.0 < res["node_median_ms_10hz"] < res["latency_median_ms_10hz"]


def test_bench_ros_with_ros2_reports_both_from_one_run(tmp_path: Path, tiny_onnx_model: Path):
    """``bench ros --ros2-python``: the ROS 1 rows, then ``bench ros2`` run by the ROS 2
    environment's Python over DDS, in one JSON; each counts what became of its frames."""
    repo = Path(__file__).resolve().parents[2]
    py2 = Path(os.environ.get("TRAILNAV_ROS2_PYTHON", repo / ".venv-ros2" / "bin" / "python"))
    if not py2.is_file():
        pytest.skip(f"no ROS 2 environment at {py2} (make test creates .venv-ros2)")
    out = tmp_path / "ros.json"
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
    proc = subprocess.run(
        [
            sys.executable, "-m", "trailnav", "bench", "ros", "--model", str(tiny_onnx_model),
            "--rates", "10", "--seconds", "3", "--sizes", "320x240", "--ros2-python", str(py2),
            "--threads", "1", "--json", str(out),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = {r["name"]: r["value"] for r in json.loads(out.read_text())["results"]}
    for prefix in ("", "ros2_"):
        assert 0.0 < res[f"{prefix}latency_median_ms_10hz"] <= res[f"{prefix}latency_p99_ms_10hz"]
        assert 0.3 < res[f"{prefix}commands_per_frame_10hz"] <= 1.0
        assert 0.0 < res[f"{prefix}node_median_ms_10hz"] < res[f"{prefix}latency_median_ms_10hz"]
    # answered + dropped as stale + replaced by a newer frame, per frame sent
    assert res["ros2_frames_accounted_10hz"] >= res["ros2_commands_per_frame_10hz"]
    assert res["ros2_frames_accounted_10hz"] <= 1.0 + 1e-9
