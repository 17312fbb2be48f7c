"""The segmenter's features in the growth of a walk's labels."""

from __future__ import annotations

import cv2
import numpy as np
import onnx
import pytest

from helpers.walkbag import write_walk
from trailnav.adapt.features import ModelFeatures
from trailnav.adapt.labels import LabelConfig
from trailnav.adapt.walk import WalkConfig, label_walk, walk_camera
from trailnav.cli.main import main
from trailnav.config import CameraConfig
from trailnav.errors import ConfigError
from trailnav.io.walk import read_walk
from trailnav.segmentation.backends import load_segmenter
from trailnav.segmentation.errors import ModelError
from trailnav.sim.config import SceneConfig


@pytest.fixture(scope="module")
def heldout_walk(tmp_path_factory):
    """A walk on the heldout photographic look, its trail close in colour to the grass."""
    scene = SceneConfig(look="photo", assets="heldout")
    return write_walk(tmp_path_factory.mktemp("walk") / "walk", seed=500, scene=scene)


def test_smoke_features_of_the_bundled_model(heldout_walk):
    frame = next(read_walk(heldout_walk.bag).images()).image
    seg, feats = ModelFeatures().run(frame, 1.5)
    ref = load_segmenter("").segment(frame, 1.5)
    assert np.array_equal(seg.class_map, ref.class_map)  # the same segmenter
    assert seg.stamp_s == 1.5
    h, w = frame.shape[:2]
    assert feats.shape[:2] == (h // 4, w // 4) and feats.shape[2] >= 16
    assert np.linalg.norm(feats, axis=2) == pytest.approx(1.0, abs=1e-4)


def test_exception_a_model_without_a_classifier_convolution(tmp_path):
    x = onnx.helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [1, 3, 4, 4])
    y = onnx.helper.make_tensor_value_info("y", onnx.TensorProto.FLOAT, [1, 3, 4, 4])
    graph = onnx.helper.make_graph([onnx.helper.make_node("Relu", ["x"], ["y"])], "g", [x], [y])
    path = tmp_path / "relu.onnx"
    onnx.save(onnx.helper.make_model(graph), str(path))
    with pytest.raises(ModelError, match=r"relu\.onnx: no convolution feeds the output 'y'"):
        ModelFeatures(path)


class _OracleFeatures(ModelFeatures):
    """The bundled model's class map with features that are the simulator's exact classes."""

    def __init__(self, labels: dict[int, np.ndarray]) -> None:
        super().__init__()
        self.labels = labels
        self.stamps = np.array(sorted(labels))

    def run(self, image, stamp_s=0.0):
        seg, _ = super().run(image, stamp_s)
        exact = self.labels[int(self.stamps[np.argmin(np.abs(self.stamps - stamp_s * 1e9))])]
        onehot = (exact[..., None] == np.arange(3)).astype(np.float32)
        return seg, onehot


def _trail_scores(walk, model, labels, edge_px=6):
    """Traversable labels on the exact trail, and more than ``edge_px`` off it (the growth
    into other ground, not a superpixel's ragged edge), as shares of the trail."""
    bag = read_walk(walk.bag)
    camera, _ = walk_camera(bag, CameraConfig(), 0.0)
    stamps = np.array(sorted(walk.labels))
    inside = outside = trail = 0
    kernel = np.ones((2 * edge_px + 1,) * 2, np.uint8)

    def keep(_i, stamp_s, labels):
        nonlocal inside, outside, trail
        exact = walk.labels[int(stamps[np.argmin(np.abs(stamps - stamp_s * 1e9))])]
        near = cv2.dilate((exact == 0).astype(np.uint8), kernel).astype(bool)
        inside += ((labels == 0) & (exact == 0)).sum()
        outside += ((labels == 0) & ~near).sum()
        trail += (exact == 0).sum()

    cfg = WalkConfig(labels=labels)
    out = walk.bag.parent / f"out-{type(model).__name__}-{hash(labels)}"
    label_walk(bag, camera, model, out, cfg, progress=False, on_frame=keep)
    return inside / trail, outside / trail


def test_features_that_tell_trail_from_ground_stop_the_growth_at_its_edge(heldout_walk):
    """With a colour test that lets almost anything join, features that know the trail keep
    the growth off the ground beside it, and do not hold it back on the trail; ratio 0 ignores
    them."""
    oracle = _OracleFeatures(heldout_walk.labels)
    loose = {"grow_distance": 40.0, "trail_ratio": 5.0}
    recall_colour, false_colour = _trail_scores(
        heldout_walk, oracle, LabelConfig(feature_ratio=0.0, **loose)
    )
    recall, false = _trail_scores(heldout_walk, oracle, LabelConfig(feature_ratio=1.0, **loose))
    assert false_colour > 0.03, false_colour  # colour alone lets growth off the trail
    assert false <= 0.6 * false_colour, (false, false_colour)
    assert recall >= 0.95 * recall_colour, (recall, recall_colour)


def test_the_bundled_models_features_keep_the_labels_on_the_trail(heldout_walk):
    recall, false = _trail_scores(heldout_walk, ModelFeatures(), LabelConfig())
    assert recall >= 0.8, recall
    assert false <= 0.05, false


def test_exception_feature_ratio_out_of_range(heldout_walk, tmp_path, capsys):
    with pytest.raises(ConfigError, match="feature_ratio"):
        LabelConfig(feature_ratio=-0.5)
    argv = ["adapt", "--bag", str(heldout_walk.bag), "--out", str(tmp_path), "--labels-only"]
    with pytest.raises(SystemExit):
        main([*argv, "--feature-ratio", "11"])
    assert "--feature-ratio" in capsys.readouterr().err
