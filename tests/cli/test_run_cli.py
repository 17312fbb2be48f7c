import csv
import json

import cv2
import numpy as np
import pytest

from trailnav.cli.main import main


@pytest.fixture
def frame_folder(tmp_path, garden_frames):
    d = tmp_path / "frames"
    d.mkdir()
    for i, img in enumerate(garden_frames):
        cv2.imwrite(str(d / f"{i:04d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return d


def test_run_over_an_image_folder_writes_commands_video_and_bag(
    tmp_path, frame_folder, tiny_onnx_model
):
    out = tmp_path / "out"
    rc = main(
        ["run", "--source", str(frame_folder), "--model", str(tiny_onnx_model), "--out", str(out),
         "--bag", "--quiet"]
    )  # fmt: skip
    assert rc == 0
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert len(rows) == 8
    assert [float(r["stamp_s"]) for r in rows] == pytest.approx([0.25 * i for i in range(8)])
    assert json.loads((out / "commands.json").read_text())["commands"][0]["frame"] == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 8 and summary["error"] is None
    assert cv2.VideoCapture(str(out / "overlay.mp4")).read()[0]
    from trailnav.io import BagSource

    assert len(list(BagSource(out / "out.bag"))) == 8


def test_run_writes_a_ros2_mcap_bag_that_reads_back(tmp_path, frame_folder, tiny_onnx_model):
    out = tmp_path / "out"
    args = ["run", "--source", str(frame_folder), "--model", str(tiny_onnx_model)]
    assert main([*args, "--out", str(out), "--no-video", "--bag", "mcap", "--quiet"]) == 0
    mcap = out / "out_mcap" / "out_mcap.mcap"
    assert mcap.read_bytes()[:8] == b"\x89MCAP0\r\n"  # the MCAP magic: Foxglove opens it
    assert not (out / "out.bag").exists()
    from rosbags.highlevel import AnyReader

    from trailnav.io import BagSource

    frames = list(BagSource(out / "out_mcap"))
    assert len(frames) == 8
    np.testing.assert_array_equal(
        frames[0].image, cv2.imread(str(frame_folder / "0000.png"))[:, :, ::-1]
    )
    with AnyReader([out / "out_mcap"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/cmd_vel"]
        assert conns and conns[0].msgtype == "geometry_msgs/msg/Twist"
        twists = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert [t.angular.z for t in twists] == pytest.approx(
        [float(r["yaw_rate_rad_s"]) for r in rows], abs=1e-5
    )
    # A later ROS 1 run in the same folder replaces the MCAP bag rather than leaving it stale.
    assert main([*args, "--out", str(out), "--no-video", "--bag", "--quiet"]) == 0
    assert (out / "out.bag").is_file() and not (out / "out_mcap").exists()


def test_replay_is_deterministic(tmp_path, frame_folder, tiny_onnx_model):
    outs = []
    for k in range(2):
        out = tmp_path / f"o{k}"
        args = ["run", "--source", str(frame_folder), "--model", str(tiny_onnx_model)]
        assert main([*args, "--out", str(out), "--no-video", "--quiet"]) == 0
        outs.append((out / "commands.csv").read_text())
    assert outs[0] == outs[1]


def test_bad_inputs_fail_before_any_command(tmp_path, frame_folder, tiny_onnx_model, capsys):
    out = tmp_path / "out"
    assert main(["run", "--source", str(tmp_path / "nope.mp4"), "--out", str(out)]) == 1
    assert "nope.mp4" in capsys.readouterr().err
    missing = tmp_path / "missing.onnx"
    assert (
        main(["run", "--source", str(frame_folder), "--model", str(missing), "--out", str(out)])
        == 1
    )
    assert "missing.onnx" in capsys.readouterr().err
    truncated = tmp_path / "cut.onnx"
    truncated.write_bytes(tiny_onnx_model.read_bytes()[:1000])
    assert (
        main(["run", "--source", str(frame_folder), "--model", str(truncated), "--out", str(out)])
        == 1
    )
    assert "cut.onnx" in capsys.readouterr().err
    # A model of the wrong kind: an ONNX file that is not a trailnav segmenter.
    import onnx
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("Relu", ["x"], ["y"])],
        "not_a_segmenter",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 4])],
    )
    other = tmp_path / "relu.onnx"
    onnx.save(helper.make_model(graph), str(other))
    args = ["run", "--source", str(frame_folder), "--out", str(out)]
    assert main([*args, "--model", str(other)]) == 1
    assert "relu.onnx" in capsys.readouterr().err
    # An execution provider that is not installed.
    assert main([*args, "--model", str(tiny_onnx_model), "--providers", "NoSuchProvider"]) == 1
    assert "NoSuchProvider" in capsys.readouterr().err
    import onnxruntime as ort

    from trailnav.segmentation.backends import load_segmenter, parse_providers

    assert parse_providers("cpu") is None and parse_providers("auto") == "auto"
    assert parse_providers("A, B") == ["A", "B"]
    # auto takes what is installed, best first (on a CPU-only machine: the CPU alone).
    wanted = ["TensorrtExecutionProvider", "CUDAExecutionProvider", "CPUExecutionProvider"]
    installed = [p for p in wanted if p in ort.get_available_providers()]
    seg = load_segmenter(str(tiny_onnx_model), "auto")
    assert seg.providers[-1] == "CPUExecutionProvider"
    assert set(seg.providers) <= set(installed)
    assert not (out / "commands.csv").exists()  # nothing was sent


def test_a_simulated_source_without_the_simulator_says_what_to_install(
    tmp_path, monkeypatch, capsys
):
    import sys

    monkeypatch.setitem(sys.modules, "trailnav.sim.source", None)  # importing it fails
    out = tmp_path / "out"
    assert main(["run", "--source", "sim:3", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "sim:3: the simulator needs the 'sim' extra (pip install 'trailnav[sim]')" in err
    assert not out.exists()


def test_source_dying_midway_ends_with_zero_velocity(tmp_path, frame_folder, tiny_onnx_model):
    (frame_folder / "0005.png").write_bytes(b"not a png any more")
    out = tmp_path / "out"
    args = ["run", "--source", str(frame_folder), "--model", str(tiny_onnx_model)]
    rc = main([*args, "--out", str(out), "--quiet", "--no-video"])
    assert rc == 1
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert len(rows) == 6  # five frames, then the zero command
    last = rows[-1]
    assert (float(last["vx_m_s"]), float(last["vy_m_s"]), float(last["yaw_rate_rad_s"])) == (
        0,
        0,
        0,
    )
    assert last["status"] == "fault" and "0005.png" in last["reason"]


def test_a_truncated_video_ends_with_zero_velocity_in_the_csv_and_the_bag(
    tmp_path, tiny_onnx_model
):
    import cv2
    from rosbags.highlevel import AnyReader

    clip = tmp_path / "cut.avi"
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 4.0, (64, 48))
    rng = np.random.default_rng(1)
    for _ in range(20):
        writer.write(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    writer.release()
    clip.write_bytes(clip.read_bytes()[: clip.stat().st_size // 2])
    out = tmp_path / "out"
    args = ["run", "--source", str(clip), "--model", str(tiny_onnx_model), "--out", str(out)]
    assert main([*args, "--quiet", "--bag"]) == 1
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert 1 < len(rows) < 21 and rows[-1]["status"] == "fault"
    assert "cut.avi" in rows[-1]["reason"] and float(rows[-1]["vx_m_s"]) == 0.0
    with AnyReader([out / "out.bag"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/cmd_vel"]
        twists = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    assert len(twists) == len(rows)  # every command, the final zero one included
    assert twists[-1].linear.x == 0.0 and twists[-1].angular.z == 0.0
    assert (out / "summary.json").is_file()
