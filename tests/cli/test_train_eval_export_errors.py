"""User errors in train, eval and export: a message naming the argument or file, a non-zero code.

The data are two 64x48 images with hand-made labels (one set labelled, one all ignore) and an
untrained erfnet_pegasus_fast checkpoint, so that nothing here renders or trains for long.
"""

import json
import math

import numpy as np
import pytest
import torch
import yaml

from trailnav.cli.main import main
from trailnav.data import write_label, write_rgb
from trailnav.io.images import SinkError
from trailnav.segmentation import create_model
from trailnav.segmentation.backends import OnnxSegmenter
from trailnav.training.checkpoint import save_checkpoint
from trailnav.training.datasets import open_source
from trailnav.training.evaluate import evaluate
from trailnav.training.metrics import json_text

torch.set_num_threads(1)


def strict_json(path):
    """The file's JSON, refusing NaN and Infinity as a strict parser does."""

    def refuse(token):
        raise ValueError(f"{path}: {token} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("errors")
    rng = np.random.default_rng(0)
    for name, ignore in (("set", False), ("ignored", True)):
        for i in range(2):
            write_rgb(
                root / name / "images" / f"f{i}.png", rng.integers(0, 255, (48, 64, 3), np.uint8)
            )
            label = np.full((48, 64), 255 if ignore else 0, np.uint8)
            if not ignore:
                label[:16] = 2  # sky above, no untraversable
            write_label(root / name / "labels" / f"f{i}.png", label)
        (root / name / "mapping.yaml").write_text(
            "ids: {0: traversable, 1: untraversable, 2: sky, 255: ignore}\n"
        )
    torch.manual_seed(0)
    model = create_model("erfnet_pegasus_fast", num_classes=3, input_size=(48, 64))
    with torch.no_grad():  # never predicts untraversable, which the labels do not hold either
        model.output_conv.bias[1] = -1e4
    state = {"epoch": 0, "model_config": model.config.to_dict(), "model": model.state_dict()}
    save_checkpoint(state, root / "model.pt")
    (root / "a_file").write_text("not a folder")
    return root


def train_config(root, train="set", val="set"):
    def source(name, use):
        d = root / name
        return {
            "kind": "masks",
            "root": str(d / "images"),
            "annotations": str(d / "labels"),
            "mapping": str(d / "mapping.yaml"),
            "use": use,
        }

    cfg = {
        "model": "erfnet_pegasus_fast",
        "input_height_px": 48,
        "input_width_px": 64,
        "data": [source(train, "train"), source(val, "val")],
        "init": str(root / "model.pt"),  # keeps untraversable out of the predictions
        "epochs": 1,
        "batch_size": 2,
        "tensorboard": False,
        "device": "cpu",
    }
    path = root / f"train_{train}_{val}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


def run(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_exception_export_arguments(root, tmp_path, capsys):
    ckpt = str(root / "model.pt")
    code, _, err = run(
        ["export", "--checkpoint", ckpt, "--out", str(root / "a_file/x.onnx")], capsys
    )
    assert code == 1 and f"--out {root}/a_file/x.onnx: {root}/a_file is a file, not a folder" in err
    with pytest.raises(SystemExit) as exit_:
        main(
            [
                "export",
                "--checkpoint",
                ckpt,
                "--out",
                str(tmp_path / "m.onnx"),
                "--height",
                "100000",
            ]
        )
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --height: expected a multiple of 8 from 8 to 2048 pixels, got 100000" in err
    with pytest.raises(SystemExit) as exit_:
        main(["export", "--checkpoint", ckpt, "--out", str(tmp_path / "m.onnx"), "--width", "-8"])
    assert exit_.value.code == 2
    code, _, err = run(
        ["export", "--checkpoint", ckpt, "--out", str(tmp_path / "m.onnx"), "--int8",
         "--int8-out", "/proc/m_int8.onnx"],
        capsys,
    )  # fmt: skip
    assert code == 1 and "--int8-out /proc/m_int8.onnx: cannot create or write in /proc" in err
    assert not (tmp_path / "m.onnx").exists()  # refused before any work
    code, out, _ = run(
        ["export", "--checkpoint", ckpt, "--out", str(tmp_path / "m.onnx"), "--height", "96"],
        capsys,
    )
    assert code == 0 and OnnxSegmenter(tmp_path / "m.onnx").input_size == (96, 64)


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--json", "/proc/x"], "--json /proc/x: cannot create or write in /proc"),
        (["--overlay", "/proc/x.png"], "--overlay /proc/x.png: cannot create or write in /proc"),
        (["--overlay", "OUT/x.xyz"], "--overlay OUT/x.xyz: unknown extension '.xyz'; expected"),
        (["--json", "OUT"], "--json OUT: is a folder; expected a file name"),
    ],
)
def test_exception_eval_outputs(root, tmp_path, capsys, flags, message):
    flags = [f.replace("OUT", str(tmp_path)) for f in flags]
    argv = ["eval", "--checkpoint", str(root / "model.pt"), "--data", str(root / "set")]
    code, out, err = run([*argv, *flags], capsys)
    assert code == 1 and message.replace("OUT", str(tmp_path)) in err, err
    assert "wrote" not in out


@pytest.mark.parametrize("limit", ["-1", "0", "two"])
def test_exception_eval_limit(root, capsys, limit):
    argv = ["eval", "--checkpoint", str(root / "model.pt"), "--data", str(root / "set")]
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--limit", limit])
    assert exit_.value.code == 2
    assert "argument --limit: expected an integer >= 1" in capsys.readouterr().err


def test_eval_json_holds_null_not_nan(root, tmp_path, capsys):
    out = tmp_path / "eval.json"
    argv = ["eval", "--checkpoint", str(root / "model.pt"), "--data", str(root / "set")]
    code, text, _ = run([*argv, "--json", str(out), "--overlay", str(tmp_path / "o.png")], capsys)
    assert code == 0 and f"wrote {out}" in text
    assert "IoU untraversable  n/a (in neither labels nor predictions)" in text
    got = strict_json(out)
    assert got["iou"]["untraversable"] is None and got["mean_image_iou"]["untraversable"] is None
    assert 0 <= got["iou"]["sky"] <= 1 and got["pixels"] == 2 * 64 * 48


def test_exception_eval_with_every_label_ignored(root, tmp_path, capsys):
    out = tmp_path / "eval.json"
    argv = ["eval", "--checkpoint", str(root / "model.pt"), "--data", str(root / "ignored")]
    code, _, err = run([*argv, "--json", str(out)], capsys)
    assert code == 1
    assert "none of the 2 evaluated images has a labelled pixel" in err
    got = strict_json(out)
    assert got["pixels"] == 0 and got["miou"] is None and got["pixel_accuracy"] is None


def test_exception_evaluate_checks_the_overlay_write(root, tmp_path):
    """cv2.imwrite only returns False; evaluate raises instead of reporting success."""
    from trailnav.training.checkpoint import segmenter_from_checkpoint

    seg = segmenter_from_checkpoint(root / "model.pt")
    data = open_source_of(root / "set")
    with pytest.raises(SinkError, match=r"/proc/x\.png: OpenCV could not write"):
        evaluate(seg, data, overlay_path="/proc/x.png")
    with pytest.raises(SinkError, match=r"/proc/x\.json: cannot write the metrics"):
        evaluate(seg, data, json_path="/proc/x.json")


def open_source_of(folder):
    from trailnav.training.config import DataSourceConfig

    return open_source(
        DataSourceConfig(
            kind="masks",
            root=str(folder / "images"),
            annotations=str(folder / "labels"),
            mapping=str(folder / "mapping.yaml"),
        )
    )


def test_exception_train_outputs(root, tmp_path, capsys):
    cfg = train_config(root)
    code, _, err = run(["train", "--config", cfg, "--out", "/proc/x", "--quiet"], capsys)
    assert code == 1 and "--out /proc/x: cannot create or write in /proc/x" in err
    run_dir = str(root / "a_file" / "run")
    code, _, err = run(["train", "--config", cfg, "--out", run_dir, "--quiet"], capsys)
    assert code == 1 and f"{root}/a_file is a file, not a folder" in err
    argv = ["train", "--config", cfg, "--out", str(tmp_path / "run"), "--json", "/proc/t.json"]
    code, _, err = run([*argv, "--quiet"], capsys)
    assert code == 1 and "--json /proc/t.json: cannot create or write in /proc" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("train", "val", "message"),
    [
        ("ignored", "set", "epoch 1: none of the 2 training samples drawn has a labelled pixel"),
        ("set", "ignored", "validation: none of the validation images has a labelled pixel"),
    ],
)
def test_exception_train_with_every_label_ignored(root, tmp_path, capsys, train, val, message):
    argv = ["train", "--config", train_config(root, train, val), "--out", str(tmp_path / "run")]
    code, out, err = run([*argv, "--quiet", "--json", str(tmp_path / "t.json")], capsys)
    assert code == 1 and message in err, err
    assert "best.pt" not in out and not (tmp_path / "run" / "best.pt").exists()


def test_train_json_is_strict_and_names_only_written_checkpoints(root, tmp_path, capsys):
    run_dir = tmp_path / "run"
    argv = ["train", "--config", train_config(root), "--out", str(run_dir), "--quiet"]
    code, out, _ = run([*argv, "--json", str(tmp_path / "t.json")], capsys)
    assert code == 0
    summary = strict_json(tmp_path / "t.json")
    history = strict_json(run_dir / "history.json")
    assert summary["last"]["iou_untraversable"] is None  # not in the labels: null, not NaN
    assert history[0]["iou_untraversable"] is None and math.isfinite(history[0]["val_loss"])
    assert summary["best_checkpoint"] == str(run_dir / "best.pt")
    assert (run_dir / "best.pt").is_file() and f"{run_dir / 'best.pt'}" in out


def test_json_text_writes_null_for_every_non_finite_float():
    text = json_text({"a": [float("nan"), 1.5, (float("-inf"),)], "b": {"c": float("inf")}})
    assert json.loads(text) == {"a": [None, 1.5, [None]], "b": {"c": None}}
