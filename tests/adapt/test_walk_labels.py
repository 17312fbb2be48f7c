"""Labels from one simulated walk, scored against the simulator's exact labels."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import yaml

from helpers.walkbag import write_walk
from trailnav.adapt import ground_grid, path_ahead
from trailnav.adapt.beside import BesideConfig
from trailnav.adapt.walk import WalkConfig, label_walk, walk_camera
from trailnav.camera import Camera
from trailnav.cli.main import main
from trailnav.config import CameraConfig
from trailnav.data.masks import MaskDataset
from trailnav.errors import ConfigError
from trailnav.io.images import SourceError
from trailnav.io.walk import read_walk
from trailnav.segmentation.backends import load_segmenter
from trailnav.sim.config import SceneConfig


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    return write_walk(tmp_path_factory.mktemp("walk") / "walk", seed=4, length_m=10.0)


@pytest.fixture(scope="module")
def labelled(walk, tmp_path_factory):
    """The walk labelled, each frame's labels beside the simulator's exact ones."""
    out = tmp_path_factory.mktemp("adapt")
    bag = read_walk(walk.bag)
    camera, _ = walk_camera(bag, CameraConfig(), 0.0)
    pairs = []
    stamps = np.array(sorted(walk.labels))

    def keep(_i, stamp_s, labels):
        exact = walk.labels[int(stamps[np.argmin(np.abs(stamps - stamp_s * 1e9))])]
        pairs.append((labels, exact))

    summary = label_walk(
        bag, camera, load_segmenter(""), out, WalkConfig(), progress=False, on_frame=keep
    )
    return out, summary, pairs


def test_smoke_read_walk(walk):
    bag = read_walk(walk.bag)
    assert bag.n_images == len(walk.labels)
    assert bag.intrinsics == pytest.approx((320, 240, walk.camera.fx, walk.camera.fy, 159.5, 119.5))
    assert bag.mount is not None
    assert bag.mount.height_m == pytest.approx(walk.camera.height_m)
    assert bag.mount.pitch_rad == pytest.approx(walk.camera.pitch_rad)
    assert bag.mount.forward_m == pytest.approx(walk.camera.forward_offset_m)
    assert bag.odometry.arc_length_m()[-1] == pytest.approx(10.0, abs=0.1)


def test_labels_agree_with_the_simulators_exact_labels(labelled):
    _, summary, pairs = labelled
    assert len(pairs) >= 15
    lab = np.stack([p[0] for p in pairs])
    exact = np.stack([p[1] for p in pairs])
    trail = exact == 0
    trav = lab == 0
    precision = (trav & trail).sum() / trav.sum()
    recall = (trav & trail).sum() / trail.sum()
    footprint_recall = summary.footprint_coverage * exact.size / trail.sum()
    assert precision >= 0.95, precision
    assert recall >= 0.8, recall
    assert recall >= 2.0 * footprint_recall, (recall, footprint_recall)  # grown to the edges
    untrav = lab == 1
    assert untrav.sum() >= 0.03 * lab.size  # there are negatives, beside and far from the trail
    assert (untrav & trail).sum() / untrav.sum() <= 0.03
    sky = lab == 2
    assert (sky & (exact != 2)).sum() <= 0.05 * max(sky.sum(), 1)


def test_frames_labelled_in_two_processes_get_the_labels_of_one(walk, tmp_path):
    bag = read_walk(walk.bag)
    camera, _ = walk_camera(bag, CameraConfig(), 0.0)
    labels = {}
    for workers in (1, 2):
        got = []
        summary = label_walk(
            bag,
            camera,
            load_segmenter(""),
            tmp_path / f"w{workers}",
            WalkConfig(max_frames=6, workers=workers),
            progress=False,
            on_frame=lambda i, t, lab: got.append((i, t, lab)),  # noqa: B023
        )
        assert summary.frames_labelled == len(got) >= 3
        labels[workers] = got
    for (i1, t1, a), (i2, t2, b) in zip(labels[1], labels[2], strict=True):
        assert (i1, t1) == (i2, t2)
        assert np.array_equal(a, b), i1
    with pytest.raises(ConfigError, match="workers"):
        WalkConfig(workers=-1)


def test_outputs_are_a_masks_dataset(labelled):
    out, summary, _ = labelled
    data = MaskDataset(out / "images", out / "labels", out / "mapping.yaml")
    assert len(data) == summary.frames_labelled
    sample = data.load(0)
    assert sample.image.shape == (240, 320, 3)
    assert set(np.unique(sample.label)) <= {0, 1, 2, 255}
    assert len(list((out / "labels_preview").glob("*.jpg"))) == summary.frames_labelled
    assert summary.seconds["total_s"] > 0
    assert sum(summary.coverage.values()) == pytest.approx(1.0, abs=1e-3)


def test_cli_writes_adapt_json(walk, tmp_path, capsys):
    out = tmp_path / "site"
    argv = ["adapt", "--bag", str(walk.bag), "--out", str(out), "--labels-only", "--quiet"]
    assert main([*argv, "--rate", "0.5"]) == 0
    assert "labelled" in capsys.readouterr().out
    info = json.loads((out / "adapt.json").read_text())
    assert info["frames_labelled"] == len(list((out / "labels").glob("*.png")))
    assert "mounting from /tf_static" in info["camera_source"]


def test_a_long_walk_is_labelled_at_most_max_frames_spread_over_it(walk, tmp_path):
    bag = read_walk(walk.bag)
    camera, _ = walk_camera(bag, CameraConfig(), 0.0)
    stamps: list[float] = []
    cfg = WalkConfig(max_frames=5)
    summary = label_walk(
        bag, camera, load_segmenter(""), tmp_path / "five", cfg, progress=False,
        on_frame=lambda _i, t, _labels: stamps.append(t),
    )  # fmt: skip
    span = bag.odometry.t_s[-1] - bag.odometry.t_s[0]
    assert 3 <= summary.frames_labelled == len(stamps) <= 5
    assert np.diff(stamps).min() >= 0.9 * span / 5  # spread evenly, not the first five
    assert summary.settings["max_frames"] == 5


def test_cli_refuses_max_frames_zero(walk, tmp_path, capsys):
    argv = ["adapt", "--bag", str(walk.bag), "--out", str(tmp_path / "o"), "--labels-only"]
    with pytest.raises(SystemExit):
        main([*argv, "--max-frames", "0"])
    assert "--max-frames" in capsys.readouterr().err


@pytest.mark.parametrize("missing", ["odom", "image"])
def test_exception_missing_topic(tmp_path, missing):
    topics = tuple(t for t in ("image", "info", "odom", "tf") if t != missing)
    w = write_walk(tmp_path / "walk", length_m=1.0, topics=topics)
    topic = {"odom": "/odom", "image": "/camera/image_raw"}[missing]
    with pytest.raises(SourceError, match=f"no (odometry|image) topic '{topic}'"):
        read_walk(w.bag)


def test_no_tf_falls_back_to_the_configured_camera(tmp_path, caplog):
    w = write_walk(tmp_path / "walk", length_m=1.0, topics=("image", "info", "odom"))
    bag = read_walk(w.bag)
    assert bag.mount is None
    camera, source = walk_camera(bag, CameraConfig(height_m=0.4), 0.0)
    assert camera.height_m == pytest.approx(0.4)
    assert "configuration" in source
    assert "mounting comes from the navigation configuration" in caplog.text


@pytest.mark.parametrize("storage", ["sqlite3", "ros1"])
def test_other_bag_formats(tmp_path, storage):
    w = write_walk(tmp_path / "walk", length_m=1.0, storage=storage)
    bag = read_walk(w.bag)
    assert bag.n_images == len(w.labels)
    assert bag.mount is not None


def test_footprint_projects_onto_the_path():
    """A straight walk: the footprint is the image's central strip, widening towards the bottom."""
    cam = Camera.from_config(CameraConfig()).scaled_to(160, 120)
    grid = ground_grid(cam)
    t = np.linspace(0, 10, 11)
    pts, arc = path_ahead(t, t.copy(), np.zeros(11), np.zeros(11), 0.0, 8.0)
    assert pts[:, 1] == pytest.approx(0.0)
    assert arc[-1] == pytest.approx(8.0)
    y = grid.xy[..., 1]
    strip = grid.ground & (np.abs(y) <= 0.15) & (grid.xy[..., 0] >= 0.5)
    rows = np.flatnonzero(strip.any(axis=1))
    widths = strip.sum(axis=1)[rows]
    assert widths[-1] > widths[0]  # nearer is wider
    cols = np.flatnonzero(strip[rows[-1]])
    assert abs(cols.mean() - 79.5) < 1.0  # centred: the mirrored world is the mirrored image


def test_cli_fine_tunes_on_the_walk_and_exports_fp32_and_int8(walk, tmp_path, capsys):
    """The whole command: labels, the simulator's frames to mix in, a (short) fine-tune of the
    bundled model, both exports."""
    from trailnav.segmentation.backends import OnnxSegmenter

    out = tmp_path / "site"
    argv = ["adapt", "--bag", str(walk.bag), "--out", str(out), "--quiet", "--rate", "0.5"]
    assert main([*argv, "--epochs", "1", "--samples-per-epoch", "8", "--sim-frames", "10"]) == 0
    assert "fine-tuned in" in capsys.readouterr().out
    info = json.loads((out / "adapt.json").read_text())
    tune = info["finetune"]
    assert tune["epochs"] == 1 and tune["int8_class_agreement"] > 0.9
    # the simulator's frames mixed in: train assets, some of them ground with no trail
    sim = json.loads((out / "sim" / "manifest.json").read_text())
    assert tune["mixed_in"]["sim_frames"] == len(sim["frames"]) == 10
    assert sim["config"]["assets"] == "train" and any(f.get("negative") for f in sim["frames"])
    assert (out / "train" / "config.yaml").read_text().count(str(out / "sim")) == 3
    train_cfg = yaml.safe_load((out / "train" / "config.yaml").read_text())
    # the walk's frames are the robot's own camera's: trained at their scale, not zoomed
    assert train_cfg["augment"]["scale_range"] == [1.0, 1.0]
    # the simulator's frames seen through the walk's camera (0.30 m up, 20 deg down, 69 deg)
    assert [round(v, 1) for v in tune["mixed_in"]["sim_camera"]] == [0.3, 20.0, 69.0]
    assert sim["config"]["camera"] == tune["mixed_in"]["sim_camera"]
    # where the walk's labels say nothing, the bundled model's own output is kept
    assert train_cfg["init"] == "bundled" and train_cfg["distill_weight"] == 3.0
    frame = MaskDataset(out / "images", out / "labels", out / "mapping.yaml").load(0).image
    for name in ("model_fp32.onnx", "model_int8.onnx"):
        seg = OnnxSegmenter(out / name)
        assert seg.segment(frame).class_map.shape == frame.shape[:2]


def test_a_bad_fine_tune_setting_is_refused_naming_it() -> None:
    from trailnav.adapt.finetune import FinetuneConfig

    with pytest.raises(ConfigError, match="scale_range"):
        FinetuneConfig(scale_range=(1.5, 1.0))
    with pytest.raises(ConfigError, match="distill_weight"):
        FinetuneConfig(distill_weight=20.0)
    with pytest.raises(ConfigError, match=r"sim_camera.*camera\[1\].*pitch"):
        FinetuneConfig(sim_camera=(0.3, 75.0, 69.0))


def test_labels_only_refuses_what_only_a_fine_tune_uses(walk, tmp_path, capsys):
    argv = ["adapt", "--bag", str(walk.bag), "--out", str(tmp_path / "o"), "--labels-only"]
    assert main([*argv, "--camvid", str(tmp_path)]) != 0
    assert "not with --labels-only" in capsys.readouterr().err


def _scores(pairs, near_px=12):
    """Traversable precision and recall, untraversable precision, and the share of the ground
    beside the trail (within ``near_px`` of it at 320x240) labelled untraversable."""
    lab = np.stack([p[0] for p in pairs])
    exact = np.stack([p[1] for p in pairs])
    trav, untrav = lab == 0, lab == 1
    kernel = np.ones((2 * near_px + 1,) * 2, np.uint8)
    near = np.stack([cv2.dilate((e == 0).astype(np.uint8), kernel) for e in exact])
    beside = near.astype(bool) & (exact == 1)
    return (
        (trav & (exact == 0)).sum() / max(trav.sum(), 1),
        (trav & (exact == 0)).sum() / (exact == 0).sum(),
        (untrav & (exact == 1)).sum() / max(untrav.sum(), 1),
        (untrav & beside).sum() / max(beside.sum(), 1),
    )


def test_labels_stay_on_a_trail_that_looks_like_the_grass(tmp_path):
    """Heldout photographic look, trail close in colour to the grass: precise, with negatives;
    the trail's width measured along the walk labels much more of the ground beside it."""
    scene = SceneConfig(look="photo", assets="heldout")
    w = write_walk(tmp_path / "walk", seed=500, length_m=10.0, scene=scene)
    bag = read_walk(w.bag)
    camera, _ = walk_camera(bag, CameraConfig(), 0.0)
    stamps = np.array(sorted(w.labels))
    scores = {}
    for enabled in (False, True):
        pairs = []

        def keep(_i, stamp_s, labels, pairs=pairs):
            exact = w.labels[int(stamps[np.argmin(np.abs(stamps - stamp_s * 1e9))])]
            pairs.append((labels, exact))

        cfg = WalkConfig(beside=BesideConfig(enabled=enabled))
        out = tmp_path / f"out{enabled}"
        label_walk(bag, camera, load_segmenter(""), out, cfg, progress=False, on_frame=keep)
        scores[enabled] = (*_scores(pairs), _scores(pairs, near_px=40)[3])
    precision, recall, untrav_precision, beside, band = scores[True]
    assert precision >= 0.95, precision
    assert recall >= 0.8, recall
    assert untrav_precision >= 0.97, untrav_precision
    assert beside >= 0.1, beside  # negatives on the ground right beside the trail
    assert scores[True][:2] == scores[False][:2]  # the traversable labels are the same
    assert untrav_precision >= scores[False][2] - 0.005  # as precise as without the profile
    assert band >= scores[False][4] + 0.04, (band, scores[False][4])  # within 40 px: more


def test_a_loss_weight_out_of_range_is_refused_before_labelling(walk, tmp_path, capsys):
    argv = ["adapt", "--bag", str(walk.bag), "--out", str(tmp_path / "o"), "--quiet"]
    with pytest.raises(SystemExit) as e:
        main([*argv, "--distill-weight", "20"])
    assert e.value.code == 2
    assert "--distill-weight: expected a loss weight in [0, 10]" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_missing_mixed_in_folder_is_refused_before_labelling(walk, tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["adapt", "--bag", str(walk.bag), "--out", str(out), "--quiet"]
    assert main([*argv, "--camvid", str(tmp_path / "nowhere")]) != 0
    err = capsys.readouterr().err
    assert "--camvid" in err and "expected train/images" in err
    assert not (out / "labels").exists()  # refused before a frame was labelled
