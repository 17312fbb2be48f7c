"""What ``bench ros`` and ``bench ros2`` share: the baseline, the latencies, the rows.

No ROS import: each benchmark is its client library's camera and listener around these.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from trailnav.errors import TrailnavError
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.ros.config import NodeConfig
from trailnav.segmentation.backends import OnnxSegmenter
from trailnav.types import Frame

__all__ = [
    "LatencyRun",
    "Replies",
    "baseline_ms",
    "baseline_rows",
    "latencies",
    "rate_rows",
    "sweep_rates",
    "wait_until",
]

DRAIN_S = 0.3  # between warm-up and window: the warm-up's last frames are answered or dropped
WARM_UP_S = 2.0  # frames published at each rate before its window
SETTLE_S = 0.5  # after a window: the last frame's command arrives before the counts are read


@dataclass(frozen=True)
class LatencyRun:
    """What ``bench ros`` and ``bench ros2`` measure.

    Attributes:
        model: the ONNX model the node loads.
        rates_hz: camera rates to measure, each for ``seconds`` after a 2 s warm-up.
        seconds: measured window per rate.
        size: (width, height) of the published frames.
        threads: the node's ONNX Runtime threads (0: ONNX Runtime's default); the baseline
            uses as many.
    """

    model: str
    rates_hz: tuple[float, ...] = (15.0, 30.0)
    seconds: float = 20.0
    size: tuple[int, int] = (640, 480)
    threads: int = 0


def wait_until(
    who: str, cond: Callable[[], bool], timeout_s: float, what: str, tick: Callable[[], None]
) -> None:
    """Call ``tick`` (a short sleep, or a spin of the client library) until ``cond`` holds.

    Raises:
        TrailnavError: ``timeout_s`` passed first; the message names ``who`` and ``what``.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return
        tick()
    raise TrailnavError(f"{who}: timed out after {timeout_s:.0f} s waiting for {what}")


def baseline_ms(
    model: str, frames: list[npt.NDArray[np.uint8]], threads: int = 0, period_s: float = 0.0
) -> float:
    """The pipeline's own median time per frame on ``frames``, in this process (ms).

    ``threads``: ONNX Runtime threads, as a node's ``threads`` (0: ONNX Runtime's default).
    ``period_s``: 0, frames back to back; else one frame every ``period_s``, as a camera
    delivers them (the cores idle between frames, which can make each one slower).
    """
    n = NodeConfig(threads=threads).inference_threads
    pipe = NavigationPipeline(OnnxSegmenter(model, num_threads=n))
    pipe.step(Frame(frames[0], 0.0, 0))
    times = []
    start = time.perf_counter()
    for i in range(30):
        if period_s > 0.0:
            time.sleep(max(0.0, start + (i + 1) * period_s - time.perf_counter()))
        t0 = time.perf_counter()
        pipe.step(Frame(frames[i % len(frames)], 0.25 * (i + 1), i + 1))
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def baseline_rows(
    model: str,
    frames: list[npt.NDArray[np.uint8]],
    threads: int,
    rates_hz: tuple[float, ...],
    prefix: str = "",
) -> list[dict[str, Any]]:
    """The pipeline alone, in this process: back to back, and at each camera rate.

    Rows ``baseline_pipeline_ms`` (frames back to back) and, per rate ``R``,
    ``baseline_pipeline_ms_<R>hz`` (one frame per camera period), names after ``prefix``.
    """
    back_to_back = baseline_ms(model, frames, threads)
    rows = [{"name": f"{prefix}baseline_pipeline_ms", "value": back_to_back}]
    for rate in rates_hz:
        value = baseline_ms(model, frames, threads, 1.0 / rate)
        rows.append({"name": f"{prefix}baseline_pipeline_ms_{rate:g}hz", "value": value})
    return [{**r, "unit": "ms"} for r in rows]


def latencies(twists: list[float], status: list[dict[str, Any]], sent: set[float]) -> list[float]:
    """Latency (s) of every command computed from a frame this window published.

    The node publishes a command and then its status from one thread, so the k-th Twist and
    the k-th status belong together; the status carries the stamp of the frame behind it.
    """
    n = min(len(twists), len(status))
    out = []
    for t_arrive, st in zip(twists[:n], status[:n], strict=True):
        stamp = float(st.get("stamp", 0.0))
        if "segment_ms" not in st or round(stamp, 4) not in sent:
            continue  # a watchdog command (no frame behind it), or a frame of another window
        out.append(t_arrive - stamp)
    return out


def rate_rows(
    tag: str,
    lat_ms: npt.NDArray[np.float64],
    n_sent: int,
    base_ms: float,
    status: list[dict[str, Any]] | None = None,
    prefix: str = "",
    before: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The rows of one camera rate.

    Latency median / p99 / max / growth, commands per frame and the node's own median
    (``node_ms`` in its status: the frame's arrival at the node to its command); then what
    became of the ``n_sent`` frames, from the node's counters over the window (``before``: the
    node's last status before the window, else its first status in it): answered (a command
    traced to the frame), dropped as stale or replaced by a newer frame before the worker could
    start them, lost on the way and reported so by the middleware (where the transport can
    tell), and
    unaccounted (sent, but neither received nor reported lost: gone silently).
    """
    third = max(1, lat_ms.size // 3)
    median = float(np.median(lat_ms))
    rows: dict[str, tuple[float, str]] = {
        f"latency_median_ms_{tag}": (median, "ms"),
        f"latency_p99_ms_{tag}": (float(np.percentile(lat_ms, 99)), "ms"),
        f"latency_max_ms_{tag}": (float(lat_ms.max()), "ms"),
        f"latency_growth_ms_{tag}": (
            float(np.median(lat_ms[-third:]) - np.median(lat_ms[:third])),
            "ms",
        ),
        f"commands_per_frame_{tag}": (lat_ms.size / max(1, n_sent), "x"),
        f"latency_ratio_{tag}": (median / base_ms, "x"),
    }
    in_node = [float(s["node_ms"]) for s in status or [] if "node_ms" in s]
    if in_node:  # frame received by the node -> command published: the rest is transport
        rows[f"node_median_ms_{tag}"] = (float(np.median(in_node)), "ms")
    counted = [s for s in status or [] if "dropped_old" in s]
    if before is not None and "dropped_old" in before:
        counted.insert(0, before)
    if len(counted) >= 2:
        first, last = counted[0], counted[-1]

        def delta(key: str) -> int:
            return int(last.get(key, 0)) - int(first.get(key, 0))

        stale, replaced = delta("dropped_old"), delta("replaced")
        lost = delta("lost")
        accounted = lat_ms.size + stale + replaced + lost
        rows[f"frames_sent_{tag}"] = (float(n_sent), "frames")
        rows[f"frames_answered_{tag}"] = (float(lat_ms.size), "frames")
        rows[f"frames_dropped_stale_{tag}"] = (float(stale), "frames")
        rows[f"frames_replaced_{tag}"] = (float(replaced), "frames")
        if "lost" in last:
            rows[f"frames_lost_reported_{tag}"] = (float(lost), "frames")
        if "received" in last:
            unaccounted = n_sent - delta("received") - lost
            rows[f"frames_unaccounted_{tag}"] = (float(unaccounted), "frames")
        rows[f"frames_accounted_{tag}"] = (accounted / max(1, n_sent), "x")
    return [{"name": prefix + k, "value": v, "unit": u} for k, (v, u) in rows.items()]


class Replies:
    """What the node sends back: its Twists' arrival times and its command statuses.

    The transports' subscription callbacks call :meth:`on_twist` and :meth:`on_status` (from
    their own threads); :func:`sweep_rates` reads and clears them.
    """

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.twists: list[float] = []
        self.status: list[dict[str, Any]] = []

    def on_twist(self, _msg: Any) -> None:
        """A command arrived (its content does not matter here)."""
        t = time.time()
        with self.lock:
            self.twists.append(t)

    def on_status(self, msg: Any) -> None:
        """A std_msgs/String status arrived."""
        d = json.loads(msg.data)
        with self.lock:
            self.status.append(d)

    def take(self) -> tuple[list[float], list[dict[str, Any]]]:
        """Everything received since the last take, which starts afresh."""
        with self.lock:
            out = list(self.twists), list(self.status)
            self.twists.clear()
            self.status.clear()
        return out

    def snapshot(self) -> tuple[list[float], list[dict[str, Any]]]:
        """Everything received since the last take."""
        with self.lock:
            return list(self.twists), list(self.status)


def sweep_rates(
    name: str,
    rates_hz: Sequence[float],
    seconds: float,
    frames: Sequence[npt.NDArray[np.uint8]],
    publish: Callable[[npt.NDArray[np.uint8], float], None],
    wait_until_mono: Callable[[float], None],
    replies: Replies,
    base_ms: float,
    prefix: str = "",
) -> list[dict[str, Any]]:
    """Publish ``frames`` at each camera rate and measure what comes back.

    Per rate: :data:`WARM_UP_S` of frames, :data:`DRAIN_S` for them to settle, then a window of
    ``seconds``; each frame is stamped (wall clock) as it is published. Between frames the
    transport waits with ``wait_until_mono(t)`` (a sleep, or an executor spinning until the
    monotonic time ``t``), so that its callbacks run.

    Returns:
        :func:`rate_rows` of every rate, tagged ``<R>hz``.

    Raises:
        TrailnavError: no command came back at a rate.
    """
    out: list[dict[str, Any]] = []
    for rate in rates_hz:
        period = 1.0 / rate
        sent: set[float] = set()
        n_sent = 0
        before: dict[str, Any] | None = None
        for phase, dur in (("warm-up", WARM_UP_S), ("measure", seconds)):
            if phase == "measure":
                wait_until_mono(time.monotonic() + DRAIN_S)
            warm = replies.take()[1]
            if phase == "measure" and warm:
                before = warm[-1]  # the node's counters before the window
            t_end = time.monotonic() + dur
            t_next = time.monotonic()
            i = 0
            while time.monotonic() < t_end:
                stamp = time.time()
                publish(frames[i % len(frames)], stamp)
                if phase == "measure":
                    sent.add(round(stamp, 4))
                    n_sent += 1
                i += 1
                t_next += period
                wait_until_mono(t_next)
        wait_until_mono(time.monotonic() + SETTLE_S)
        twists, status = replies.take()
        lat = np.asarray(latencies(twists, status, sent)) * 1e3
        if lat.size == 0:
            raise TrailnavError(f"{name}: no command came back at {rate:g} Hz")
        out += rate_rows(f"{rate:g}hz", lat, n_sent, base_ms, status, prefix=prefix, before=before)
    return out
