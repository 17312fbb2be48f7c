"""Label every kept frame of a recorded walk and write them as a trailnav mask dataset.

Layout of ``out`` (read by the ``masks`` dataset kind, as ``trailnav generate`` writes it)::

    out/images/<frame>.png          the camera image (its own size)
    out/labels/<frame>.png          class ids 0 traversable, 1 untraversable, 2 sky, 255 ignore
    out/labels_preview/<frame>.jpg  image | labels in the paper's colours, for people to look at
    out/mapping.yaml                the masks dataset mapping (ids are trailnav's classes)
    out/adapt.json                  frames used, label coverage per class, timings, settings
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
from tqdm import tqdm

from trailnav.adapt.beside import BesideConfig, WidthProfile, beside_mask
from trailnav.adapt.features import ModelFeatures
from trailnav.adapt.footprint import ground_grid, path_ahead
from trailnav.adapt.labels import UNTRAVERSABLE, FrameLabels, LabelConfig, label_frame
from trailnav.camera import Camera
from trailnav.config import CameraConfig, check_int, check_nonnegative, check_positive
from trailnav.data.io import write_label, write_rgb
from trailnav.errors import ConfigError
from trailnav.io.overlay import colorize
from trailnav.io.walk import WalkBag
from trailnav.segmentation.backends import Segmenter
from trailnav.types import CLASS_NAMES, IGNORE

__all__ = [
    "MAPPING_YAML",
    "WalkConfig",
    "WalkSummary",
    "frame_period_s",
    "label_walk",
    "skip_reason",
    "walk_camera",
    "write_summary",
]

log = logging.getLogger(__name__)

MAPPING_YAML = """\
# trailnav adapt: labels from one walk hold trailnav class ids directly
ids: {0: traversable, 1: untraversable, 2: sky, 255: ignore}
default: error
"""


@dataclass(frozen=True)
class WalkConfig:
    """Which frames of a walk are labelled, and at what size.

    Attributes:
        rate_hz: frames kept per second of the recording (at most).
        max_frames: at most this many frames are labelled: a longer walk is labelled at a
            lower rate, its frames spread evenly over it (labelling is a quarter of ``trailnav
            adapt``'s time: about 0.6 s a frame on 2 cores, a process each).
        label_width_px: frames are labelled at this width (the height keeps the aspect) and
            the labels resized (nearest) to the image's own size.
        min_ahead_m: frames with less walked path after them than this are skipped.
        base_height_m: height of the base frame's origin above the ground (the TF mounting is
            measured from it).
        labels: the labelling rules of one frame.
        beside: the ground beside the trail, from its width along the whole walk.
        workers: processes labelling frames side by side (0: one per core, at most 8; 1:
            this one alone). The labels are the same either way.
    """

    rate_hz: float = 2.0
    max_frames: int = 400
    label_width_px: int = 320
    min_ahead_m: float = 2.0
    base_height_m: float = 0.0
    labels: LabelConfig = field(default_factory=LabelConfig)
    beside: BesideConfig = field(default_factory=BesideConfig)
    workers: int = 0

    def __post_init__(self) -> None:
        check_positive("rate_hz", self.rate_hz)
        check_int("workers", self.workers, lo=0)
        check_int("max_frames", self.max_frames, lo=1)
        check_positive("min_ahead_m", self.min_ahead_m)
        check_nonnegative("base_height_m", self.base_height_m)
        if not isinstance(self.label_width_px, int) or self.label_width_px < 32:
            raise ConfigError(f"label_width_px: {self.label_width_px!r}; expected >= 32 px")


@dataclass
class WalkSummary:
    """What :func:`label_walk` did (also written as ``adapt.json``)."""

    bag: str
    frames_in_bag: int
    frames_labelled: int
    frames_skipped: dict[str, int]
    coverage: dict[str, float]
    footprint_coverage: float
    camera: dict[str, Any]
    camera_source: str
    seconds: dict[str, float]
    settings: dict[str, Any]


def walk_camera(
    walk: WalkBag, configured: CameraConfig, base_height_m: float
) -> tuple[Camera, str]:
    """The camera of the walk: CameraInfo's intrinsics and TF's mounting, else the configured.

    Returns the camera and where its parts came from, in words (logged as a warning when the
    mounting is the configured one).
    """
    cam = Camera.from_config(configured)
    parts = []
    if walk.intrinsics is not None:
        cam = cam.with_intrinsics(*walk.intrinsics)
        parts.append("intrinsics from CameraInfo")
    else:
        parts.append("intrinsics from the configuration (no CameraInfo)")
    m = walk.mount
    if m is not None:
        if abs(m.yaw_rad) > 0.05 or abs(m.left_m) > 0.05:
            log.warning(
                "%s: the camera is turned %.2f rad and %.2f m to the left of the body axis; "
                "trailnav assumes it looks straight ahead",
                walk.mount_source,
                m.yaw_rad,
                m.left_m,
            )
        cam = replace(
            cam.with_pose(m.height_m + base_height_m, m.pitch_rad, m.roll_rad),
            forward_offset_m=m.forward_m,
        )
        parts.append(f"mounting from {walk.mount_source}")
    else:
        log.warning(
            "%s: %s; the camera's mounting comes from the navigation configuration "
            "(%.2f m up, pitched %.1f deg down)",
            walk.path,
            walk.mount_source,
            cam.height_m,
            math.degrees(cam.pitch_rad),
        )
        parts.append("mounting from the configuration")
    return cam, "; ".join(parts)


def _preview(image: np.ndarray, labels: np.ndarray) -> np.ndarray:
    color = colorize(labels)
    shown = np.where((labels == IGNORE)[..., None], image // 3, image // 2 + color // 2)
    return np.concatenate([image, shown.astype(np.uint8)], axis=1)


def frame_period_s(walk: WalkBag, cfg: WalkConfig) -> float:
    """Stamp time between the frames labelled.

    ``1 / rate_hz``, longer where the walk would give more than ``max_frames`` at that rate.
    """
    t = walk.odometry.t_s
    span = float(t[-1] - t[0]) if len(t) else 0.0
    return max(1.0 / cfg.rate_hz, span / cfg.max_frames)


def skip_reason(walk: WalkBag, arc_m: np.ndarray, stamp_s: float, cfg: WalkConfig) -> str | None:
    """Why the frame at ``stamp_s`` is not labelled, or None when it is.

    ``"outside_odometry"``: its stamp is outside the odometry's time span; ``"near_end"``: less
    than ``cfg.min_ahead_m`` is walked after it. ``arc_m``: the odometry's arc length.
    """
    odo = walk.odometry
    if not odo.t_s[0] <= stamp_s <= odo.t_s[-1]:
        return "outside_odometry"
    if float(arc_m[-1] - np.interp(stamp_s, odo.t_s, arc_m)) < cfg.min_ahead_m:
        return "near_end"
    return None


class _Frame(NamedTuple):
    """A kept frame waiting for its labels: its stamp, image and the image at labelling size."""

    stamp_s: float
    image: np.ndarray
    small: np.ndarray


class _Kept(NamedTuple):
    """A labelled frame between the two passes: the rest of its labels wait for the walk's end."""

    name: str
    stamp_s: float
    small: np.ndarray  # (h, w, 3) the image at the labelling size
    labels: np.ndarray  # (h, w) the frame's own labels
    s0_m: float  # the walk's arc length at the frame
    offset_m: np.ndarray  # (h, w) float16, signed offset from the path
    along_m: np.ndarray  # (h, w) float16, arc length ahead of the frame
    footprint_px: int  # footprint pixels, counted at the image's size
    size: tuple[int, int]  # the image's (width, height)


def label_walk(
    walk: WalkBag,
    camera: Camera,
    model: Segmenter | ModelFeatures,
    out: Path,
    cfg: WalkConfig,
    *,
    camera_source: str = "",
    progress: bool = True,
    on_frame: Callable[[int, float, np.ndarray], None] | None = None,
) -> WalkSummary:
    """Label the walk's kept frames and write them under ``out`` (see the module docs).

    Args:
        walk: the bag's contents (:func:`trailnav.io.walk.read_walk`).
        camera: the camera that took the images (:func:`walk_camera`).
        model: the segmenter whose confident output gives sky and far untraversable ground;
            a :class:`ModelFeatures` also gives its features to the growth's feature test.
        out: the output folder.
        cfg: frame selection and labelling rules.
        camera_source: where the camera's parts came from (for ``adapt.json``).
        progress: show a progress bar.
        on_frame: called with (frame index, stamp, labels at the image's size) per frame.
    """
    t_start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    for sub in ("images", "labels", "labels_preview"):
        (out / sub).mkdir(exist_ok=True)
    (out / "mapping.yaml").write_text(MAPPING_YAML)
    odo = walk.odometry
    arc = odo.arc_length_m()
    context_m = cfg.labels.far_m + 10.0  # path known beyond the footprint: lateral distances
    grids: dict[tuple[int, int], Any] = {}
    counts = np.zeros(4, np.int64)  # traversable, untraversable, sky, ignore
    footprint_px = 0
    skipped = {"outside_odometry": 0, "near_end": 0}
    timing = {"segment_s": 0.0, "label_s": 0.0, "write_s": 0.0}
    n_done = 0
    bar = tqdm(
        total=max(1, int(walk.n_images)),
        desc="adapt labels",
        unit="img",
        disable=not progress,
        dynamic_ncols=True,
    )
    profile = WidthProfile(cfg.beside, cfg.labels.max_lateral_m)
    kept: list[_Kept] = []
    n_workers = cfg.workers or min(8, os.cpu_count() or 1)
    pool = None
    if n_workers > 1:
        # spawn: the parent holds ONNX Runtime sessions and their threads, which a fork copies
        pool = ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn"))
    pending: deque[tuple[Future[FrameLabels] | FrameLabels, _Frame]] = deque()

    def finish() -> None:
        """Take the oldest frame's labels (in frame order, so the output is the same)."""
        nonlocal n_done
        task, f = pending.popleft()
        t1 = time.perf_counter()
        fl = task.result() if isinstance(task, Future) else task
        s0 = float(np.interp(f.stamp_s, odo.t_s, arc))
        if cfg.beside.enabled:
            bc = cfg.beside
            with np.errstate(invalid="ignore"):
                m = (fl.labels == 0) & (fl.along_m >= bc.measure_from_m)
                m &= fl.along_m <= bc.measure_to_m
            profile.add(s0 + fl.along_m[m].astype(np.float64), fl.offset_m[m].astype(float))
        t2 = time.perf_counter()
        name = f"{n_done:05d}"
        write_rgb(out / "images" / f"{name}.png", f.image)
        h0, w0 = f.image.shape[:2]
        h, w = f.small.shape[:2]
        kept.append(
            _Kept(
                name, f.stamp_s, f.small, fl.labels, s0, fl.offset_m.astype(np.float16),
                fl.along_m.astype(np.float16),
                int(np.count_nonzero(fl.footprint)) * (w0 * h0) // (w * h), (w0, h0),
            )
        )  # fmt: skip
        timing["label_s"] += t2 - t1
        timing["write_s"] += time.perf_counter() - t2
        n_done += 1

    try:
        for frame in walk.images(frame_period_s(walk, cfg)):
            bar.update(1)
            t = frame.stamp_s
            why = skip_reason(walk, arc, t, cfg)
            if why is not None:
                skipped[why] += 1
                continue
            img = frame.image
            h0, w0 = img.shape[:2]
            w = cfg.label_width_px
            h = max(2, round(h0 * w / w0))
            small = img
            if w != w0:
                small = np.asarray(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA), np.uint8)
            if (w, h) not in grids:
                grids[(w, h)] = ground_grid(camera.scaled_to(w0, h0).scaled_to(w, h))
            t0 = time.perf_counter()
            feats = None
            if isinstance(model, ModelFeatures):
                seg, feats = model.run(small, t)
            else:
                seg = model.segment(small, t)
            timing["segment_s"] += time.perf_counter() - t0
            path_xy, path_s = path_ahead(odo.t_s, odo.x_m, odo.y_m, odo.yaw_rad, t, context_m)
            conf = seg.confidence if seg.confidence is not None else np.zeros((h, w), np.float32)
            args = (small, grids[(w, h)], path_xy, path_s, seg.class_map, conf, cfg.labels, feats)
            t1 = time.perf_counter()
            task = pool.submit(label_frame, *args) if pool is not None else label_frame(*args)
            timing["label_s"] += time.perf_counter() - t1
            pending.append((task, _Frame(t, img, small)))
            if len(pending) > 2 * n_workers:
                finish()
        while pending:
            finish()
        edges = profile.edges()
        for i, k in enumerate(kept):
            t2 = time.perf_counter()
            labels = k.labels
            if cfg.beside.enabled:
                along32 = k.along_m.astype(np.float32)
                beside = beside_mask(
                    k.s0_m + along32, k.offset_m.astype(np.float32), along32, labels == 0,
                    edges, cfg.beside,
                )  # fmt: skip
                labels = labels.copy()
                labels[beside & (labels == IGNORE)] = UNTRAVERSABLE
            t3 = time.perf_counter()
            write_rgb(out / "labels_preview" / f"{k.name}.jpg", _preview(k.small, labels))
            if labels.shape[::-1] != k.size:
                labels = np.asarray(
                    cv2.resize(labels, k.size, interpolation=cv2.INTER_NEAREST), np.uint8
                )
            write_label(out / "labels" / f"{k.name}.png", labels)
            timing["label_s"] += t3 - t2
            timing["write_s"] += time.perf_counter() - t3
            for c in range(3):
                counts[c] += int(np.count_nonzero(labels == c))
            counts[3] += int(np.count_nonzero(labels == IGNORE))
            footprint_px += k.footprint_px
            if on_frame is not None:
                on_frame(i, k.stamp_s, labels)
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    if n_done == 0:
        raise ConfigError(
            f"{walk.path}: no frame could be labelled ({skipped['outside_odometry']} outside the "
            f"odometry's time span, {skipped['near_end']} with less than {cfg.min_ahead_m} m "
            "walked after them); record a longer walk, or check that image and odometry stamps "
            "share one clock"
        )
    total = max(int(counts.sum()), 1)
    names = [*CLASS_NAMES, "ignore"]
    timing["total_s"] = time.perf_counter() - t_start
    summary = WalkSummary(
        bag=str(walk.path),
        frames_in_bag=int(walk.n_images),
        frames_labelled=n_done,
        frames_skipped=skipped,
        coverage={k: round(float(c) / total, 4) for k, c in zip(names, counts, strict=True)},
        footprint_coverage=round(footprint_px / total, 4),
        camera={k: round(float(v), 4) for k, v in asdict(camera).items()},
        camera_source=camera_source,
        seconds={k: round(v, 2) for k, v in timing.items()},
        settings=asdict(cfg),
    )
    return summary


def write_summary(out: Path, summary: WalkSummary, extra: dict[str, Any] | None = None) -> None:
    """Write ``out/adapt.json``."""
    data = asdict(summary) | (extra or {})
    (out / "adapt.json").write_text(json.dumps(data, indent=2) + "\n")
