"""End to end on tiny generated data: generate -> train -> eval -> export (+int8) -> eval."""

import json

import numpy as np
import pytest
import torch
import yaml

from trailnav.cli.main import main
from trailnav.segmentation.backends import OnnxSegmenter

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e")
    common = ["--width", "64", "--height", "48", "--frames-per-scene", "4", "--quiet"]
    assert (
        main(
            [
                "generate",
                "--domain",
                "garden",
                "--n",
                "4",
                "--out",
                str(root / "garden"),
                "--negative-boxes",
                *common,
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "generate",
                "--domain",
                "city",
                "--n",
                "2",
                "--out",
                str(root / "city"),
                "--seed",
                "1",
                *common,
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "generate",
                "--domain",
                "garden",
                "--n",
                "2",
                "--out",
                str(root / "val"),
                "--seed",
                "9",
                *common,
            ]
        )
        == 0
    )
    cfg = {
        "model": "erfnet_pegasus_fast",
        "input_height_px": 48,
        "input_width_px": 64,
        "data": [
            {
                "kind": "voc",
                "root": "garden/images",
                "annotations": "garden/annotations",
                "weight": 2.0,
            },
            {"kind": "cityscapes", "root": "city", "split": "train", "weight": 1.0},
            {
                "kind": "masks",
                "root": "val/images",
                "annotations": "val/labels",
                "mapping": "val/mapping.yaml",
                "use": "val",
            },
        ],
        "epochs": 1,
        "batch_size": 2,
        "tensorboard": False,
        "device": "cpu",
    }
    (root / "tiny.yaml").write_text(yaml.safe_dump(cfg))
    return root


def test_train_eval_export(data, tmp_path, capsys):
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--config",
                str(data / "tiny.yaml"),
                "--out",
                str(run),
                "--data-root",
                str(data),
                "--quiet",
                "--json",
                str(tmp_path / "t.json"),
            ]
        )
        == 0
    )
    assert (run / "last.pt").is_file() and (run / "config.yaml").is_file()
    assert json.loads((tmp_path / "t.json").read_text())["epochs_run"] == 1
    # resume: nothing left to do at epochs=1, but it loads and returns cleanly
    assert (
        main(
            [
                "train",
                "--config",
                str(data / "tiny.yaml"),
                "--out",
                str(run),
                "--data-root",
                str(data),
                "--quiet",
                "--resume",
            ]
        )
        == 0
    )

    ej = tmp_path / "eval.json"
    ov = tmp_path / "overlay.png"
    assert (
        main(
            [
                "eval",
                "--checkpoint",
                str(run / "last.pt"),
                "--data",
                str(data / "val"),
                "--json",
                str(ej),
                "--overlay",
                str(ov),
            ]
        )
        == 0
    )
    res = json.loads(ej.read_text())
    assert res["images"] == 2 and 0.0 <= res["pixel_accuracy"] <= 1.0
    assert set(res["iou"]) == {"traversable", "untraversable", "sky"}
    assert res["pixels"] == 2 * 64 * 48  # full labels: every pixel counts
    import cv2

    grid = cv2.imread(str(ov))
    assert grid is not None and grid.shape[0] > 48 and grid.shape[1] > 3 * 64

    # box labels of the same kind of data: only the labelled pixels count
    eb = tmp_path / "eval_boxes.json"
    assert (
        main(
            [
                "eval",
                "--checkpoint",
                str(run / "last.pt"),
                "--data",
                str(data / "garden"),
                "--labels",
                "boxes",
                "--json",
                str(eb),
            ]
        )
        == 0
    )
    assert 0 < json.loads(eb.read_text())["pixels"] < 4 * 64 * 48

    onnx = tmp_path / "m.onnx"
    assert (
        main(
            [
                "export",
                "--checkpoint",
                str(run / "last.pt"),
                "--out",
                str(onnx),
                "--int8",
                "--calibration",
                str(data / "garden"),
                "--calibration-frames",
                "3",
            ]
        )
        == 0
    )
    int8 = tmp_path / "m_int8.onnx"
    seg = OnnxSegmenter(int8)
    assert seg.info.precision == "int8" and seg.input_size == (48, 64)
    out = seg.segment(np.zeros((48, 64, 3), np.uint8))
    assert out.class_map.shape == (48, 64)
    e8 = tmp_path / "e8.json"
    assert (
        main(["eval", "--model", str(int8), "--data", str(data / "city"), "--json", str(e8)]) == 0
    )
    assert json.loads(e8.read_text())["images"] == 2
    text = capsys.readouterr().out
    assert "mIoU" in text and "static int8" in text


def test_export_other_size(data, tmp_path):
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--config",
                str(data / "tiny.yaml"),
                "--out",
                str(run),
                "--data-root",
                str(data),
                "--quiet",
            ]
        )
        == 0
    )
    out = tmp_path / "big.onnx"
    assert (
        main(
            [
                "export",
                "--checkpoint",
                str(run / "best.pt"),
                "--out",
                str(out),
                "--height",
                "96",
                "--width",
                "128",
            ]
        )
        == 0
    )
    assert OnnxSegmenter(out).input_size == (96, 128)


def test_exception(data, tmp_path, capsys):
    assert main(["train", "--config", "no_such_preset"]) == 1
    assert "presets are" in capsys.readouterr().err
    assert (
        main(["eval", "--model", str(tmp_path / "missing.onnx"), "--data", str(data / "val")]) == 1
    )
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x08\x01garbage")
    assert main(["eval", "--model", str(bad), "--data", str(data / "val")]) == 1
    assert "bad.onnx" in capsys.readouterr().err
    assert main(["eval", "--model", str(bad), "--data", str(tmp_path)]) == 1
    assert "cannot tell the dataset format" in capsys.readouterr().err


def test_presets_load():
    from trailnav.cli.train import resolve_config_path
    from trailnav.config import load_yaml
    from trailnav.training import TrainConfig

    cfg = load_yaml(TrainConfig, resolve_config_path("bundled"))
    assert (cfg.input_height_px, cfg.input_width_px) == (240, 320)
    assert cfg.model == "efficientnet_lite0_fpn" and cfg.pretrained
    train = [d for d in cfg.data if d.use == "train"]
    real = sum(d.weight for d in train if "camvid" in d.root or "views" in d.root)
    garden = sum(d.weight for d in train) - real
    assert 1.8 <= garden / real <= 2.5  # about the paper's 2 : 1 (the panorama views are real)
    assert cfg.augment.grayscale_p > 0 and cfg.augment.channel_gain > 0
    assert any(d.use == "val" and d.mapping == "camvid" for d in cfg.data)  # real held-out
    sim = load_yaml(TrainConfig, resolve_config_path("sim"))
    assert sim.model == "erfnet_pegasus_lite" and not sim.pretrained
    assert [d.weight for d in sim.data if d.use == "train"] == [2.0, 1.0]  # garden : city


def test_skip_bad_reports_and_skips_an_undecodable_image(data, tmp_path, capsys):
    import shutil

    from trailnav.segmentation.backends import bundled_model_path

    val = tmp_path / "val"
    shutil.copytree(data / "val", val)
    broken = sorted((val / "images").iterdir())[0]
    broken.write_bytes(b"not an image")
    model = str(bundled_model_path("fp32"))
    assert main(["eval", "--model", model, "--data", str(val)]) == 1
    err = capsys.readouterr().err
    assert broken.name in err  # the error names the file
    out_json = tmp_path / "eval.json"
    assert (
        main(["eval", "--model", model, "--data", str(val), "--skip-bad", "--json", str(out_json)])
        == 0
    )
    assert f"skipped 1 bad item(s): {broken}" in capsys.readouterr().out
    got = json.loads(out_json.read_text())
    assert got["images"] == 1 and [s["name"] for s in got["skipped"]] == [str(broken)]

    # Training: the same with --skip-bad, which sets skip_bad on every source.
    garden = tmp_path / "garden"
    shutil.copytree(data / "garden", garden)
    broken = sorted((garden / "images").iterdir())[0]
    broken.write_bytes(b"not an image")
    cfg = yaml.safe_load((data / "tiny.yaml").read_text())
    cfg["data"][0]["root"] = str(garden / "images")
    cfg["data"][0]["annotations"] = str(garden / "annotations")
    for src in cfg["data"][1:]:
        src["root"] = str(data / src["root"])
        if src.get("annotations"):
            src["annotations"] = str(data / src["annotations"])
        if src.get("mapping"):
            src["mapping"] = str(data / src["mapping"])
    (tmp_path / "cfg.yaml").write_text(yaml.safe_dump(cfg))
    args = ["train", "--config", str(tmp_path / "cfg.yaml"), "--out", str(tmp_path / "run")]
    args += ["--samples-per-epoch", "4", "--quiet"]
    assert main(args) == 1
    assert broken.name in capsys.readouterr().err
    assert main([*args, "--skip-bad"]) == 0
    assert (tmp_path / "run" / "last.pt").is_file()


def test_site_preset_opens_the_layout_its_header_describes(data, tmp_path, camvid_root):
    """``--config site`` with --data-root: your boxes in site/, sim/photo/, camvid/."""
    from trailnav.cli.train import resolve_config_path
    from trailnav.config import load_yaml
    from trailnav.training import TrainConfig
    from trailnav.training.datasets import build_datasets

    for sub in ("site", "sim/photo"):
        (tmp_path / sub).mkdir(parents=True)
        (tmp_path / sub / "images").symlink_to(data / "garden" / "images")
        (tmp_path / sub / "annotations").symlink_to(data / "garden" / "annotations")
    (tmp_path / "camvid").symlink_to(camvid_root)
    cfg = load_yaml(TrainConfig, resolve_config_path("site"))
    assert cfg.init == "bundled" and cfg.model == "efficientnet_lite0_fpn"
    assert [(d.kind, d.weight) for d in cfg.data] == [("voc", 2.0), ("voc", 0.5), ("masks", 0.5)]
    train_set, val_set = build_datasets(cfg, tmp_path)
    assert val_set is None
    assert len(train_set) == 4 + 4 + 367  # four photos, four sim frames, CamVid train
