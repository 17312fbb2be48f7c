import json

import numpy as np
import pytest
import torch
import yaml

from trailnav.config import from_dict, load_yaml
from trailnav.data import write_label, write_rgb
from trailnav.errors import ConfigError
from trailnav.segmentation import ModelError
from trailnav.training import (
    DataSourceConfig,
    TrainConfig,
    default_config,
    evaluate_checkpoint,
    load_checkpoint,
    paper_config,
    train,
)
from trailnav.training.datasets import build_datasets, open_source
from trailnav.training.loop import _improved
from trailnav.types import IGNORE

torch.set_num_threads(1)


def test_resume_is_exact(tiny_data, tmp_path, make_cfg):
    cfg = make_cfg(tiny_data, tensorboard=True)
    a = train(cfg, tmp_path / "a")
    first = train(cfg, tmp_path / "b", stop_after_epochs=1)
    assert first["epochs_run"] == 1
    b = train(cfg, tmp_path / "b", resume=True)
    assert a["epochs_run"] == a["epochs_total"] == b["epochs_total"] == 2
    assert b["epochs_run"] == 1  # only what ran in this call
    sa = load_checkpoint(tmp_path / "a/last.pt")
    sb = load_checkpoint(tmp_path / "b/last.pt")
    for k, v in sa["model"].items():
        assert torch.equal(v, sb["model"][k]), k
    assert json.dumps(sa["history"]) == json.dumps(sb["history"])  # NaN-safe
    # what a run leaves behind
    run = tmp_path / "a"
    for name in ("config.yaml", "history.json", "loss.png", "last.pt", "best.pt"):
        assert (run / name).is_file(), name
    assert any((run / "tensorboard").iterdir())
    hist = json.loads((run / "history.json").read_text())
    assert [h["epoch"] for h in hist] == [1, 2]
    assert {"train_loss", "val_loss", "miou", "iou_traversable", "lr"} <= set(hist[0])
    resolved = yaml.safe_load((run / "config.yaml").read_text())
    assert from_dict(TrainConfig, resolved).model == "erfnet_pegasus_fast"


def test_evaluate_checkpoint(tiny_data, tmp_path, make_cfg):
    train(make_cfg(tiny_data, epochs=1), tmp_path)
    ds = open_source(DataSourceConfig(kind="cityscapes", root=str(tiny_data / "city")))
    res = evaluate_checkpoint(tmp_path / "last.pt", ds, json_path=tmp_path / "eval.json")
    assert res.images == 2 and 0.0 <= res.metrics.pixel_accuracy <= 1.0
    assert json.loads((tmp_path / "eval.json").read_text())["images"] == 2


def test_datasets_split_and_weights(tiny_data, make_cfg):
    train_set, val_set = build_datasets(make_cfg(tiny_data))
    assert val_set is not None and len(val_set) == 1
    assert val_set.item_name(0).endswith("g000.png")  # the paper's "first N images"
    assert len(train_set) == 3 + 2
    p = train_set.sample_weights()
    assert p[:3].sum() == pytest.approx(2 / 3)


def test_configs():
    from pathlib import Path

    import trailnav.training as tr

    folder = Path(tr.__file__).parent / "configs"
    paper = load_yaml(TrainConfig, folder / "paper.yaml")
    assert paper.lr == 1e-5 and paper.batch_size == 8 and paper.epochs == 150
    assert paper.early_stopping_patience > 0
    assert (paper.input_height_px, paper.input_width_px) == (480, 640)
    assert paper.data[0].weight == 2.0 and paper.data[0].val_first == 100
    assert paper_config().lr == 1e-5
    assert load_yaml(TrainConfig, folder / "default.yaml").lr == default_config().lr
    site = load_yaml(TrainConfig, folder / "site.yaml")
    assert site.init == "bundled" and site.lr < 1e-3  # fine-tunes the bundled model
    for preset in folder.glob("*.yaml"):  # every preset the CLI lists loads
        load_yaml(TrainConfig, preset)
    with pytest.raises(ConfigError, match="unknown key"):
        from_dict(TrainConfig, {"learning_rate": 1e-3})


def test_improved():
    assert _improved("val_loss", 1.0, None)
    assert _improved("val_loss", 0.5, 1.0) and not _improved("val_loss", 1.0, 1.0)
    assert _improved("miou", 0.6, 0.5) and not _improved("miou", float("nan"), 0.5)


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_exception(tmp_path):
    with pytest.raises(ModelError, match="last.pt: checkpoint not found"):
        load_checkpoint(tmp_path / "last.pt")
    (tmp_path / "bad.pt").write_bytes(b"\x80\x04not a checkpoint")
    with pytest.raises(ModelError, match=r"bad\.pt: cannot read checkpoint"):
        load_checkpoint(tmp_path / "bad.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(ModelError, match="not a trailnav checkpoint"):
        load_checkpoint(tmp_path / "other.pt")


class _Payload:
    """An arbitrary class: unpickling it would run code of the file's choosing."""

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (print, ("unpickled!",))


def test_checkpoints_load_with_weights_only(tmp_path, capsys):
    """A checkpoint carrying a pickled object is refused, not executed."""
    from trailnav.training.checkpoint import CHECKPOINT_FORMAT

    path = tmp_path / "evil.pt"
    torch.save({"format": CHECKPOINT_FORMAT, "model": _Payload()}, path)
    with pytest.raises(ModelError, match=r"evil\.pt: cannot read checkpoint"):
        load_checkpoint(path)
    assert "unpickled!" not in capsys.readouterr().out


def test_early_stopping_ends_the_run(tiny_data, tmp_path, make_cfg):
    """Patience 1: the run ends one epoch after its best, before the 8 epochs it was given.

    With a learning rate of zero the weights never change (only the batch-norm statistics
    drift), so the validation mIoU stops improving within a few epochs.
    """
    cfg = make_cfg(tiny_data, epochs=8, lr=0.0, early_stopping_patience=1, samples_per_epoch=2)
    summary = train(cfg, tmp_path)
    assert summary["stopped_early"] and summary["epochs_run"] < 8
    assert summary["epochs_run"] == summary["best_epoch"] + 1
    hist = json.loads((tmp_path / "history.json").read_text())
    assert len(hist) == summary["epochs_run"]


class Killed(BaseException):
    """Stands in for SIGKILL inside the training process."""


def test_a_run_killed_between_checkpoint_writes_resumes_consistently(
    tiny_data, tmp_path, make_cfg, monkeypatch
):
    """Killed right after the first checkpoint write of epoch 2: whichever file that was, the
    resumed run's summary names the epoch best.pt holds, a killed write's temporary file is
    removed, and the summary counts only the epochs run after the resume."""
    import trailnav.training.loop as loop

    cfg = make_cfg(tiny_data, epochs=3)
    out = tmp_path / "run"
    real_save = loop.save_checkpoint

    def save_then_die(state, path):  # type: ignore[no-untyped-def]
        real_save(state, path)
        if state["epoch"] == 1:
            raise Killed

    monkeypatch.setattr(loop, "save_checkpoint", save_then_die)
    monkeypatch.setattr(loop, "_improved", lambda metric, value, best: True)  # every epoch best
    with pytest.raises(Killed):
        train(cfg, out)
    (out / ".last.pt.k1ll3d.tmp").write_bytes(b"half a checkpoint")  # as mkstemp names it
    monkeypatch.setattr(loop, "save_checkpoint", real_save)
    monkeypatch.setattr(loop, "_improved", lambda metric, value, best: best is None)
    summary = train(cfg, out, resume=True)
    best = load_checkpoint(out / "best.pt")
    assert summary["best_epoch"] == best["epoch"] + 1
    assert best["early_stopping"]["best_epoch"] == summary["best_epoch"]
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))
    done_before = summary["epochs_total"] - summary["epochs_run"]
    assert summary["epochs_total"] == 3 and summary["epochs_run"] == 3 - done_before
    assert done_before in (1, 2)


def test_without_validation_best_is_the_last_epoch(tiny_data, tmp_path, make_cfg):
    """No validation set (the site preset): best.pt must not stay at epoch 1."""
    import dataclasses

    cfg = make_cfg(tiny_data, epochs=3, samples_per_epoch=2)
    cfg = dataclasses.replace(
        cfg, data=tuple(dataclasses.replace(d, use="train") for d in cfg.data)
    )
    summary = train(cfg, tmp_path)
    assert summary["best_epoch"] == 3
    best = torch.load(tmp_path / "best.pt", weights_only=True)
    assert best["epoch"] == 2  # zero-based, the third epoch


def _scene_set(root, trail_only):
    """Six 64x48 scenes: sky, grass, a trail; dense labels, or the trail's alone."""
    rng = np.random.default_rng(1)
    for i in range(6):
        img = np.empty((48, 64, 3), np.uint8)
        lab = np.full((48, 64), 1, np.uint8)  # grass, untraversable
        img[:] = (40, 150, 40)
        img[:14], lab[:14] = (120, 170, 230), 2  # sky
        x = 10 + 6 * i
        img[20:, x : x + 20], lab[20:, x : x + 20] = (150, 130, 100), 0  # trail
        if trail_only:
            lab[lab != 0] = IGNORE
        img = np.clip(img + rng.integers(-10, 10, img.shape), 0, 255).astype(np.uint8)
        write_rgb(root / "images" / f"s{i}.png", img)
        write_label(root / "labels" / f"s{i}.png", lab)
    (root / "mapping.yaml").write_text(
        "ids: {0: traversable, 1: untraversable, 2: sky, 255: ignore}\ndefault: error\n"
    )
    return DataSourceConfig(
        kind="masks",
        root=str(root / "images"),
        annotations=str(root / "labels"),
        mapping=str(root / "mapping.yaml"),
    )


def test_distillation_keeps_what_the_init_weights_knew(tiny_data, tmp_path, make_cfg):
    """Fine-tuned on labels of the trail alone (everything else ignore), a model forgets
    grass and sky; with ``distill_weight`` it keeps the init model's classes there."""
    dense = _scene_set(tmp_path / "dense", trail_only=False)
    trail = _scene_set(tmp_path / "trail", trail_only=True)
    train(
        make_cfg(tiny_data, data=(dense,), epochs=4, samples_per_epoch=40, lr=3e-3),
        tmp_path / "init",
    )
    init = str(tmp_path / "init/last.pt")
    miou = {}
    for w in (0.0, 3.0):
        cfg = make_cfg(
            tiny_data,
            data=(trail,),
            init=init,
            distill_weight=w,
            epochs=3,
            samples_per_epoch=40,
            lr=3e-3,
        )
        train(cfg, tmp_path / f"w{w}")
        miou[w] = evaluate_checkpoint(tmp_path / f"w{w}/last.pt", open_source(dense)).metrics.miou
    before = evaluate_checkpoint(init, open_source(dense)).metrics.miou
    assert before > 0.6, before
    assert miou[0.0] < before - 0.2, (before, miou)  # forgotten: the trail everywhere
    assert miou[3.0] > before - 0.05, (before, miou)  # kept


def test_distillation_needs_init_weights():
    with pytest.raises(ConfigError, match="distill_weight.*init"):
        TrainConfig(distill_weight=1.0)
    with pytest.raises(ConfigError, match="distill_weight"):
        TrainConfig(init="bundled", distill_weight=-1.0)
