"""A recorded walk (``trailnav sim --record``) holds what a robot publishes, and replays."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from trailnav.camera import Camera, mount_from_transform
from trailnav.cli.main import main
from trailnav.config import CameraConfig
from trailnav.io.images import decode_ros_image
from trailnav.io.sources import BagSource, open_source
from trailnav.sim.config import TrailConfig
from trailnav.sim.trail import Trail
from trailnav.sim.world import _TRAIL_MARGIN_M

SEED, SPEED, LENGTH = 3, 0.6, 4.0


def record(path, *extra):
    """``trailnav sim --record path`` of a short heldout-look walk; its exit code."""
    return main(
        [
            "sim", "--perception", "oracle", "--look", "photo", "--assets", "heldout",
            "--seed", str(SEED), "--trails", "1", "--speeds", str(SPEED),
            "--length", str(LENGTH), "--record", str(path), *extra,
        ]
    )  # fmt: skip


def messages(path):
    """{topic: [(log time ns, message)]} and {topic: msgtype} of a bag."""
    out, types = {}, {}
    with AnyReader([path]) as reader:
        for conn in reader.connections:
            types[conn.topic] = conn.msgtype
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    return out, types


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    path = tmp_path_factory.mktemp("walk") / "walk.mcap"
    assert record(path) == 0
    return path


def test_the_walk_is_one_mcap_file_with_a_robots_topics(walk):
    assert walk.is_file() and walk.read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert [p.name for p in walk.parent.iterdir()] == ["walk.mcap"]  # no folder left beside it
    _, types = messages(walk)
    assert types == {
        "/camera/image_raw": "sensor_msgs/msg/Image",
        "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
        "/odom": "nav_msgs/msg/Odometry",
        "/tf_static": "tf2_msgs/msg/TFMessage",
    }


def test_every_image_has_a_camera_info_with_its_stamp_and_size(walk):
    msgs, _ = messages(walk)
    images = [m for _, m in msgs["/camera/image_raw"]]
    infos = {stamp(m): m for _, m in msgs["/camera/camera_info"]}
    # 4 Hz over the walk's ~6.7 s (4 m at 0.6 m/s and the start)
    assert 25 <= len(images) <= 32 and len(infos) == len(images)
    rendered = Camera.from_config(CameraConfig()).scaled_to(320, 240)
    stamps = [stamp(m) for m in images]
    assert stamps[0] == 0.0 and np.all(np.diff(stamps) > 0)
    assert np.median(np.diff(stamps)) == pytest.approx(0.25, abs=0.011)
    for img in images:
        info = infos[stamp(img)]
        assert (info.width, info.height) == (img.width, img.height) == (320, 240)
        assert img.header.frame_id == info.header.frame_id == "camera_optical_frame"
        np.testing.assert_allclose(info.k.reshape(3, 3), rendered.K)
        np.testing.assert_allclose(info.p.reshape(3, 4)[:, :3], rendered.K)
        assert info.distortion_model == "plumb_bob" and not np.any(info.d)
        rgb = decode_ros_image(img.encoding, img.height, img.width, img.step, img.data, "t")
        assert img.encoding == "rgb8" and rgb.shape == (240, 320, 3)
    assert rgb.std() > 10  # a rendered view, not a blank frame


def test_odometry_advances_along_the_trail_at_the_commanded_speed(walk):
    msgs, _ = messages(walk)
    odom = [m for _, m in msgs["/odom"]]
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {("odom", "base_link")}
    t = np.array([stamp(m) for m in odom])
    assert np.median(np.diff(t)) == pytest.approx(0.02, abs=1e-6)  # every simulation step
    x = np.array([m.pose.pose.position.x for m in odom])
    y = np.array([m.pose.pose.position.y for m in odom])
    q = odom[-1].pose.pose.orientation
    assert (x[0], y[0]) == (0.0, 0.0) and math.hypot(q.x, q.y) == 0.0  # starts at the origin
    # The odom frame is the start pose: back in the world, the poses follow the trail.
    trail = Trail(replace(TrailConfig(), length_m=LENGTH + _TRAIL_MARGIN_M), SEED)
    x0, y0, yaw0 = trail.start_pose()
    wx = x0 + math.cos(yaw0) * x - math.sin(yaw0) * y
    wy = y0 + math.sin(yaw0) * x + math.cos(yaw0) * y
    proj = [trail.project(a, b) for a, b in zip(wx, wy, strict=True)]
    s = np.array([float(p.s_m) for p in proj])
    assert max(abs(float(p.lateral_m)) for p in proj) < 0.3
    assert s[-1] == pytest.approx(LENGTH, abs=0.1)
    moving = t >= 1.0  # past the start (the first command and the body's lag)
    speed = (s[moving][-1] - s[moving][0]) / (t[moving][-1] - t[moving][0])
    assert speed == pytest.approx(SPEED, rel=0.1)
    vx = np.array([m.twist.twist.linear.x for m in odom])
    assert np.mean(vx[moving]) == pytest.approx(SPEED, rel=0.1)
    # The orientation is the body's heading along the trail, and the twist is body-frame
    # (x forward, y left): the pose's steps seen from the body are the twist.
    yaw = np.array(
        [2 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w) for m in odom]
    )
    heading = np.array([float(p.heading_rad) for p in proj])
    assert np.median(np.abs(np.angle(np.exp(1j * (yaw0 + yaw - heading))))) < 0.2
    dx, dy = np.diff(x) / np.diff(t), np.diff(y) / np.diff(t)
    c, s_ = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    fwd, left = c * dx + s_ * dy, -s_ * dx + c * dy
    vy = np.array([m.twist.twist.linear.y for m in odom])
    assert np.median(np.abs(fwd - vx[:-1])) < 0.05  # slip noise: 0.02 m/s
    assert np.median(np.abs(left - vy[:-1])) < 0.05


def world_offsets(path, length_m):
    """The recorded body's offsets from the trail's centreline, over its half width there."""
    msgs, _ = messages(path)
    odom = [m for _, m in msgs["/odom"]]
    x = np.array([m.pose.pose.position.x for m in odom])
    y = np.array([m.pose.pose.position.y for m in odom])
    trail = Trail(replace(TrailConfig(), length_m=length_m + _TRAIL_MARGIN_M), SEED)
    x0, y0, yaw0 = trail.start_pose()
    wx = x0 + math.cos(yaw0) * x - math.sin(yaw0) * y
    wy = y0 + math.sin(yaw0) * x + math.cos(yaw0) * y
    pr = trail.project(wx, wy)
    return pr.lateral_m / (0.5 * np.interp(pr.s_m, trail.s_m, trail.width_m))


def test_the_walk_weaves_across_the_trail_as_a_user_drives_it(tmp_path):
    woven, centred = tmp_path / "woven.mcap", tmp_path / "centred.mcap"
    assert record(woven, "--length", "8") == 0
    assert record(centred, "--length", "8", "--weave", "0") == 0  # the robot drives itself
    a, b = world_offsets(woven, 8.0), world_offsets(centred, 8.0)
    assert a.max() > 0.35 and a.min() < -0.35 and np.abs(a).max() < 0.8
    assert np.abs(b).max() < 0.3 and np.abs(a).mean() > 2 * np.abs(b).mean()
    assert record(tmp_path / "wide.mcap", "--length", "8", "--weave", "0.8") == 0
    assert np.abs(world_offsets(tmp_path / "wide.mcap", 8.0)).max() > 0.6


def test_tf_static_gives_the_configured_camera_mounting(tmp_path):
    cfg = tmp_path / "cam.yaml"
    cfg.write_text(
        yaml.safe_dump({"navigation": {"camera": {"height_m": 0.42, "pitch_deg": 27.0}}})
    )
    path = tmp_path / "walk.mcap"
    assert record(path, "--config", str(cfg), "--length", "1") == 0
    msgs, _ = messages(path)
    ((tf_t_ns, tf_msg),) = msgs["/tf_static"]
    first_image_ns = msgs["/camera/image_raw"][0][0]
    assert tf_t_ns <= first_image_ns  # the mounting comes first
    (tf,) = tf_msg.transforms
    assert (tf.header.frame_id, tf.child_frame_id) == ("base_link", "camera_optical_frame")
    tr, rot = tf.transform.translation, tf.transform.rotation
    mount = mount_from_transform((tr.x, tr.y, tr.z), (rot.x, rot.y, rot.z, rot.w))
    assert mount.height_m == pytest.approx(0.42)
    assert math.degrees(mount.pitch_rad) == pytest.approx(27.0)
    assert mount.roll_rad == pytest.approx(0.0, abs=1e-9)
    assert mount.yaw_rad == pytest.approx(0.0, abs=1e-9)
    assert mount.forward_m == pytest.approx(0.20) and mount.left_m == pytest.approx(0.0)
    # Optical frame (REP 103): z along the view, pitched down; x to the body's right.
    r = Camera.from_config(CameraConfig(height_m=0.42, pitch_deg=27.0)).rotation
    np.testing.assert_allclose(
        r[:, 2], [math.cos(math.radians(27)), 0, -math.sin(math.radians(27))], atol=1e-9
    )
    np.testing.assert_allclose(r[:, 0], [0, -1, 0], atol=1e-9)


def test_trailnav_reads_and_replays_the_recorded_images(walk, tmp_path):
    frames = list(BagSource(walk, "/camera/image_raw"))
    assert len(frames) == len(list(open_source(walk, "/camera/image_raw")))
    assert frames[0].image.shape == (240, 320, 3) and frames[1].stamp_s == pytest.approx(0.26)
    out = tmp_path / "replay"
    args = ["run", "--source", str(walk), "--topic", "/camera/image_raw", "--out", str(out)]
    assert main([*args, "--no-video", "--quiet"]) == 0
    rows = (out / "commands.csv").read_text().splitlines()[1:]
    assert len(rows) >= len(frames)  # a command per recorded image (and the final zero)


def test_a_sqlite3_walk_holds_the_same_topics(tmp_path):
    path = tmp_path / "walk.db3"
    assert record(path, "--length", "1") == 0
    assert path.is_file() and path.read_bytes()[:15] == b"SQLite format 3"
    msgs, types = messages(path)
    assert set(types) == {"/camera/image_raw", "/camera/camera_info", "/odom", "/tf_static"}
    assert len(msgs["/camera/image_raw"]) == len(msgs["/camera/camera_info"]) > 5


def test_look_and_assets_reach_the_run(tmp_path):
    photo, plain = tmp_path / "photo.mcap", tmp_path / "plain.mcap"
    assert record(photo, "--length", "1") == 0
    assert record(plain, "--length", "1", "--look", "procedural") == 0
    a = next(iter(BagSource(photo, "/camera/image_raw"))).image
    b = next(iter(BagSource(plain, "/camera/image_raw"))).image
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 10  # another look at the same trail


def test_record_refusals_say_what_to_do(tmp_path, capsys):
    assert record(tmp_path / "walk.bag") == 1
    assert "rosbags-convert" in capsys.readouterr().err
    assert not (tmp_path / "walk.bag").exists()
    existing = tmp_path / "old.mcap"
    existing.write_bytes(b"a walk recorded before")
    assert record(existing) == 1
    assert "exists" in capsys.readouterr().err
    assert existing.read_bytes() == b"a walk recorded before"
    assert record(tmp_path / "w.mcap", "--video", str(tmp_path / "w.mp4")) == 1
    assert "give one of them" in capsys.readouterr().err
    assert record(tmp_path / "w.mcap", "--weave", "1.5") == 1
    assert "--weave: expected a finite number in [0, 0.9]" in capsys.readouterr().err
    assert not (tmp_path / "w.mcap").exists()
    assert main(["sim", "--trails", "1", "--weave", "0.5"]) == 1
    assert "give it with --record" in capsys.readouterr().err
