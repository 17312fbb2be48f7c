"""``NavigationPipeline``: frame in, velocity command out.

Composes a segmenter (class map + confidence) with the planner (trail geometry -> path filter ->
controller). It is unaware of where frames come from: the one
:class:`~trailnav.navigation.driver.Driver` under both ROS nodes, the video/bag runner
(:mod:`trailnav.runner`) and the closed-loop simulator steps it, and zeroes the command when
frames stop. Frame stamps drive the filter and the controller's rate limits, not wall time, so
a replay is deterministic.

It fails safe at its boundaries: a frame that is not RGB uint8, a stamp that does not advance
past the previous frame's (repeated: the frame is dropped; earlier: the clock jumped back and
the path history is reset), a segmenter that raises, takes longer than
``segment_time_limit_s`` (by ``clock``), or
returns a class map or confidence that is non-finite, of the wrong shape or outside the class
ids, each give a zero FAULT command whose reason (also logged) names the cause. A change of
frame size resets the path history (logged) and the command ramps up from standstill.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from trailnav.camera import Camera
from trailnav.config import NavigationConfig, PixelGeometryConfig
from trailnav.errors import ConfigError, TrailnavError
from trailnav.navigation.planner import Planner, PlannerOutput
from trailnav.navigation.scene import SceneCheck
from trailnav.types import (
    IGNORE,
    SKY,
    BodyMotion,
    CommandStatus,
    Frame,
    SegmentationResult,
    VelocityCommand,
)

__all__ = ["NavigationPipeline", "PipelineOutput", "Segmenter", "check_segmentation"]

log = logging.getLogger(__name__)


class Segmenter(Protocol):
    """Anything that turns an RGB image into a class map (ONNX Runtime, torch, ground truth)."""

    def segment(self, image: npt.NDArray[np.uint8]) -> SegmentationResult:
        """Class map (and confidence) of one RGB uint8 (H, W, 3) image, both (H, W)."""
        ...


def check_segmentation(seg: Any, frame_hw: tuple[int, int]) -> str | None:
    """Why ``seg`` cannot be trusted for a frame of size ``frame_hw``; None when it can.

    The class map must be an integer (H, W) array of the frame's size holding trailnav's class
    ids (0, 1, 2) or 255 (ignore); the confidence, when given, a finite (H, W) array in [0, 1].
    """
    if not isinstance(seg, SegmentationResult):
        return f"expected a SegmentationResult, got {type(seg).__name__}"
    cm = seg.class_map
    if not isinstance(cm, np.ndarray) or cm.ndim != 2 or cm.shape != frame_hw:
        got = getattr(cm, "shape", type(cm).__name__)
        return f"class map of shape {got}, expected the frame's {frame_hw}"
    if cm.dtype.kind not in "ui":
        return f"class map of dtype {cm.dtype}, expected integer class ids"
    if int(cm.max()) > SKY:
        ids = np.unique(cm)
        bad = ids[(ids > SKY) & (ids != IGNORE)]
        if bad.size:
            return f"class map holds ids {bad[:5].tolist()}, expected 0, 1, 2 or 255"
    conf = seg.confidence
    if conf is not None:
        if not isinstance(conf, np.ndarray) or conf.shape != frame_hw:
            got = getattr(conf, "shape", type(conf).__name__)
            return f"confidence of shape {got}, expected the frame's {frame_hw}"
        if conf.dtype.kind != "f":
            return f"confidence of dtype {conf.dtype}, expected floating point"
        lo, hi = float(conf.min()), float(conf.max())
        if not (math.isfinite(lo) and math.isfinite(hi)):
            n = int(np.count_nonzero(~np.isfinite(conf)))
            return f"confidence has {n} non-finite values (NaN or inf) of {conf.size}"
        if lo < -1e-3 or hi > 1.0 + 1e-3:
            return f"confidence spans [{lo:.3g}, {hi:.3g}], expected [0, 1]"
    return None


@dataclass(frozen=True)
class PipelineOutput:
    """One step of the pipeline: the command, and what led to it (for overlays and logs)."""

    command: VelocityCommand
    segmentation: SegmentationResult | None
    planner: PlannerOutput | None
    segment_ms: float
    plan_ms: float


class NavigationPipeline:
    """Segmenter -> geometry -> filter -> controller.

    Args:
        segmenter: turns each frame into a class map and confidence.
        cfg: the navigation configuration.
        segment_time_limit_s: a segmentation that takes longer than this (by ``clock``) gives
            a zero FAULT command: its result would steer by a view that old.
        clock: the clock that times the segmenter (seconds; monotonic). The simulator passes
            its own time, which stands still while a frame is processed (it models the delay
            with its latency), so a slow host never changes a run and the time limit never
            fires there.
        camera: the camera the class maps come from (default: from ``cfg.camera``).
        image_checks: judge the image itself in the scene check (texture, brightness, a
            frozen camera); False where the frame is not what the class map was made from
            (the simulator's ground-truth perception renders no camera image).
        pixel: the paper's filters fit in its pixel space with these settings (the paper
            experiment's geometry ablation; None: on the ground plane, as on the robot).
    """

    def __init__(
        self,
        segmenter: Segmenter,
        cfg: NavigationConfig | None = None,
        *,
        segment_time_limit_s: float = 0.5,
        clock: Callable[[], float] = time.perf_counter,
        camera: Camera | None = None,
        image_checks: bool = True,
        pixel: PixelGeometryConfig | None = None,
    ) -> None:
        if not (math.isfinite(segment_time_limit_s) and segment_time_limit_s > 0):
            raise ConfigError(
                f"expected a positive number of seconds, got {segment_time_limit_s!r}",
                path="segment_time_limit_s",
            )
        self.cfg = cfg or NavigationConfig()
        self.segmenter = segmenter
        self.planner = Planner(self.cfg, camera=camera, pixel=pixel)
        self.scene = SceneCheck(self.cfg.scene, image_checks=image_checks)
        self.segment_time_limit_s = segment_time_limit_s
        self._clock = clock
        self._last_stamp: float | None = None
        self._frame_hw: tuple[int, int] | None = None

    def reset(self) -> None:
        """Forget the path history (new run, or after a long gap)."""
        self.planner.reset()
        self.scene.reset()
        self._last_stamp = None
        self._frame_hw = None

    @property
    def camera(self) -> Camera:
        """The camera the class maps are measured with."""
        return self.planner.camera

    def set_camera(self, camera: Camera) -> None:
        """Measure with ``camera`` from the next frame on (calibrated intrinsics, TF mount)."""
        self.planner.set_camera(camera)

    def step(self, frame: Frame, motion: BodyMotion | None = None) -> PipelineOutput:
        """Process one frame; never raises on bad data (a zero FAULT command says why).

        Args:
            frame: the RGB image and its capture stamp.
            motion: the body's velocity since the last frame (odometry); None uses the last
                command, held between frames.
        """
        stamp = float(frame.stamp_s)
        img = frame.image
        if not (
            isinstance(img, np.ndarray)
            and img.dtype == np.uint8
            and img.ndim == 3
            and img.shape[2] == 3
            and img.shape[0] >= 2
            and img.shape[1] >= 2
        ):
            what = f"{getattr(img, 'dtype', type(img).__name__)} {getattr(img, 'shape', '')}"
            return self._fault(
                stamp, f"frame {frame.frame_id}: expected RGB uint8 (H, W, 3), got {what}"
            )
        if math.isfinite(stamp) and self._last_stamp is not None:
            prev = self._last_stamp
            if stamp == prev:
                return self._fault(
                    stamp,
                    f"frame {frame.frame_id}: stamp {stamp:.6f} s repeats the previous frame's; "
                    "frame dropped (a source that re-sends frames, or stamps that do not advance)",
                )
            if stamp < prev:
                self.reset()
                self._last_stamp = stamp
                return self._fault(
                    stamp,
                    f"frame {frame.frame_id}: stamp {stamp:.6f} s is {prev - stamp:.3f} s before "
                    "the previous frame's (the clock jumped back); frame dropped, path history "
                    "reset",
                )
        hw = (int(img.shape[0]), int(img.shape[1]))
        if self._frame_hw is not None and hw != self._frame_hw:
            log.warning(
                "frame %d: size changed from %dx%d to %dx%d; path history reset",
                frame.frame_id,
                self._frame_hw[1],
                self._frame_hw[0],
                hw[1],
                hw[0],
            )
            self.planner.reset()
            self.scene.reset()
        self._frame_hw = hw
        if math.isfinite(stamp):
            self._last_stamp = stamp
        t0 = self._clock()
        try:
            seg = self.segmenter.segment(img)
        except Exception as err:  # fail safe: whatever the backend raises
            known = isinstance(err, TrailnavError | ValueError | RuntimeError)
            what = str(err) if known else f"{type(err).__name__}: {err}"
            return self._fault(stamp, f"frame {frame.frame_id}: segmentation failed: {what}")
        t1 = self._clock()
        if t1 - t0 > self.segment_time_limit_s:
            return self._fault(
                stamp,
                f"frame {frame.frame_id}: segmentation took {t1 - t0:.2f} s, more than the "
                f"{self.segment_time_limit_s:g} s segmentation time limit "
                "(segment_time_limit_s); its result is too old to steer by",
                seg_ms=1e3 * (t1 - t0),
            )
        bad = check_segmentation(seg, hw)
        if bad is not None:
            return self._fault(
                stamp,
                f"frame {frame.frame_id}: bad segmentation: {bad}",
                seg_ms=1e3 * (t1 - t0),
            )
        if motion is not None:
            walking = abs(motion.vx_m_s) > self.cfg.scene.moving_speed_m_s
        else:
            last = self.planner.last_command
            walking = last is not None and abs(last.vx) > self.cfg.scene.moving_speed_m_s
        why = self.scene.check(img, seg.class_map, stamp, moving=walking)
        if why:
            log.info("frame %d: not a trail scene: %s", frame.frame_id, why)
        out = self.planner.step(
            seg.class_map, stamp, motion=motion, confidence=seg.confidence, not_a_scene=why
        )
        t2 = self._clock()
        if out.command.status is CommandStatus.FAULT:
            log.warning("frame %d: %s", frame.frame_id, out.command.reason)
        return PipelineOutput(out.command, seg, out, 1e3 * (t1 - t0), 1e3 * (t2 - t1))

    def _fault(self, stamp: float, reason: str, seg_ms: float = 0.0) -> PipelineOutput:
        log.warning("%s -> zero velocity", reason)
        # Through the planner: the next command ramps up from standstill, and the motion held
        # between frames is zero.
        cmd = self.planner.fault(stamp if math.isfinite(stamp) else 0.0, reason)
        return PipelineOutput(cmd, None, None, seg_ms, 0.0)
