"""``trailnav run`` under hostile inputs: frame rates, mixed frame sizes, --out folders, bags
whose stamps do not advance."""

from __future__ import annotations

import csv
import json
import logging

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
