"""``NavigationPipeline``: frame in, velocity command out.

Composes a segmenter (class map + confidence) with the planner (trail geometry -> path filter ->
controller). It is unaware of where frames come from: the ROS node, the video/bag runner and the
simulator all drive this same object. Frame stamps drive the filter and the controller's rate
limits, not wall time, so a replay is deterministic.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from trailnav.config import NavigationConfig
from trailnav.errors import TrailnavError
from trailnav.navigation.planner import Planner, PlannerOutput
from trailnav.types import BodyMotion, CommandStatus, Frame, SegmentationResult, VelocityCommand

__all__ = ["NavigationPipeline", "PipelineOutput", "Segmenter"]

log = logging.getLogger(__name__)


class Segmenter(Protocol):
    """Anything that turns an RGB image into a class map (ONNX Runtime, torch, ground truth)."""

    def segment(self, image: npt.NDArray[np.uint8]) -> SegmentationResult:
        """Class map (and confidence) of one RGB uint8 (H, W, 3) image."""
        ...


@dataclass(frozen=True)
class PipelineOutput:
    """One step of the pipeline: the command, and what led to it (for overlays and logs)."""

    command: VelocityCommand
    segmentation: SegmentationResult | None
    planner: PlannerOutput | None
    segment_ms: float
    plan_ms: float


class NavigationPipeline:
    """Segmenter -> geometry -> filter -> controller."""

    def __init__(self, segmenter: Segmenter, cfg: NavigationConfig | None = None) -> None:
        self.cfg = cfg or NavigationConfig()
        self.segmenter = segmenter
        self.planner = Planner(self.cfg)

    def reset(self) -> None:
        """Forget the path history (new run, or after a long gap)."""
        self.planner.reset()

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
        t0 = time.perf_counter()
        try:
            seg = self.segmenter.segment(img)
        except (TrailnavError, ValueError, RuntimeError) as err:
            return self._fault(stamp, f"frame {frame.frame_id}: segmentation failed: {err}")
        t1 = time.perf_counter()
        out = self.planner.step(seg.class_map, stamp, motion=motion, confidence=seg.confidence)
        t2 = time.perf_counter()
        if out.command.status is CommandStatus.FAULT:
            log.warning("frame %d: %s", frame.frame_id, out.command.reason)
        return PipelineOutput(out.command, seg, out, 1e3 * (t1 - t0), 1e3 * (t2 - t1))

    def _fault(self, stamp: float, reason: str) -> PipelineOutput:
        log.warning("%s -> zero velocity", reason)
        cmd = VelocityCommand.zero(stamp, CommandStatus.FAULT, reason)
        return PipelineOutput(cmd, None, None, 0.0, 0.0)
