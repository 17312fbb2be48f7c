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
from trailnav.config import FilterConfig, NavigationConfig
from trailnav.navigation.control import Controller
from trailnav.navigation.filter import PathFilter, make_filter
from trailnav.navigation.geometry import TrailGeometry
from trailnav.navigation.planner import Planner
from trailnav.types import SKY, TRAVERSABLE, UNTRAVERSABLE, BodyMotion

__all__ = ["bench_planner", "synthetic_class_map"]

_KINDS = ("none", "paper", "improved")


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
    for kind in _KINDS:
        filt = make_filter(FilterConfig(kind=kind))  # type: ignore[arg-type]

        def filter_step(i: int, f: PathFilter = filt) -> object:
            return f.update(obs[i % 8], 0.25 * i, motion)

        t = _per_call_ms(filter_step, n)
        out.append({"name": f"filter_{kind}_{tag}", "value": t, "unit": "ms"})
    ctrl = Controller(cfg.controller)
    est = make_filter(cfg.filter).update(obs[0], 0.0, motion)

    def control(i: int) -> object:
        return ctrl.update(est, 0.25 * i)

    out.append({"name": f"controller_{tag}", "value": _per_call_ms(control, n), "unit": "ms"})
    for kind in _KINDS:
        planner = Planner(NavigationConfig(filter=FilterConfig(kind=kind)), camera=camera)  # type: ignore[arg-type]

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
