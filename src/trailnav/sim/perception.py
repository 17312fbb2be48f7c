"""The simulator's perception modes as segmenters of :class:`NavigationPipeline`.

- ``oracle``: :class:`OracleSegmenter`. The simulator's camera
  (:class:`~trailnav.sim.source.SimCamera`) shows it the frame's ground truth: the image of an
  oracle frame is its rendered labels in the paper's colours (:func:`label_image`), and the
  oracle reads them back exactly (:func:`labels_of`). The labels thus reach it through the
  frame, as an image reaches a model, and a frame it cannot read fails (a FAULT command).
- ``oracle+faults``: :class:`FaultySegmenter` around the oracle, drawing the injected faults
  (:mod:`trailnav.sim.faults`) on those labels; a frame the injector drops never reaches the
  pipeline (the camera does not deliver it, as a camera hiccup on the robot).
- ``model``: any segmenter of RGB images, e.g. the ONNX model, as on the robot.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from trailnav.errors import SimError
from trailnav.sim.faults import FaultInjector
from trailnav.types import CLASS_COLORS_RGB, IGNORE, SegmentationResult

__all__ = ["FaultySegmenter", "OracleSegmenter", "label_image", "labels_of"]

# Class id -> the paper's colour (ignore and unknown ids: black), and back: the colours differ
# in their green channel, which alone names the class (254: not a label colour).
_TO_COLOUR = np.zeros((256, 3), np.uint8)
_FROM_GREEN = np.full(256, 254, np.uint8)
for _k, _c in enumerate(CLASS_COLORS_RGB):
    _TO_COLOUR[_k] = _c
    _FROM_GREEN[_c[1]] = _k
_FROM_GREEN[0] = IGNORE


def label_image(labels: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """A class map (H, W) as the RGB (H, W, 3) image the oracle camera shows: the paper's colours.

    >>> labels = np.array([[0, 1], [2, 255]], np.uint8)
    >>> bool((labels_of(label_image(labels)) == labels).all())
    True
    """
    return _TO_COLOUR[labels]


def labels_of(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """The class map a :func:`label_image` shows, exactly.

    Raises:
        SimError: ``image`` is not a label image (a camera image given to the oracle).
    """
    labels = _FROM_GREEN[image[..., 1]]
    if not np.array_equal(_TO_COLOUR[labels], image):
        raise SimError(
            "oracle segmenter: the frame is not a label image (the paper's class colours); "
            "the oracle reads the ground truth the simulator's camera shows, not a camera image"
        )
    return labels


class OracleSegmenter:
    """Perfect perception: the class map is the ground truth the frame's label image shows."""

    def segment(self, image: npt.NDArray[np.uint8]) -> SegmentationResult:
        """The frame's labels (no confidence: the oracle is certain)."""
        return SegmentationResult(labels_of(image), None)


class FaultySegmenter:
    """``inner``'s class maps with injected faults (the ``oracle+faults`` perception).

    Args:
        inner: the segmenter whose class maps the faults are drawn on (the oracle).
        injector: draws the faults, deterministic given its generator; the camera starts each
            frame on it (:meth:`FaultInjector.begin_frame`, which also drops frames).
    """

    def __init__(self, inner: OracleSegmenter, injector: FaultInjector) -> None:
        self.inner = inner
        self.injector = injector
        self.faults: tuple[str, ...] = ()  # of the frame segmented last

    def segment(self, image: npt.NDArray[np.uint8]) -> SegmentationResult:
        """The inner class map with this frame's faults drawn on it."""
        seg = self.inner.segment(image)
        class_map, faults = self.injector.corrupt(seg.class_map)
        self.faults = tuple(faults)
        return SegmentationResult(class_map, seg.confidence)
