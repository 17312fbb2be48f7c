import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from trailnav.io import BagSource, VideoSource
from trailnav.io.images import SinkError
from trailnav.io.sinks import BagSink, CommandLog, VideoSink, write_json
from trailnav.types import CommandStatus, VelocityCommand


def cmd(i: int) -> VelocityCommand:
    return VelocityCommand(0.5, 0.01 * i, -0.1 * i, 0.25 * i, CommandStatus.TRACKING)


def test_command_log_csv_and_json(tmp_path):
    with CommandLog(tmp_path / "cmd.csv", tmp_path / "cmd.json") as log:
        for i in range(3):
            log.write(i, cmd(i))
        # the CSV is flushed per row: a crash now keeps what was written
        assert len((tmp_path / "cmd.csv").read_text().splitlines()) == 4
    rows = list(csv.DictReader((tmp_path / "cmd.csv").open()))
    assert [float(r["yaw_rate_rad_s"]) for r in rows] == pytest.approx([0.0, -0.1, -0.2])
    data = json.loads((tmp_path / "cmd.json").read_text())
    assert data["commands"][2]["vy_m_s"] == pytest.approx(0.02)
    assert data["commands"][0]["status"] == "tracking"


def test_command_log_unwritable(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(SinkError, match="cannot write"):
        CommandLog(tmp_path / "f" / "cmd.csv")


def test_bag_sink_images_and_twists_read_back(tmp_path):
    path = tmp_path / "out.bag"
    sink = BagSink(path)
    imgs = [np.full((12, 16, 3), i * 40, np.uint8) for i in range(3)]
    for i, img in enumerate(imgs):
        sink.write(img, 1.0 + 0.25 * i, cmd(i))
    sink.close()
    frames = list(BagSource(path))
    assert len(frames) == 3 and frames[2].stamp_s == pytest.approx(1.5)
    np.testing.assert_array_equal(frames[1].image, imgs[1])
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == "/cmd_vel"]
        assert conns[0].msgtype == "geometry_msgs/msg/Twist"
        twists = [
            reader.deserialize(r, c.msgtype) for c, _, r in reader.messages(connections=conns)
        ]
    assert [t.angular.z for t in twists] == pytest.approx([0.0, -0.1, -0.2])
    assert twists[1].linear.x == pytest.approx(0.5)


def test_video_sink_roundtrip(tmp_path):
    sink = VideoSink(tmp_path / "v.mp4", fps=4.0)
    for i in range(4):
        sink.write(np.full((48, 64, 3), 60 * i, np.uint8))
    sink.close()
    assert sink.frames == 4
    assert len(list(VideoSource(tmp_path / "v.mp4"))) == 4


def test_command_log_on_a_full_disk_names_the_file(tmp_path):
    # /dev/full fails every write with ENOSPC, as a full disk does.
    with pytest.raises(SinkError, match=r"/dev/full: cannot write the command log \(No space"):
        CommandLog(Path("/dev/full"))
    log = CommandLog(tmp_path / "cmd.csv", Path("/dev/full"))
    log.write(0, cmd(0))
    with pytest.raises(SinkError, match=r"/dev/full: cannot write \(No space left on device\)"):
        log.close()


def test_json_outputs_are_strict_json_with_null_for_non_finite_numbers(tmp_path):
    with CommandLog(tmp_path / "cmd.csv", tmp_path / "cmd.json") as log:
        log.write(0, VelocityCommand(float("nan"), 0.0, float("inf"), 0.0, CommandStatus.FAULT))
    text = (tmp_path / "cmd.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    row = json.loads(text)["commands"][0]
    assert row["vx_m_s"] is None and row["yaw_rate_rad_s"] is None and row["vy_m_s"] == 0.0
    write_json(tmp_path / "s.json", {"iou": np.float32("nan"), "m": [1.0, -np.inf]})
    assert json.loads((tmp_path / "s.json").read_text()) == {"iou": None, "m": [1.0, None]}
    with pytest.raises(SinkError, match="/dev/full"):
        write_json(Path("/dev/full"), {"a": 1})


def test_video_sink_that_cannot_write_is_an_error_and_discards_its_file(tmp_path):
    full = tmp_path / "full.mp4"
    full.symlink_to("/dev/full")
    sink = VideoSink(full, fps=4.0)
    with pytest.raises(SinkError, match="full.mp4: OpenCV cannot open an mp4 writer"):
        sink.write(np.zeros((48, 64, 3), np.uint8))
    assert sink.failed
    # A video whose file is cut short is not taken for a finished one at close.
    path = tmp_path / "v.mp4"
    sink = VideoSink(path, fps=4.0)
    for i in range(3):
        sink.write(np.full((48, 64, 3), 60 * i, np.uint8))
    sink._writer.release()  # finish it, then lose its end, as a full disk does
    path.write_bytes(path.read_bytes()[:200])
    sink._writer = cv2.VideoWriter()
    with pytest.raises(SinkError, match="v.mp4: the finished video holds 0 of the 3 frames"):
        sink.close()
    sink.discard()
    assert not path.exists()


def test_bag_sink_never_replaces_an_existing_path(tmp_path):
    path = tmp_path / "out.bag"
    path.write_bytes(b"the input bag")
    with pytest.raises(SinkError, match="out.bag: exists"):
        BagSink(path)
    assert path.read_bytes() == b"the input bag"
