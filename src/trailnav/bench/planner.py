"""Benchmark of the navigation stack (geometry, filters, controller) on synthetic class maps.

Every figure comes with a baseline measured in the same process on the same map
(``np.count_nonzero(class_map == 0)``, one pass over the map) and the ratio to it, so numbers
from different machines can be compared. Wired to ``trailnav bench planner --json``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import FILTERS, FilterConfig, NavigationConfig
from trailnav.navigation.control import Controller
from trailnav.navigation.filters import PathFilter, make_filter
from trailnav.navigation.geometry import TrailGeometry
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.navigation.planner import Planner
from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path
from trailnav.sim.frames import trail_images
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE, BodyMotion, Frame

__all__ = ["bench_pipeline", "bench_planner", "synthetic_class_map"]

_PIPELINE_ROUNDS = 7


def synthetic_class_map(
    width: int, height: int, rng: np.random.Generator | None = None
) -> npt.NDArray[np.uint8]:
    """A trapezoid trail narrowing to the horizon, grass beside it and sky on top.

    With ``rng`` the trail's position and direction are jittered a little.
    """
    j = rng.uniform(-1, 1, 3) if rng is not None else np.zeros(3)
    m = np.full((height, width), UNTRAVERSABLE, np.uint8)
    horizon = int(0.18 * height)
    m[:horizon] = SKY
    cx = width * (0.5 + 0.05 * j[0])
    top_cx = width * (0.5 + 0.1 * j[1])
    half_bottom, half_top = width * (0.45 + 0.05 * j[2]), width * 0.02
    pts = np.array(
        [
            [cx - half_bottom, height - 1],
            [cx + half_bottom, height - 1],
            [top_cx + half_top, horizon + 2],
            [top_cx - half_top, horizon + 2],
        ]
    )
    cv2.fillPoly(m, [np.round(pts).astype(np.int32)], TRAVERSABLE)
    return m


def _per_call_ms(fn: Callable[[int], Any], n: int) -> float:
    """Median over 5 rounds of the mean time of ``n`` calls ``fn(i)``, in milliseconds."""
    fn(0)  # warm up (caches, lazy imports)
    rounds = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(n):
            fn(i)
        rounds.append((time.perf_counter() - t0) / n * 1e3)
    return float(np.median(rounds))


def _bench_size(
    w: int, h: int, n: int, rng: np.random.Generator, cfg: NavigationConfig, camera: Camera
) -> list[dict[str, Any]]:
    tag = f"{w}x{h}"
    maps = [synthetic_class_map(w, h, rng) for _ in range(8)]
    geo = TrailGeometry(cfg.geometry, camera)
    obs = [geo.observe(m) for m in maps]
    motion = BodyMotion(0.6, 0.0, 0.0)
    out: list[dict[str, Any]] = []

    def count(i: int) -> int:
        return int(np.count_nonzero(maps[i % 8] == TRAVERSABLE))

    def geometry(i: int) -> object:
        return geo.observe(maps[i % 8], 0.25 * i)

    base = _per_call_ms(count, n)
    out.append({"name": f"baseline_count_{tag}", "value": base, "unit": "ms"})
    out.append({"name": f"geometry_{tag}", "value": _per_call_ms(geometry, n), "unit": "ms"})
    for kind in FILTERS:
        filt = make_filter(FilterConfig(kind=kind))

        def filter_step(i: int, f: PathFilter = filt) -> object:
            return f.update(obs[i % 8], 0.25 * i, motion)

        t = _per_call_ms(filter_step, n)
        out.append({"name": f"filter_{kind}_{tag}", "value": t, "unit": "ms"})
    ctrl = Controller(cfg.controller)
    est = make_filter(cfg.filter).update(obs[0], 0.0, motion)

    def control(i: int) -> object:
        return ctrl.update(est, 0.25 * i)

    out.append({"name": f"controller_{tag}", "value": _per_call_ms(control, n), "unit": "ms"})
    for kind in FILTERS:
        planner = Planner(NavigationConfig(filter=FilterConfig(kind=kind)), camera=camera)

        def step(i: int, p: Planner = planner) -> object:
            return p.step(maps[i % 8], 0.25 * i)

        tot = _per_call_ms(step, n)
        out.append({"name": f"total_{kind}_{tag}", "value": tot, "unit": "ms"})
        out.append(
            {"name": f"ratio_total_{kind}_{tag}", "value": tot / max(base, 1e-9), "unit": "x"}
        )
    return out


def bench_planner(n: int = 200, seed: int = 0) -> list[dict[str, Any]]:
    """Per-frame time of each navigation stage for 640x480 and 320x240 class maps.

    Args:
        n: calls per timing round (5 rounds, the median is reported).
        seed: seed of the synthetic maps' jitter.

    Returns:
        ``[{"name": ..., "value": ..., "unit": ...}]``: ``geometry_WxH``, ``filter_<kind>_WxH``,
        ``controller_WxH``, ``total_<kind>_WxH`` (a full :meth:`Planner.step`) in ms per frame,
        ``baseline_count_WxH`` in ms, and ``ratio_total_<kind>_WxH`` (total / baseline).
    """
    rng = np.random.default_rng(seed)
    cfg = NavigationConfig()
    camera = Camera.from_config(cfg.camera)
    out: list[dict[str, Any]] = []
    for w, h in ((640, 480), (320, 240)):
        out.extend(_bench_size(w, h, n, rng, cfg, camera))
    return out


def _bench_pipeline_size(
    seg: Any, imgs: list[npt.NDArray[np.uint8]], frames: int
) -> list[dict[str, Any]]:
    h, w = imgs[0].shape[:2]
    tag = f"{w}x{h}"
    pipe = NavigationPipeline(seg)
    plan_ms: list[float] = []
    stamp = 0.0

    def seg_only(i: int) -> object:
        return seg.segment(imgs[i % len(imgs)])

    def full(i: int) -> object:
        nonlocal stamp
        stamp += 0.25
        res = pipe.step(Frame(imgs[i % len(imgs)], stamp, i))
        plan_ms.append(res.plan_ms)
        return res

    seg_only(0)
    full(0)
    t_seg: list[float] = []
    t_full: list[float] = []
    for _ in range(_PIPELINE_ROUNDS):
        acc = [0.0, 0.0]
        for i in range(frames):
            # Frame by frame, in alternating order: a drift in the machine's speed (other
            # tenants, clock changes) falls on both alike, which blocks of frames did not do.
            order = ((seg_only, 0), (full, 1)) if i % 2 == 0 else ((full, 1), (seg_only, 0))
            for fn, k in order:
                t0 = time.perf_counter()
                fn(i)
                acc[k] += time.perf_counter() - t0
        t_seg.append(acc[0] / frames)
        t_full.append(acc[1] / frames)
    fps_seg = 1.0 / float(np.median(t_seg))
    fps_full = 1.0 / float(np.median(t_full))
    return [
        {"name": f"segment_only_{tag}", "value": fps_seg, "unit": "frames/s"},
        {"name": f"pipeline_{tag}", "value": fps_full, "unit": "frames/s"},
        {"name": f"pipeline_ratio_{tag}", "value": fps_full / fps_seg, "unit": "x"},
        {"name": f"plan_ms_{tag}", "value": float(np.median(plan_ms)), "unit": "ms"},
    ]


def bench_pipeline(
    model: str | None = None,
    sizes: tuple[tuple[int, int], ...] = ((640, 480), (320, 240)),
    frames: int = 40,
    threads: int | None = None,
) -> list[dict[str, Any]]:
    """Frames/s of the whole pipeline against the segmenter alone, in the same process.

    For each camera size, rendered garden frames go through ``segmenter.segment`` alone (the
    baseline: preprocessing, inference, class map and confidence at the camera size) and
    through :meth:`NavigationPipeline.step` (the same plus geometry, filter and controller).
    The two alternate frame by frame (in alternating order) over 7 rounds and the medians of
    the rounds are reported, so a machine's load drifts into both alike.

    Args:
        model: ONNX file (None: the bundled int8 model).
        sizes: camera frame sizes (width, height).
        frames: frames per round.
        threads: ONNX Runtime intra-op threads (None: its default, all cores).

    Returns:
        ``segment_only_WxH`` and ``pipeline_WxH`` in frames/s, ``pipeline_ratio_WxH``
        (pipeline / segmenter-only), and ``plan_ms_WxH`` (planner time per frame).
    """
    path = model or str(bundled_model_path("int8"))
    seg = OnnxSegmenter(path, num_threads=threads)
    out: list[dict[str, Any]] = []
    for w, h in sizes:
        out += _bench_pipeline_size(seg, trail_images(min(frames, 16), (w, h)), frames)
    return out
