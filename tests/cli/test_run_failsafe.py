"""``trailnav run`` under hostile inputs: frame rates, mixed frame sizes, --out folders that
hold the source, bags whose stamps do not advance or that hold no image, signals, failed writes,
every frame a fault."""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import cv2
import pytest

from trailnav.cli.main import main


@pytest.fixture
def frame_folder(tmp_path, garden_frames):
    d = tmp_path / "frames"
    d.mkdir()
    for i, img in enumerate(garden_frames[:4]):
        cv2.imwrite(str(d / f"{i:04d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return d


def video_frames(path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


@pytest.mark.parametrize("fps", ["inf", "nan", "1e6", "0", "-4"])
def test_unusable_frame_rates_are_refused_before_anything_runs(
    tmp_path, frame_folder, tiny_onnx_model, capsys, fps
):
    out = tmp_path / "out"
    args = ["run", "--source", str(frame_folder), "--model", str(tiny_onnx_model)]
    assert main([*args, "--out", str(out), "--fps", fps, "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "--fps" in err and "at most 1000 frames/s" in err
    assert not out.exists()


def test_mixed_frame_sizes_are_resized_into_the_video_not_dropped(
    tmp_path, garden_frames, tiny_onnx_model, caplog
):
    d = tmp_path / "mixed"
    d.mkdir()
    big = cv2.resize(garden_frames[0], (960, 720))  # one huge photo first
    imgs = [big, *garden_frames[1:4], cv2.resize(garden_frames[4], (400, 300))]
    for i, img in enumerate(imgs):
        cv2.imwrite(str(d / f"{i:04d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    out = tmp_path / "out"
    args = ["run", "--source", str(d), "--model", str(tiny_onnx_model), "--out", str(out)]
    with caplog.at_level(logging.WARNING):
        assert main([*args, "--quiet"]) == 0
    assert video_frames(out / "overlay.mp4") == len(imgs)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["video_frames"] == len(imgs) and summary["video_frames_resized"] == 4
    assert "resizing such frames to fit" in caplog.text and "960x720" in caplog.text


def test_an_out_that_cannot_be_created_is_a_clear_error(
    tmp_path, frame_folder, tiny_onnx_model, capsys
):
    args = ["run", "--source", str(frame_folder), "--model", str(tiny_onnx_model), "--quiet"]
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    assert main([*args, "--out", str(a_file)]) == 1
    assert "exists and is not a folder" in capsys.readouterr().err
    assert main([*args, "--out", str(a_file / "sub")]) == 1
    err = capsys.readouterr().err
    assert "cannot create the output folder" in err and "a_file/sub" in err
    assert "Traceback" not in err


def test_a_reused_out_loses_the_previous_runs_video_and_bag(
    tmp_path, frame_folder, tiny_onnx_model, caplog
):
    out = tmp_path / "out"
    args = ["run", "--source", str(frame_folder), "--model", str(tiny_onnx_model), "--quiet"]
    assert main([*args, "--out", str(out), "--bag"]) == 0
    assert (out / "overlay.mp4").is_file() and (out / "out.bag").is_file()
    with caplog.at_level(logging.WARNING):
        assert main([*args, "--out", str(out), "--no-video"]) == 0
    assert not (out / "overlay.mp4").exists() and not (out / "out.bag").exists()
    assert "removed overlay.mp4, out.bag" in caplog.text and "previous run" in caplog.text
    assert len(list(csv.DictReader((out / "commands.csv").open()))) == 4


def test_a_bag_whose_frames_share_one_stamp_drops_the_repeats(
    tmp_path, garden_frames, tiny_onnx_model
):
    from helpers.bagtools import image_msg, write_ros1_bag

    bag = write_ros1_bag(
        tmp_path / "same.bag",
        "/camera/color/image_raw",
        [image_msg(img, 5.0, seq=i) for i, img in enumerate(garden_frames)],
        "sensor_msgs/msg/Image",
    )
    out = tmp_path / "out"
    args = ["run", "--source", str(bag), "--model", str(tiny_onnx_model), "--out", str(out)]
    assert main([*args, "--quiet", "--no-video"]) == 0
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert len(rows) == 8
    for r in rows[1:]:
        assert r["status"] == "fault" and "repeats the previous frame's" in r["reason"]
        assert float(r["vx_m_s"]) == float(r["vy_m_s"]) == float(r["yaw_rate_rad_s"]) == 0.0


def strict_json(path):
    """The file's JSON, refusing NaN and infinities as strict parsers do."""

    def refuse(name):
        raise ValueError(f"{path}: {name} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def run_cli(args, limit_file_bytes=None, **popen):
    """``trailnav ARGS`` in a child process (with RLIMIT_FSIZE where given)."""
    import os
    import subprocess
    import sys

    import trailnav

    env = dict(os.environ)
    src = str(Path(trailnav.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH")) if p)
    code = "import sys; from trailnav.cli.main import main; sys.exit(main(sys.argv[1:]))"
    if limit_file_bytes is not None:
        # Every write past the limit fails in the kernel (EFBIG), as on a full disk: OpenCV's
        # writer, the CSV and rosbags see a real failed write.
        code = (
            "import resource; resource.setrlimit(resource.RLIMIT_FSIZE, "
            f"({limit_file_bytes}, {limit_file_bytes})); " + code
        )
    return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], env=env, **popen)


@pytest.mark.parametrize(
    ("source", "extra"),
    [("out.bag", []), ("out.bag", ["--bag"]), ("overlay.mp4", []), ("overlay.mp4", ["--bag"]),
     (".", [])],
)  # fmt: skip
def test_an_out_that_holds_the_source_is_refused_before_anything_is_touched(
    tmp_path, frame_folder, tiny_onnx_model, capsys, source, extra
):
    d = tmp_path / "d"
    model = ["--model", str(tiny_onnx_model), "--quiet"]
    assert main(["run", "--source", str(frame_folder), "--out", str(d), "--bag", *model]) == 0
    if source == ".":  # an image folder as its own --out
        for f in frame_folder.iterdir():
            (d / f.name).write_bytes(f.read_bytes())
        src = d
    else:
        src = d / source
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    assert main(["run", "--source", str(src), "--out", str(d), *extra, *model]) == 1
    err = capsys.readouterr().err
    assert f"--out {d}" in err and str(src) in err and "Traceback" not in err
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before  # nothing written or removed
    # The same through a path that names the folder another way, and from Python.
    from trailnav.io import open_source
    from trailnav.io.images import SinkError
    from trailnav.runner import replay

    assert main(["run", "--source", str(src), "--out", str(d / ".." / "d"), *model]) == 1
    with pytest.raises(SinkError, match="source"):
        replay(open_source(src), None, d)  # type: ignore[arg-type]
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before


def long_video(path, frames, n=2000):
    """An mp4 of ``n`` frames (the garden frames over and over), 160x120."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 15.0, (160, 120))
    small = [cv2.cvtColor(cv2.resize(f, (160, 120)), cv2.COLOR_RGB2BGR) for f in frames]
    for i in range(n):
        writer.write(small[i % len(small)])
    writer.release()
    return path


def wait_for_progress(proc, frames: int) -> str:
    """Read the child's stderr until its progress bar shows ``frames`` frames done."""
    import os
    import re
    import select

    text = ""
    while True:
        ready, _, _ = select.select([proc.stderr], [], [], 120)
        chunk = os.read(proc.stderr.fileno(), 65536).decode(errors="replace") if ready else ""
        if not chunk:
            raise AssertionError(f"the run ended or stalled before {frames} frames:\n{text}")
        # only the new text (and a counter split across reads): the child logs every frame,
        # and searching all of it each time would fall behind a fast run
        recent = text[-16:] + chunk
        text += chunk
        done = [int(m) for m in re.findall(r"(\d+)/2000", recent)]
        if done and max(done) >= frames:
            return text


@pytest.mark.parametrize(("sig", "rc"), [("SIGTERM", 143), ("SIGINT", 130)])
def test_a_signal_stops_the_run_with_a_zero_row_and_finished_outputs(
    tmp_path, garden_frames, tiny_onnx_model, sig, rc
):
    import signal
    import subprocess

    from rosbags.highlevel import AnyReader

    clip = long_video(tmp_path / "long.mp4", garden_frames)
    out = tmp_path / "out"
    args = ["run", "--source", clip, "--model", tiny_onnx_model, "--out", out, "--bag"]
    # The child starts with the signal at its default disposition, as from a terminal or a
    # process manager: a shell's background job inherits SIGINT ignored, and the runner
    # leaves an ignored signal ignored (``runner._Signals``).
    proc = run_cli(
        args,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(getattr(signal, sig), signal.SIG_DFL),
    )
    try:
        wait_for_progress(proc, 5)
        proc.send_signal(getattr(signal, sig))
        err = proc.communicate(timeout=120)[1].decode(errors="replace")
    finally:
        proc.kill()
    assert proc.returncode == rc, err
    assert f"interrupted ({sig})" in err and "Traceback" not in err
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert 5 <= len(rows) < 2000
    last = rows[-1]
    assert last["status"] == "fault" and sig in last["reason"]
    assert float(last["vx_m_s"]) == float(last["vy_m_s"]) == float(last["yaw_rate_rad_s"]) == 0
    assert len(strict_json(out / "commands.json")["commands"]) == len(rows)
    summary = strict_json(out / "summary.json")
    assert summary["frames"] == len(rows) - 1 and sig in summary["error"]
    assert summary["video_frames"] == summary["frames"] == video_frames(out / "overlay.mp4")
    with AnyReader([out / "out.bag"]) as reader:  # indexed: rosbags reads it
        images = [c for c in reader.connections if c.topic == "/camera/color/image_raw"]
        conns = [c for c in reader.connections if c.topic == "/cmd_vel"]
        twists = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
        assert sum(1 for _ in reader.messages(images)) == summary["frames"]
    assert len(twists) == len(rows) and twists[-1].linear.x == twists[-1].angular.z == 0.0
    assert sorted(p.name for p in out.iterdir()) == [
        "commands.csv", "commands.json", "out.bag", "overlay.mp4", "summary.json"
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("extra", "failing"),
    [([], "overlay.mp4"), (["--no-video", "--bag"], "out.bag"),
     (["--no-video", "--bag", "mcap"], "out_mcap")],
)  # fmt: skip
def test_a_write_that_fails_stops_the_run_with_a_zero_row_and_names_the_file(
    tmp_path, frame_folder, tiny_onnx_model, extra, failing
):
    import subprocess

    out = tmp_path / "out"
    args = ["run", "--source", frame_folder, "--model", tiny_onnx_model, "--out", out, *extra]
    # 200 kB: room for the commands and summaries, not for the video or the bag of 4 frames.
    proc = run_cli([*args, "--quiet"], 200_000, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    stdout, stderr = (b.decode() for b in proc.communicate(timeout=120))
    assert proc.returncode == 1, stderr
    assert "trailnav run: error: " in stderr and f"{out / failing}: " in stderr
    assert "Traceback" not in stderr
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert len(rows) <= 5 and rows[-1]["frame"] == "-1"  # at most the 4 frames, then the zero
    assert rows[-1]["status"] == "fault" and failing in rows[-1]["reason"]
    assert float(rows[-1]["vx_m_s"]) == float(rows[-1]["yaw_rate_rad_s"]) == 0.0
    assert len(strict_json(out / "commands.json")["commands"]) == len(rows)
    summary = strict_json(out / "summary.json")
    assert failing in summary["error"] and failing in summary["not_written"]
    assert json.loads(stdout)["error"] == summary["error"]
    # No half-written file under the final name, no staging folder left behind.
    assert sorted(p.name for p in out.iterdir()) == [
        "commands.csv", "commands.json", "summary.json"
    ]  # fmt: skip


def test_a_bag_without_images_is_refused_with_the_reason(tmp_path, tiny_onnx_model, capsys):
    from helpers.bagtools import write_ros1_bag

    topic, msgtype = "/camera/color/image_raw", "sensor_msgs/msg/Image"
    bag = write_ros1_bag(tmp_path / "empty.bag", topic, [], msgtype)
    out = tmp_path / "out"
    args = ["run", "--source", str(bag), "--model", str(tiny_onnx_model), "--out", str(out)]
    assert main([*args, "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "empty.bag" in err and "no image" in err and "Traceback" not in err
    assert not out.exists()


def test_a_run_whose_every_frame_faulted_exits_1_with_the_first_reason(
    tmp_path, frame_folder, capsys
):
    import numpy as np

    from helpers.onnxtools import conv_model

    nan_model = conv_model(tmp_path / "nan.onnx", np.full((3, 3), np.nan))
    out = tmp_path / "out"
    args = ["run", "--source", str(frame_folder), "--model", str(nan_model), "--out", str(out)]
    assert main([*args, "--quiet", "--bag"]) == 1
    captured = capsys.readouterr()
    assert "every one of 4 frames faulted: first reason: " in captured.err
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert len(rows) == 4 and {r["status"] for r in rows} == {"fault"}
    assert all(float(r["vx_m_s"]) == 0.0 for r in rows)
    summary = strict_json(out / "summary.json")
    assert summary["error"].startswith("every one of 4 frames faulted")
    assert summary["statuses"] == {"fault": 4}
    assert json.loads(captured.out) == summary


def test_a_source_without_frames_ends_with_a_zero_command_and_exit_1(tmp_path, tiny_onnx_model):
    from trailnav.navigation import NavigationPipeline
    from trailnav.runner import replay
    from trailnav.segmentation import load_segmenter

    class Empty:
        name = "empty-stream"

        def __iter__(self):
            return iter(())

        def __len__(self):
            return 0

    out = tmp_path / "out"
    pipeline = NavigationPipeline(load_segmenter(str(tiny_onnx_model)))
    result = replay(Empty(), pipeline, out)
    assert result.rc == 1 and result.summary["error"] == "no frames read from empty-stream"
    rows = list(csv.DictReader((out / "commands.csv").open()))
    assert len(rows) == 1 and rows[0]["status"] == "fault" and float(rows[0]["vx_m_s"]) == 0.0
    assert strict_json(out / "summary.json")["not_written"] == {"overlay.mp4": "no frame to write"}
