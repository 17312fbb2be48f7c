import cv2
import numpy as np
import pytest

from trailnav.data import DatasetError, MaskDataset, write_label, write_rgb
from trailnav.data.masks import load_mapping
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE

H, W = 48, 64


def _data(root, mask_values=(0, 1, 3, 7)):
    rng = np.random.default_rng(2)
    for i in range(2):
        write_rgb(root / "img" / f"frame{i}.jpg", rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
        mask = np.zeros((H, W), np.uint8)
        for j, v in enumerate(mask_values):
            mask[:, j * 16 : (j + 1) * 16] = v
        write_label(root / "ann" / f"frame{i}.png", mask)
    (root / "map.yaml").write_text(
        "# RELLIS-style ids\nids:\n  0: ignore\n  1: traversable\n  3: untraversable\n  7: 2\n"
    )
    return root


def test_smoke(tmp_path):
    root = _data(tmp_path)
    ds = MaskDataset(root / "img", root / "ann", root / "map.yaml")
    assert len(ds) == 2
    lab = ds[1].label
    assert lab[0].tolist()[::16] == [IGNORE, TRAVERSABLE, UNTRAVERSABLE, SKY]


def test_colour_masks(tmp_path):
    write_rgb(tmp_path / "img/a.png", np.zeros((H, W, 3), np.uint8))
    m = np.zeros((H, W, 3), np.uint8)
    m[:, :32] = (108, 64, 20)  # RUGD dirt
    m[:, 32:] = (0, 102, 0)  # RUGD grass
    write_rgb(tmp_path / "ann/a.png", m)
    mapping = {"colors": {"108,64,20": "traversable", "0, 102, 0": "untraversable"}}
    lab = MaskDataset(tmp_path / "img", tmp_path / "ann", mapping)[0].label
    assert (lab[:, :32] == TRAVERSABLE).all() and (lab[:, 32:] == UNTRAVERSABLE).all()
    with pytest.raises(DatasetError, match=r"a\.png: colour\(s\) \(0,102,0\)"):
        MaskDataset(tmp_path / "img", tmp_path / "ann", {"colors": {"108,64,20": 0}})[0]


def test_default(tmp_path):
    root = _data(tmp_path, mask_values=(0, 1, 9, 9))
    with pytest.raises(DatasetError, match=r"frame0\.png: label value\(s\) 9 not in"):
        MaskDataset(root / "img", root / "ann", root / "map.yaml")[0]
    (root / "map.yaml").write_text("ids: {1: traversable}\ndefault: ignore\n")
    lab = MaskDataset(root / "img", root / "ann", root / "map.yaml")[0].label
    assert set(np.unique(lab)) == {TRAVERSABLE, IGNORE}


def test_exception(tmp_path):
    root = _data(tmp_path)
    for text, match in [
        ("ids: {1: walkable}", "unknown class"),
        ("ids: {300: sky}", "0-255"),
        ("idz: {1: sky}", "unknown key"),
        ("ids: {1: sky}\ncolors: {}", "exactly one"),
    ]:
        (root / "bad.yaml").write_text(text)
        with pytest.raises(DatasetError, match=match):
            MaskDataset(root / "img", root / "ann", root / "bad.yaml")
    with pytest.raises(DatasetError, match="mapping file not found"):
        MaskDataset(root / "img", root / "ann", root / "nope.yaml")
    (root / "ann/frame1.png").unlink()
    with pytest.raises(DatasetError, match=r"frame1\.png: mask file not found"):
        MaskDataset(root / "img", root / "ann", root / "map.yaml")
    assert len(MaskDataset(root / "img", root / "ann", root / "map.yaml", skip_bad=True)) == 1
    cv2.imwrite(str(root / "ann/frame0.png"), np.zeros((H, W), np.uint16))
    with pytest.raises(DatasetError, match="16-bit"):
        MaskDataset(root / "img", root / "ann", root / "map.yaml", skip_bad=True).load(0)


def test_pairs_images_by_stem_and_names_a_missing_folder(tmp_path):
    root = _data(tmp_path)
    (root / "img" / "notes.txt").write_text("not an image")
    ds = MaskDataset(root / "img", root / "ann", root / "map.yaml")
    assert [(i.name, m.name) for i, m in ds.items] == [
        ("frame0.jpg", "frame0.png"),
        ("frame1.jpg", "frame1.png"),
    ]
    for images, masks in ((root / "nope", root / "ann"), (root / "img", root / "nope")):
        with pytest.raises(DatasetError, match=r"nope: folder not found"):
            MaskDataset(images, masks, root / "map.yaml")


def test_shipped_camvid_mapping_relabels_camvid(camvid_root):
    """`mapping: camvid` (shipped) reads CamVid's 11-class ids: road traversable, sky sky."""
    import cv2

    from trailnav.data.masks import MaskDataset, packaged_mappings

    assert "camvid" in packaged_mappings()
    ds = MaskDataset(camvid_root / "test" / "images", camvid_root / "test" / "labels", "camvid")
    assert len(ds) == 233
    s = ds[0]
    raw = cv2.imread(str(ds.items[0][1]), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(s.label == 0, np.isin(raw, (3, 4)))  # road, pavement
    assert np.array_equal(s.label == 2, raw == 0)  # sky
    assert np.array_equal(s.label == 255, raw == 11)  # unlabelled


def test_a_folder_named_like_a_shipped_mapping_does_not_hide_it(tmp_path, monkeypatch):
    # a data root holding camvid/ is the working directory of many training runs
    (tmp_path / "camvid").mkdir()
    monkeypatch.chdir(tmp_path)
    assert load_mapping("camvid").lut[3] == TRAVERSABLE
    with pytest.raises(DatasetError, match="mapping file not found"):
        load_mapping("no_such_mapping")
