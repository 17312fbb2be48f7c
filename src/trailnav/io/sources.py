"""Frame sources: image folders, video files and ROS 1 / ROS 2 bags.

Every source is an iterable of :class:`~trailnav.types.Frame` with capture stamps from the data
itself (file order and a nominal rate for folders, the container's timestamps for videos, the
message header stamps for bags), so a replay is deterministic. Problems with the source are
reported before the first frame where they can be (missing file, unknown topic) and raised as
:class:`SourceError` naming the file.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol

import cv2

from trailnav.io.images import SourceError, bgr_to_rgb, decode_compressed, decode_ros_image
from trailnav.types import Frame

__all__ = [
    "IMAGE_SUFFIXES",
    "BagSource",
    "FrameSource",
    "ImageFolderSource",
    "VideoSource",
    "open_source",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")


class FrameSource(Protocol):
    """Anything that yields frames."""

    name: str

    def __iter__(self) -> Iterator[Frame]: ...

    def __len__(self) -> int: ...


class ImageFolderSource:
    """Images of a folder in name order, stamped at ``fps``."""

    def __init__(self, path: str | Path, fps: float = 4.0) -> None:
        self.path = Path(path)
        self.name = str(self.path)
        if not self.path.is_dir():
            raise SourceError(f"{self.path}: no such image folder")
        if not fps > 0:
            raise SourceError(f"{self.path}: fps must be positive, got {fps}")
        self.fps = fps
        self.files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise SourceError(
                f"{self.path}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder"
            )

    def __len__(self) -> int:
        return len(self.files)

    def __iter__(self) -> Iterator[Frame]:
        for i, f in enumerate(self.files):
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None:
                raise SourceError(f"{f}: cannot decode this image")
            yield Frame(bgr_to_rgb(img), i / self.fps, i)


class VideoSource:
    """Frames of a video file read with OpenCV, stamped by the container's timestamps."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = str(self.path)
        if not self.path.is_file():
            raise SourceError(f"{self.path}: no such video file")
        cap = cv2.VideoCapture(str(self.path))
        ok, _ = cap.read() if cap.isOpened() else (False, None)
        self._count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if ok else 0
        self.fps = float(cap.get(cv2.CAP_PROP_FPS)) or 30.0
        cap.release()
        if not ok:
            raise SourceError(f"{self.path}: OpenCV cannot read a frame from this video")

    def __len__(self) -> int:
        return max(self._count, 0)

    def __iter__(self) -> Iterator[Frame]:
        cap = cv2.VideoCapture(str(self.path))
        try:
            i = 0
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                pos_ms = cap.get(cv2.CAP_PROP_POS_MSEC)
                stamp = pos_ms / 1000.0 if pos_ms > 0 or i == 0 else i / self.fps
                yield Frame(bgr_to_rgb(img), stamp, i)
                i += 1
        finally:
            cap.release()


class BagSource:
    """sensor_msgs/Image or CompressedImage messages of one topic of a ROS 1 or ROS 2 bag.

    Read with ``rosbags`` (no ROS installation needed). Stamps are the message header stamps
    (the bag's receive time when a header stamp is zero).
    """

    def __init__(self, path: str | Path, topic: str = "/camera/color/image_raw") -> None:
        try:
            from rosbags.highlevel import AnyReader
        except ImportError as err:  # pragma: no cover - depends on the install
            raise SourceError("reading bags needs rosbags: pip install 'trailnav[ros]'") from err
        self.path = Path(path)
        self.topic = topic
        self.name = f"{self.path}:{topic}"
        if not self.path.exists():
            raise SourceError(f"{self.path}: no such bag")
        self._reader_cls = AnyReader
        try:
            with AnyReader([self.path]) as reader:
                conns = [c for c in reader.connections if c.topic == topic]
                images = sorted({c.topic for c in reader.connections if c.msgtype in IMAGE_TYPES})
                self._count = sum(c.msgcount for c in conns)
        except SourceError:
            raise
        except Exception as err:  # rosbags raises its own hierarchy per format
            raise SourceError(f"{self.path}: cannot read this bag ({err})") from err
        if not conns:
            raise SourceError(
                f"{self.path}: no topic {topic!r}; image topics in this bag: {images or 'none'}"
            )
        bad = [c.msgtype for c in conns if c.msgtype not in IMAGE_TYPES]
        if bad:
            raise SourceError(
                f"{self.path}: topic {topic!r} carries {bad[0]}, expected one of {IMAGE_TYPES}"
            )

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[Frame]:
        with self._reader_cls([self.path]) as reader:
            conns = [c for c in reader.connections if c.topic == self.topic]
            for i, (conn, t_ns, raw) in enumerate(reader.messages(connections=conns)):
                msg: Any = reader.deserialize(raw, conn.msgtype)
                where = f"{self.path}:{self.topic} message {i}"
                if conn.msgtype.endswith("CompressedImage"):
                    img = decode_compressed(msg.data, where)
                else:
                    img = decode_ros_image(
                        msg.encoding, msg.height, msg.width, msg.step, msg.data, where
                    )
                st = msg.header.stamp
                stamp = st.sec + st.nanosec * 1e-9
                yield Frame(img, stamp if stamp > 0 else t_ns * 1e-9, i)


def open_source(spec: str | Path, topic: str | None = None, fps: float = 4.0) -> FrameSource:
    """A source from a path: a folder of images, a video file, or a bag (``.bag``, ROS 2 dir).

    Raises:
        SourceError: the path does not exist or is of no known kind.
    """
    path = Path(spec)
    if not path.exists():
        raise SourceError(f"{path}: no such file or folder")
    is_ros2 = path.is_dir() and (path / "metadata.yaml").exists()
    if path.suffix in (".bag", ".mcap", ".db3") or is_ros2:
        return BagSource(path, topic or "/camera/color/image_raw")
    if path.is_dir():
        return ImageFolderSource(path, fps)
    if path.suffix.lower() in IMAGE_SUFFIXES:
        raise SourceError(f"{path}: a single image; give the folder that holds the images")
    return VideoSource(path)
