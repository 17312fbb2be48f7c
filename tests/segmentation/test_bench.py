import json

import numpy as np
import pytest
import torch

from trailnav.bench.segment import bench_segment
from trailnav.cli.main import main
from trailnav.errors import ConfigError

torch.set_num_threads(1)


def test_bench_segment_entries():
    res = bench_segment(
        models=("erfnet_pegasus_fast",),
        sizes=((64, 48),),
        frames=2,
        threads=1,
        calibration_frames=2,
        log=None,
    )
    by = {r["name"]: r for r in res}
    assert by["threads"]["value"] == 1
    for model in ("erfnet", "erfnet_pegasus_fast"):  # the baseline is always measured
        for backend in ("onnx_fp32", "onnx_int8", "torch"):
            fps = by[f"segment_{model}_{backend}_64x48"]
            assert fps["unit"] == "frames/s" and fps["value"] > 0
            assert by[f"ratio_{model}_{backend}_64x48"]["unit"] == "x"
    assert by["ratio_erfnet_onnx_fp32_64x48"]["value"] == 1.0
    assert all(set(r) == {"name", "value", "unit"} for r in res)


def test_bench_segment_baseline_backends_and_images():
    """Another model as the baseline, int8 alone, calibrated on given images of any size."""
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 256, (60, 90, 3), dtype=np.uint8) for _ in range(3)]
    res = bench_segment(
        models=("erfnet_pegasus_lite",),
        sizes=((64, 48),),
        frames=1,
        threads=1,
        calibration_frames=2,
        backends=("onnx_int8",),
        baseline="erfnet_pegasus_fast",
        images=images,
        log=None,
    )
    names = {r["name"] for r in res if r["name"].startswith("segment_")}
    assert names == {
        "segment_erfnet_pegasus_fast_onnx_fp32_64x48",  # the baseline's fp32 is always timed
        "segment_erfnet_pegasus_fast_onnx_int8_64x48",
        "segment_erfnet_pegasus_lite_onnx_int8_64x48",
    }
    by = {r["name"]: r["value"] for r in res}
    assert by["ratio_erfnet_pegasus_fast_onnx_fp32_64x48"] == 1.0


def test_exception():
    with pytest.raises(ConfigError, match=r"backends: \['tensorrt'\] are not among"):
        bench_segment(models=(), backends=("tensorrt",), log=None)
    with pytest.raises(ConfigError, match="images: expected a timed frame"):
        bench_segment(models=(), images=[np.zeros((8, 8, 3), np.uint8)], log=None)


def test_bench_cli_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert (
        main(
            [
                "bench",
                "segment",
                "--models",
                "erfnet",
                "--sizes",
                "64x48",
                "--frames",
                "1",
                "--threads",
                "1",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    data = json.loads(out.read_text())
    assert any(r["name"] == "segment_erfnet_onnx_int8_64x48" for r in data["results"])
    assert "intra-op threads" in capsys.readouterr().out
