import hashlib

import numpy as np
import pytest

from trailnav.data import BoxDataset, CityscapesDataset, MaskDataset
from trailnav.data.io import read_label
from trailnav.errors import ConfigError
from trailnav.sim.dataset import (
    GenerateConfig,
    generate,
    largest_rectangle,
    mask_boxes,
    trail_boxes,
)

W, H = 64, 48


def _cfg(**kw):
    base = dict(n=3, seed=5, width_px=W, height_px=H, frames_per_scene=3, cameras_per_scene=2)
    base.update(kw)
    return GenerateConfig(**base)


@pytest.fixture(scope="module")
def garden(tmp_path_factory):
    out = tmp_path_factory.mktemp("garden")
    return out, generate(_cfg(domain="garden", negative_boxes=True), out, progress=False)


def _digest(root):
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.name != "manifest.json":
            h.update(p.relative_to(root).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def test_largest_rectangle():
    m = np.zeros((6, 8), bool)
    m[1:5, 2:7] = True
    m[0, 0] = True
    assert largest_rectangle(m) == (1, 2, 5, 7)
    assert largest_rectangle(np.zeros((3, 3), bool)) == (0, 0, 0, 0)


def test_boxes_inside_mask_and_within_fractions():
    rng = np.random.default_rng(0)
    lab = np.ones((48, 64), np.uint8)
    lab[20:, 8:56] = 0  # trail
    for _ in range(10):
        boxes = trail_boxes(lab, rng)
        area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in boxes)
        assert 0.05 <= area / lab.size <= 0.5
        for x0, y0, x1, y1 in boxes:
            assert (lab[y0:y1, x0:x1] == 0).all()
    tiny = np.ones((48, 64), np.uint8)
    tiny[40:, 30:34] = 0  # too little trail: no boxes
    assert mask_boxes(tiny == 0, rng) == []


def test_garden_loads_with_box_dataset(garden):
    out, manifest = garden
    ds = BoxDataset(out / "images", out / "annotations", "voc")
    assert len(ds) == 3 == len(manifest["frames"])
    for i in range(len(ds)):
        s = ds[i]
        full = read_label(out / "labels" / f"{s.name.rsplit('/', 1)[-1]}")
        assert s.image.shape == (H, W, 3)
        path_boxes = [b for b in ds.boxes(i) if b.class_id == 0]
        cover = sum((b.x1 - b.x0) * (b.y1 - b.y0) for b in path_boxes) / (W * H)
        assert 0.05 <= cover <= 0.5
        labelled = s.label != 255
        assert labelled.any()
        # every box-labelled pixel agrees with the exact label (path inside the trail, ...)
        assert (s.label[labelled] == full[labelled]).all()
    full_ds = MaskDataset(out / "images", out / "labels", out / "mapping.yaml")
    assert set(np.unique(full_ds[0].label)) <= {0, 1, 2}


@pytest.mark.parametrize("fmt", ["coco", "yolo"])
def test_other_box_formats(tmp_path, fmt):
    generate(
        _cfg(domain="garden", n=2, frames_per_scene=2, box_format=fmt), tmp_path, progress=False
    )
    ann = tmp_path / ("annotations.json" if fmt == "coco" else "labels_yolo")
    ds = BoxDataset(tmp_path / "images", ann, fmt)
    assert len(ds) == 2
    full = read_label(tmp_path / "labels" / ds.item_name(0).rsplit("/", 1)[-1])
    s = ds[0]
    assert (s.label == 0).mean() >= 0.05 and (full[s.label == 0] == 0).all()


def test_city_tree_loads_and_relabels(tmp_path):
    m = generate(_cfg(domain="city", n=2, frames_per_scene=2), tmp_path, progress=False)
    ds = CityscapesDataset(tmp_path, "train")
    assert len(ds) == 2
    raw = read_label(tmp_path / m["frames"][0]["label"])
    s = ds[0]
    assert set(np.unique(raw)) <= {7, 8, 11, 12, 13, 17, 20, 21, 22, 23, 24, 26}
    assert (s.label[np.isin(raw, [7, 8])] == 0).all()  # road, sidewalk
    assert (s.label[raw == 23] == 2).all()  # sky
    assert (s.label[np.isin(raw, [11, 21, 22, 26])] == 1).all()  # building, vegetation, ...
    assert (s.label == 0).any()


def test_same_seed_same_files(garden, tmp_path):
    out, _ = garden
    generate(_cfg(domain="garden", negative_boxes=True), tmp_path / "again", progress=False)
    assert _digest(out) == _digest(tmp_path / "again")
    generate(_cfg(domain="garden", negative_boxes=True, seed=6), tmp_path / "other", progress=False)
    assert _digest(out) != _digest(tmp_path / "other")


def test_exception(tmp_path):
    with pytest.raises(ConfigError, match="^n: expected an integer >= 1"):
        generate(_cfg(n=0), tmp_path, progress=False)
    with pytest.raises(ConfigError, match="^max_box_fraction: "):
        generate(_cfg(min_box_fraction=0.6, max_box_fraction=0.5), tmp_path, progress=False)


def test_city_scenes_with_a_wall_seen_edge_on_render(tmp_path):
    """Regression: one camera of this seed lies in the plane of a building facade, whose
    sprite homography is singular; such a sprite covers no pixel and is skipped."""
    from trailnav.sim.dataset import GenerateConfig, generate

    m = generate(GenerateConfig(domain="city", n=120, seed=2, workers=2), tmp_path, progress=False)
    assert len(m["frames"]) == 120
