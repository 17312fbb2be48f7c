"""The simulator's perception modes as segmenters of :class:`NavigationPipeline`.

- ``oracle``: :class:`OracleSegmenter`, the renderer's labels of the frame as its class map;
- ``oracle+faults``: :class:`FaultySegmenter` around the oracle, drawing the injected faults
  (:mod:`trailnav.sim.faults`) on the labels; a frame the injector drops never reaches the
  pipeline (the driver asks :meth:`FaultySegmenter.begin_frame` first);
- ``model``: any segmenter of RGB images, e.g. the ONNX model, as on the robot.

The closed loop shows the oracle each rendered frame's labels before the pipeline segments the
frame; the image the pipeline is given is the rendered RGB, or a blank frame of the same size
when nothing asked for RGB (the oracle does not look at it).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError
from trailnav.sim.faults import FaultInjector
from trailnav.types import SegmentationResult

__all__ = ["FaultySegmenter", "OracleSegmenter"]


class OracleSegmenter:
    """Perfect perception: the class map is the rendered frame's ground-truth labels.

    Call :meth:`show` with each frame's labels before the pipeline segments it; each shown
    map is used once, so a frame the oracle was not shown fails (a FAULT command) instead of
    repeating an old view.
    """

    def __init__(self) -> None:
        self._labels: npt.NDArray[np.uint8] | None = None

    def show(self, labels: npt.NDArray[np.uint8]) -> None:
        """The labels of the frame the pipeline segments next."""
        self._labels = labels

    def segment(self, image: npt.NDArray[np.uint8]) -> SegmentationResult:
        """The labels last shown (no confidence: the oracle is certain)."""
        labels, self._labels = self._labels, None
        if labels is None:
            raise SimError("oracle segmenter: no labels were shown for this frame")
        return SegmentationResult(labels, None)


class FaultySegmenter:
    """``inner``'s class maps with injected faults (the ``oracle+faults`` perception).

    Args:
        inner: the segmenter whose class maps the faults are drawn on (the oracle).
        injector: draws the faults, deterministic given its generator.
    """

    def __init__(self, inner: OracleSegmenter, injector: FaultInjector) -> None:
        self.inner = inner
        self.injector = injector
        self.faults: tuple[str, ...] = ()  # of the current frame

    def show(self, labels: npt.NDArray[np.uint8]) -> None:
        """The labels of the frame the pipeline segments next (passed to the oracle)."""
        self.inner.show(labels)

    def begin_frame(self, t_s: float) -> bool:
        """Start the frame captured at ``t_s``; True when it is dropped (never segmented)."""
        dropped = self.injector.begin_frame(t_s)
        self.faults = ("drop",) if dropped else ()
        return dropped

    def segment(self, image: npt.NDArray[np.uint8]) -> SegmentationResult:
        """The inner class map with this frame's faults drawn on it."""
        seg = self.inner.segment(image)
        class_map, faults = self.injector.corrupt(seg.class_map)
        self.faults = tuple(faults)
        return SegmentationResult(class_map, seg.confidence)
