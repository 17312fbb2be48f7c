import cv2
import numpy as np
import pytest

from helpers.bagtools import compressed_msg, image_msg, write_ros1_bag, write_ros2_bag
from trailnav.io import BagSource, ImageFolderSource, SourceError, VideoSource, open_source
from trailnav.io import sources as io_sources
from trailnav.io.images import decode_ros_image
from trailnav.sim.source import SimSource  # registers sim:SEED


def frames(n: int = 3, h: int = 24, w: int = 32) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        img = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
        img[0, 0] = (255, 0, 0)  # a red pixel: catches RGB/BGR swaps
        img[1, 1] = (i, i, i)
        out.append(img)
    return out


def test_image_folder_in_name_order_with_stamps(tmp_path):
    imgs = frames()
    for i, img in enumerate(imgs):
        cv2.imwrite(str(tmp_path / f"f{i:03d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    (tmp_path / "notes.txt").write_text("not an image")
    src = open_source(tmp_path, fps=4.0)
    assert isinstance(src, ImageFolderSource) and len(src) == 3
    got = list(src)
    assert [f.stamp_s for f in got] == [0.0, 0.25, 0.5]
    for f, img in zip(got, imgs, strict=True):
        np.testing.assert_array_equal(f.image, img)


def test_image_folder_errors(tmp_path):
    with pytest.raises(SourceError, match="no such"):
        open_source(tmp_path / "missing")
    with pytest.raises(SourceError, match="no images"):
        ImageFolderSource(tmp_path)
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(SourceError, match="bad.png: cannot decode"):
        list(ImageFolderSource(tmp_path))


def test_video_roundtrip(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 24))
    img = np.zeros((24, 32, 3), np.uint8)
    img[:, :16] = (255, 0, 0)  # left half red: catches RGB/BGR swaps through the codec
    for _ in range(5):
        writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    writer.release()
    src = open_source(path)
    assert isinstance(src, VideoSource)
    got = list(src)
    assert len(got) == 5
    assert got[-1].stamp_s == pytest.approx(0.4, abs=0.01)
    assert got[0].image[12, 4, 0] > 200 and got[0].image[12, 4, 2] < 60  # still red, not blue


def test_video_unreadable(tmp_path):
    p = tmp_path / "broken.mp4"
    p.write_bytes(b"\x00" * 100)
    with pytest.raises(SourceError, match="broken.mp4"):
        VideoSource(p)


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8"])
def test_ros1_bag_images(tmp_path, encoding):
    imgs = frames()
    msgs = [image_msg(img, 10.0 + 0.25 * i, encoding) for i, img in enumerate(imgs)]
    bag = write_ros1_bag(
        tmp_path / "run.bag", "/camera/color/image_raw", msgs, "sensor_msgs/msg/Image"
    )
    src = open_source(bag)
    assert isinstance(src, BagSource) and len(src) == 3
    got = list(src)
    assert [f.stamp_s for f in got] == pytest.approx([10.0, 10.25, 10.5])
    np.testing.assert_array_equal(got[1].image, imgs[1])


def test_ros1_bag_compressed(tmp_path):
    imgs = frames(2)
    msgs = [compressed_msg(img, 1.0 + i) for i, img in enumerate(imgs)]
    bag = write_ros1_bag(
        tmp_path / "c.bag", "/cam/compressed", msgs, "sensor_msgs/msg/CompressedImage"
    )
    got = list(BagSource(bag, "/cam/compressed"))
    np.testing.assert_array_equal(got[0].image, imgs[0])  # PNG is lossless


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_images_in_both_storage_formats(tmp_path, storage):
    imgs = frames(2)
    msgs = [image_msg(img, 5.0 + i) for i, img in enumerate(imgs)]
    bag = write_ros2_bag(
        tmp_path / "ros2bag", "/camera/color/image_raw", msgs, "sensor_msgs/msg/Image", storage
    )
    suffix = {"sqlite3": ".db3", "mcap": ".mcap"}[storage]
    assert [p.suffix for p in bag.iterdir() if p.name != "metadata.yaml"] == [suffix]
    got = list(open_source(bag))
    assert len(got) == 2 and got[1].stamp_s == pytest.approx(6.0)
    np.testing.assert_array_equal(got[1].image, imgs[1])


def test_bag_without_the_topic_lists_image_topics(tmp_path):
    msgs = [image_msg(frames(1)[0], 1.0)]
    bag = write_ros1_bag(tmp_path / "run.bag", "/front/image", msgs, "sensor_msgs/msg/Image")
    with pytest.raises(
        SourceError, match=r"no topic '/camera/color/image_raw'.*\['/front/image'\]"
    ):
        BagSource(bag)
    with pytest.raises(SourceError, match="carries std_msgs/msg/String"):
        BagSource(bag, "/imu")


def test_bag_missing_or_garbage(tmp_path):
    with pytest.raises(SourceError, match="no such"):
        BagSource(tmp_path / "nope.bag")
    p = tmp_path / "garbage.bag"
    p.write_bytes(b"#ROSBAG V2.0\n" + b"\x01" * 64)
    with pytest.raises(SourceError, match="garbage.bag"):
        BagSource(p)


@pytest.mark.parametrize(
    "enc, h, w, step, data, match",
    [
        ("yuv422", 2, 2, 4, b"\x00" * 8, "encoding 'yuv422' is not handled"),
        ("rgb8", 2, 2, 6, b"\x00" * 5, "5 bytes of data"),
        ("rgb8", 2, 2, 6, b"", "0 bytes"),
        ("rgb8", 0, 0, 0, b"", "empty"),
    ],
)
def test_exception_bad_image_messages(enc, h, w, step, data, match):
    with pytest.raises(SourceError, match=match):
        decode_ros_image(enc, h, w, step, data, "/camera/color/image_raw")


def test_decode_handles_padded_rows_and_mono():
    data = bytes([1, 2, 3, 9, 4, 5, 6, 9])  # 1x... two rows of one rgb pixel + 1 pad byte
    img = decode_ros_image("rgb8", 2, 1, 4, data, "t")
    assert img.tolist() == [[[1, 2, 3]], [[4, 5, 6]]]
    mono = decode_ros_image("mono8", 1, 2, 2, bytes([7, 8]), "t")
    assert mono.tolist() == [[[7, 7, 7], [8, 8, 8]]]


def test_sim_source_renders_a_seeded_trail_deterministically():

    src = open_source("sim:3", fps=4.0)
    assert isinstance(src, SimSource) and src.name == "sim:3"
    short = SimSource(3, length_m=1.0, speed_m_s=0.5, fps=4.0, size=(160, 120))
    a, b = list(short), list(short)
    assert len(a) == len(short) == 8
    assert [f.stamp_s for f in a] == [i / 4.0 for i in range(8)]
    assert a[0].image.shape == (120, 160, 3) and a[0].image.dtype == np.uint8
    assert all(np.array_equal(x.image, y.image) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0].image, a[-1].image)  # the camera moves along the trail
    with pytest.raises(SourceError, match="sim:SEED"):
        open_source("sim:three")


def test_a_registered_scheme_opens_its_sources_and_others_stay_paths(tmp_path, monkeypatch):
    monkeypatch.setattr(io_sources, "_OPENERS", dict(io_sources._OPENERS))
    cv2.imwrite(str(tmp_path / "f.png"), frames(1)[0])
    opened = []

    def opener(spec, fps):
        opened.append((spec, fps))
        return ImageFolderSource(tmp_path, fps)

    io_sources.register_source("test", opener)
    assert "test" in io_sources.registered_schemes() and "sim" in io_sources.registered_schemes()
    src = open_source("test:a:b", fps=2.0)
    assert isinstance(src, ImageFolderSource) and opened == [("test:a:b", 2.0)]
    with pytest.raises(SourceError, match="other:1: no such file or folder"):
        open_source("other:1")  # no scheme registered: a path, which does not exist


def test_realsense_without_pyrealsense2_says_what_to_install():
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        with pytest.raises(SourceError, match=r"pyrealsense2.*trailnav\[realsense\]"):
            open_source("realsense")
    else:  # pragma: no cover - a machine with the driver: opening needs no camera yet
        assert open_source("realsense:123").name == "realsense:123"


def test_bag_with_an_encoding_we_do_not_handle_fails_when_opened(tmp_path):
    img = frames(1)[0]
    msg = image_msg(img, 1.0)
    msg.encoding = "yuv422"  # the bytes are there, the encoding is not one we decode
    bag = write_ros1_bag(
        tmp_path / "yuv.bag", "/camera/color/image_raw", [msg], "sensor_msgs/msg/Image"
    )
    with pytest.raises(SourceError, match=r"yuv\.bag.*encoding 'yuv422' is not handled"):
        BagSource(bag)


def truncated_video(tmp_path, n=20):
    path = tmp_path / "cut.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 24))
    for img in frames(n):
        writer.write(img)
    writer.release()
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # cut off halfway, as a failed copy leaves it
    return path


def test_truncated_video_raises_after_its_last_good_frame(tmp_path):
    src = VideoSource(truncated_video(tmp_path))
    assert len(src) == 20  # what the header announces
    got = []
    with pytest.raises(SourceError, match=r"cut\.avi: the video ended after \d+ of the 20 frames"):
        for f in src:
            got.append(f)
    assert 0 < len(got) < 20
