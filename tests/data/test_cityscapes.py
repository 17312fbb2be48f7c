import numpy as np
import pytest

from trailnav.data import CityscapesDataset, DatasetError
from trailnav.data.writers import write_cityscapes_pair
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE

H, W = 48, 64


def _label_ids():
    lab = np.full((H, W), 21, dtype=np.uint8)  # vegetation
    lab[:10] = 23  # sky
    lab[30:, 10:50] = 7  # road
    lab[30:, 50:] = 8  # sidewalk
    lab[0, 0] = 0  # unlabeled
    return lab


def _tree(root, n=3, split="train"):
    rng = np.random.default_rng(0)
    for i in range(n):
        city = "aachen" if i < 2 else "bochum"
        img = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
        write_cityscapes_pair(root, split, city, f"000000_{i:06d}", img, _label_ids())
    return root


def test_smoke(tmp_path):
    ds = CityscapesDataset(_tree(tmp_path), "train")
    assert len(ds) == 3
    s = ds[0]
    assert s.image.shape == (H, W, 3) and s.image.dtype == np.uint8
    assert s.label.shape == (H, W) and s.label.dtype == np.uint8
    assert s.label[5, 5] == SKY
    assert s.label[40, 20] == TRAVERSABLE
    assert s.label[40, 60] == TRAVERSABLE
    assert s.label[20, 20] == UNTRAVERSABLE
    assert s.label[0, 0] == IGNORE
    assert "aachen_000000_000000_leftImg8bit.png" in s.name
    # sorted, deterministic order
    assert [n.split("/")[-1][:6] for n in (ds.item_name(i) for i in range(3))] == [
        "aachen",
        "aachen",
        "bochum",
    ]


def test_overrides(tmp_path):
    ds = CityscapesDataset(_tree(tmp_path), "train", overrides={"vegetation": "ignore"})
    assert ds[0].label[20, 20] == IGNORE


def test_exception_layout(tmp_path):
    with pytest.raises(DatasetError, match="leftImg8bit"):
        CityscapesDataset(tmp_path, "train")


def test_exception_missing_label(tmp_path):
    root = _tree(tmp_path)
    lab = next((root / "gtFine/train/bochum").glob("*labelIds.png"))
    lab.unlink()
    with pytest.raises(
        DatasetError, match=r"bochum_000000_000002_gtFine_labelIds\.png: label file"
    ):
        CityscapesDataset(root, "train")
    ds = CityscapesDataset(root, "train", skip_bad=True)
    assert len(ds) == 2 and len(ds.bad) == 1


def test_exception_trainids_label(tmp_path):
    """A trainIds image (255 = void) is not a labelIds image: say so, naming the file."""
    root = _tree(tmp_path)
    lab_path = next((root / "gtFine/train/aachen").glob("*000001_gtFine_labelIds.png"))
    import cv2

    cv2.imwrite(str(lab_path), np.full((H, W), 255, np.uint8))
    ds = CityscapesDataset(root, "train")
    with pytest.raises(DatasetError, match=r"000001_gtFine_labelIds\.png.*255.*labelIds image"):
        ds[1]
    # skip_bad: the next good item is returned and the bad one is reported
    ds = CityscapesDataset(root, "train", skip_bad=True)
    assert ds[1].name == ds.item_name(2)
    assert len(ds.bad) == 1 and "labelIds" in ds.bad[0].reason
    assert [b.name for b in ds.check()] == [ds.item_name(1)]


def test_exception_color_label(tmp_path):
    root = _tree(tmp_path)
    lab_path = next((root / "gtFine/train/aachen").glob("*000000_gtFine_labelIds.png"))
    import cv2

    color = np.zeros((H, W, 3), np.uint8)
    color[..., 0] = 128
    color[..., 2] = 64
    cv2.imwrite(str(lab_path), color)
    with pytest.raises(DatasetError, match="colour-coded"):
        CityscapesDataset(root, "train")[0]


def test_exception_undecodable_image(tmp_path):
    root = _tree(tmp_path)
    img = next((root / "leftImg8bit/train/aachen").glob("*000000_leftImg8bit.png"))
    img.write_bytes(img.read_bytes()[:40])  # truncated PNG
    with pytest.raises(DatasetError, match=r"000000_leftImg8bit\.png: cannot decode image"):
        CityscapesDataset(root, "train")[0]
