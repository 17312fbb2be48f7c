import numpy as np
import pytest
import torch

from trailnav.segmentation import ModelError, create_model
from trailnav.segmentation.backends import OnnxSegmenter, TorchSegmenter
from trailnav.segmentation.export import export_onnx, quantize_int8
from trailnav.types import CLASS_NAMES

torch.set_num_threads(1)
H, W = 48, 64


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("onnx")
    torch.manual_seed(0)
    model = create_model("erfnet_pegasus_fast", input_size=(H, W)).eval()
    rep = export_onnx(model, d / "m.onnx")
    return model, rep, d


def _frames(n, seed=0, h=H, w=W):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(n)]


def test_export_parity_and_metadata(exported):
    model, rep, _ = exported
    assert rep.max_abs_diff < 1e-4 and rep.argmax_agreement == 1.0
    seg = OnnxSegmenter(rep.path)
    assert seg.class_names == CLASS_NAMES
    assert seg.input_size == (H, W)
    assert seg.info.model_name == "erfnet_pegasus_fast" and seg.info.precision == "fp32"
    ref = TorchSegmenter(model)
    img = _frames(1, 5)[0]
    a, b = seg.segment(img), ref.segment(img)
    np.testing.assert_array_equal(a.class_map, b.class_map)
    np.testing.assert_allclose(a.confidence, b.confidence, atol=1e-5)


def test_segment_any_size(exported):
    seg = OnnxSegmenter(exported[1].path)
    res = seg.segment(_frames(1, h=100, w=130)[0], stamp_s=2.5)
    assert res.class_map.shape == (100, 130) and res.class_map.dtype == np.uint8
    assert res.confidence.shape == (100, 130) and res.confidence.dtype == np.float32
    assert res.confidence.min() >= 1 / 3 - 1e-6 and res.confidence.max() <= 1.0
    assert set(np.unique(res.class_map)) <= {0, 1, 2}
    assert res.stamp_s == 2.5


def test_static_int8(exported):
    _, rep, d = exported
    q = quantize_int8(rep.path, d / "q.onnx", _frames(4, 1))
    assert q.argmax_agreement > 0.9
    assert q.size_bytes < rep.size_bytes / 2
    seg = OnnxSegmenter(q.path)
    assert seg.info.precision == "int8" and seg.class_names == CLASS_NAMES
    import onnx

    ops = {n.op_type for n in onnx.load(str(q.path)).graph.node}
    assert "QuantizeLinear" in ops and "DequantizeLinear" in ops  # static QDQ
    assert "DynamicQuantizeLinear" not in ops


def test_exception(exported, tmp_path):
    _, rep, _ = exported
    with pytest.raises(ModelError, match=r"nope\.onnx: ONNX model file not found"):
        OnnxSegmenter(tmp_path / "nope.onnx")
    trunc = tmp_path / "trunc.onnx"
    trunc.write_bytes(rep.path.read_bytes()[:5000])
    with pytest.raises(ModelError, match=r"trunc\.onnx: cannot load as an ONNX model"):
        OnnxSegmenter(trunc)
    # another program's model: a valid ONNX file without trailnav metadata
    other = tmp_path / "other.onnx"
    with pytest.warns(DeprecationWarning):
        torch.onnx.export(
            torch.nn.Conv2d(3, 2, 1), (torch.zeros(1, 3, 8, 8),), str(other), dynamo=False
        )
    with pytest.raises(ModelError, match=r"other\.onnx: no trailnav metadata"):
        OnnxSegmenter(other)
    seg = OnnxSegmenter(rep.path)
    with pytest.raises(ModelError, match="RGB uint8"):
        seg.segment(np.zeros((H, W), np.uint8))
    with pytest.raises(ModelError, match="not available"):
        OnnxSegmenter(rep.path, providers=["NoSuchExecutionProvider"])
    with pytest.raises(ModelError, match="calibration_frames is empty"):
        quantize_int8(rep.path, tmp_path / "q.onnx", [])
