"""The runtime backends refuse what they cannot trust: non-finite logits, foreign class lists."""

from __future__ import annotations

import logging

import numpy as np
import pytest

pytest.importorskip("onnxruntime")

from helpers.onnxtools import conv_model
from trailnav.navigation.pipeline import NavigationPipeline
from trailnav.segmentation.backends import OnnxSegmenter
from trailnav.segmentation.errors import ModelError
from trailnav.types import SKY, TRAVERSABLE, CommandStatus, Frame

EYE = np.eye(3, dtype=np.float32)  # logits = the RGB channels: a red pixel is channel 0


def red(h: int = 48, w: int = 64) -> np.ndarray:
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = 200
    return img


def test_nan_logits_give_a_fault_and_zero_command_every_frame(tmp_path) -> None:
    seg = OnnxSegmenter(conv_model(tmp_path / "nan.onnx", np.full((3, 3), np.nan)))
    with pytest.raises(ModelError, match="not finite"):
        seg.segment(red())
    pipe = NavigationPipeline(seg)
    for i in range(4):
        cmd = pipe.step(Frame(red(), 0.25 * i, i)).command
        assert cmd.status is CommandStatus.FAULT
        assert (cmd.vx, cmd.vy, cmd.yaw_rate) == (0.0, 0.0, 0.0)
        assert "not finite" in cmd.reason


def test_inf_logits_are_refused_too(tmp_path) -> None:
    w = EYE.copy()
    w[0, 0] = np.inf
    seg = OnnxSegmenter(conv_model(tmp_path / "inf.onnx", w))
    with pytest.raises(ModelError, match="not finite"):
        seg.segment(red())


def test_declared_class_order_is_mapped_to_trailnav_ids(tmp_path, caplog) -> None:
    plain = OnnxSegmenter(conv_model(tmp_path / "a.onnx", EYE))
    assert (plain.segment(red()).class_map == TRAVERSABLE).all()
    with caplog.at_level(logging.INFO, logger="trailnav.segmentation.backends"):
        swapped = OnnxSegmenter(
            conv_model(tmp_path / "b.onnx", EYE, ["sky", "untraversable", "traversable"])
        )
    assert "mapped" in caplog.text and "b.onnx" in caplog.text
    # Channel 0 (red) is the model's sky: trailnav's id 2.
    res = swapped.segment(red())
    assert (res.class_map == SKY).all()
    assert swapped.class_names == ("traversable", "untraversable", "sky")


@pytest.mark.parametrize(
    "names",
    [
        ["traversable", "untraversable", "sky", "car", "person"],
        ["road", "grass", "sky"],
        ["traversable", "traversable", "sky"],
    ],
)
def test_foreign_class_lists_are_refused_at_load(tmp_path, names) -> None:
    w = np.ones((len(names), 3), np.float32)
    path = conv_model(tmp_path / "m.onnx", w, names)
    with pytest.raises(ModelError, match="are not trailnav's") as err:
        OnnxSegmenter(path)
    assert "m.onnx" in str(err.value)


@pytest.mark.parametrize("size", [[0, 32], [24, 0], [-24, 32]])
def test_non_positive_input_size_is_refused_at_load(tmp_path, size) -> None:
    path = conv_model(tmp_path / "z.onnx", EYE, meta_input_size=size)
    with pytest.raises(ModelError, match=r"input_size -?\d+x-?\d+ \(height x width\)"):
        OnnxSegmenter(path)
