"""The shipped model files: they load without torch and segment a garden frame sensibly."""

import numpy as np
import pytest

from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path
from trailnav.segmentation.errors import ModelError
from trailnav.types import SKY, TRAVERSABLE


@pytest.mark.parametrize("precision", ["fp32", "int8"])
def test_bundled_model_segments_a_rendered_garden_frame(precision, garden_frames):
    seg = OnnxSegmenter(bundled_model_path(precision))
    labels_hit = []
    for img in garden_frames[:3]:
        res = seg.segment(img)
        cm = res.class_map
        h, w = cm.shape
        assert res.confidence is not None and res.confidence.shape == cm.shape
        # the robot stands on the trail: the bottom centre is trail, the top rows mostly sky
        labels_hit.append(np.mean(cm[int(0.85 * h) :, w // 3 : 2 * w // 3] == TRAVERSABLE))
        assert np.mean(cm[: max(1, h // 12)] == SKY) > 0.5
    assert min(labels_hit) > 0.9


def test_bundled_model_rejects_an_unknown_precision():
    with pytest.raises(ModelError, match="precision 'fp16'"):
        bundled_model_path("fp16")
