"""Frame sources: image folders, video files, ROS 1 / ROS 2 bags, a RealSense camera.

Every source is an iterable of :class:`~trailnav.types.Frame` with capture stamps from the data
itself (file order and a nominal rate for folders, the container's timestamps for videos, the
message header stamps for bags), so a replay is deterministic. Problems with the source are
reported before the first frame where they can be (missing file, unknown topic) and raised as
:class:`SourceError` naming the file.

Sources that come from elsewhere are registered by scheme: :func:`register_source` makes
:func:`open_source` open ``SCHEME:...`` with the given opener. The simulator registers
``sim`` when :mod:`trailnav.sim.source` is imported (``trailnav run`` imports it when a
``sim:SEED`` source is asked for), so this package does not depend on it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Protocol

import cv2

from trailnav.io.images import SourceError, bgr_to_rgb, decode_compressed, decode_ros_image
from trailnav.types import Frame

__all__ = [
    "IMAGE_SUFFIXES",
    "MAX_FPS",
    "BagSource",
    "FrameSource",
    "ImageFolderSource",
    "RealSenseSource",
    "SourceOpener",
    "VideoSource",
    "open_source",
    "register_source",
    "registered_schemes",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
MAX_FPS = 1000.0  # nominal frame rates above this are typos (and hang OpenCV's video writer)


def check_fps(fps: float, what: str) -> float:
    """``fps`` when it is a usable nominal frame rate, 0 < fps <= MAX_FPS; else SourceError."""
    if not (isinstance(fps, int | float) and math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise SourceError(
            f"{what}: expected a frame rate above 0 and at most {MAX_FPS:g} frames/s, got {fps!r}"
        )
    return float(fps)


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
        self.fps = check_fps(fps, f"{self.path}: fps")
        try:
            names = list(self.path.iterdir())
        except OSError as err:
            raise SourceError(f"{self.path}: cannot list this image folder ({err})") from err
        self.files = sorted(p for p in names if p.suffix.lower() in IMAGE_SUFFIXES)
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
        """The frames.

        A file that ends well short of the frame count in its header (cut off while copying
        or recording) raises :class:`SourceError` after its last good frame.
        """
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
        # Some containers' counts are estimates (variable frame rate, MKV / WebM): only a clear
        # shortfall, a fifth of the file or more, is taken for a cut-off file.
        if self._count > 0 and i < 0.8 * self._count - 1:
            raise SourceError(
                f"{self.path}: the video ended after {i} of the {self._count} frames its header "
                "announces (truncated file?)"
            )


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
        first = list(self._frames(limit=1))  # an encoding we cannot decode fails here
        if not first:
            raise SourceError(
                f"{self.path}: topic {topic!r} holds no image that can be read; nothing to replay"
            )

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[Frame]:
        """The frames; a message that cannot be read or decoded raises :class:`SourceError`."""
        return self._frames()

    def _frames(self, limit: int | None = None) -> Iterator[Frame]:
        try:
            yield from self._read(limit)
        except SourceError:
            raise
        except Exception as err:  # rosbags' own hierarchy: a torn chunk, a bad message
            raise SourceError(f"{self.path}:{self.topic}: cannot read the bag ({err})") from err

    def _read(self, limit: int | None) -> Iterator[Frame]:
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
                if limit is not None and i + 1 >= limit:
                    return


class RealSenseSource:
    """The colour stream of an Intel RealSense camera through ``pyrealsense2`` (thin wrapper).

    Install the optional extra (``pip install 'trailnav[realsense]'``, or Intel's build on a
    Jetson). Frames are stamped with the device clock. Not exercised by the test suite (no
    camera there) beyond the error when ``pyrealsense2`` is missing.
    """

    def __init__(self, serial: str = "", size: tuple[int, int] = (640, 480), fps: int = 15):
        try:
            import pyrealsense2 as rs  # type: ignore[import-not-found,unused-ignore]
        except ImportError as err:
            raise SourceError(
                "realsense: needs pyrealsense2 (pip install 'trailnav[realsense]'; on a Jetson, "
                "Intel's librealsense build with Python bindings)"
            ) from err
        self._rs = rs
        self.serial, self.size, self.fps = serial, size, fps
        self.name = f"realsense:{serial}" if serial else "realsense"

    def __len__(self) -> int:
        return 0  # a live stream: unknown

    def __iter__(self) -> Iterator[Frame]:
        rs = self._rs
        cfg = rs.config()
        if self.serial:
            cfg.enable_device(self.serial)
        w, h = self.size
        cfg.enable_stream(rs.stream.color, w, h, rs.format.rgb8, self.fps)
        pipe = rs.pipeline()
        try:
            pipe.start(cfg)
        except RuntimeError as err:
            raise SourceError(f"{self.name}: cannot start the colour stream: {err}") from err
        try:
            i = 0
            while True:
                frames = pipe.wait_for_frames()
                color = frames.get_color_frame()
                if not color:
                    continue
                import numpy as np

                img = np.asanyarray(color.get_data()).copy()  # (h, w, 3) RGB
                yield Frame(img, color.get_timestamp() / 1000.0, i)
                i += 1
        finally:
            pipe.stop()


SourceOpener = Callable[[str, float], FrameSource]
"""Opens a registered source: ``opener(spec, fps)``, ``spec`` the whole ``SCHEME:...`` text."""

_OPENERS: dict[str, SourceOpener] = {}


def register_source(scheme: str, opener: SourceOpener) -> None:
    """Open the sources named ``SCHEME:...`` with ``opener`` (a second call replaces the first).

    The opener raises :class:`SourceError` for a name it cannot open.
    """
    _OPENERS[scheme] = opener


def registered_schemes() -> list[str]:
    """The schemes :func:`register_source` has registered, sorted."""
    return sorted(_OPENERS)


def open_source(spec: str | Path, topic: str | None = None, fps: float = 4.0) -> FrameSource:
    """A source: an image folder, a video, a bag, ``realsense[:SERIAL]`` or a registered scheme.

    Bags are ``.bag`` / ``.mcap`` / ``.db3`` files or a ROS 2 bag folder; ``realsense`` opens
    the camera; ``SCHEME:...`` with a registered scheme goes to its opener (``sim:SEED``, the
    simulator's camera along trail SEED, once :mod:`trailnav.sim.source` is imported).

    Raises:
        SourceError: the path does not exist or is of no known kind.
    """
    text = str(spec)
    scheme, colon, _ = text.partition(":")
    if colon and scheme in _OPENERS:
        return _OPENERS[scheme](text, fps)
    if text == "realsense" or text.startswith("realsense:"):
        return RealSenseSource(text.partition(":")[2])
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
