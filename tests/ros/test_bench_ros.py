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
    assert res["baseline_pipeline_ms"] > 0.0
