"""Palette-mode PNG labels (Pascal VOC SegmentationClass, LabelMe, CVAT) are ids."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from trailnav.data import DatasetError, MaskDataset, read_label, write_rgb
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE

H, W = 24, 64


def voc_palette() -> list[int]:
    """Pascal VOC's colour map (bit-interleaved), 256 entries."""
    pal = []
    for i in range(256):
        r = g = b = 0
        c = i
        for j in range(8):
            r |= ((c >> 0) & 1) << (7 - j)
            g |= ((c >> 1) & 1) << (7 - j)
            b |= ((c >> 2) & 1) << (7 - j)
            c >>= 3
        pal += [r, g, b]
    return pal


def write_palette_png(path, ids: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    im = Image.fromarray(ids.astype(np.uint8), mode="P")
    im.putpalette(voc_palette())
    im.save(path)


def ids() -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    for j, v in enumerate((0, 1, 15, 255)):  # background, aeroplane, person, border
        m[:, j * 16 : (j + 1) * 16] = v
    return m


def test_palette_png_is_read_as_its_ids(tmp_path):
    write_palette_png(tmp_path / "a.png", ids())
    assert Image.open(tmp_path / "a.png").mode == "P"
    np.testing.assert_array_equal(read_label(tmp_path / "a.png"), ids())
    # As colours, when a colour mapping asks for them: the palette's entries.
    rgb = read_label(tmp_path / "a.png", color=True)
    assert rgb.shape == (H, W, 3) and rgb[0, 16].tolist() == [128, 0, 0]


def test_mask_dataset_reads_voc_palette_masks_as_ids(tmp_path):
    write_rgb(tmp_path / "img" / "a.jpg", np.zeros((H, W, 3), np.uint8))
    write_palette_png(tmp_path / "ann" / "a.png", ids())
    mapping = {"ids": {0: "untraversable", 1: "sky", 15: "traversable", 255: "ignore"}}
    lab = MaskDataset(tmp_path / "img", tmp_path / "ann", mapping)[0].label
    assert lab[0].tolist()[::16] == [UNTRAVERSABLE, SKY, TRAVERSABLE, IGNORE]


def test_a_truncated_palette_png_names_the_file(tmp_path):
    write_palette_png(tmp_path / "a.png", ids())
    data = (tmp_path / "a.png").read_bytes()
    (tmp_path / "a.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match=r"a\.png"):
        read_label(tmp_path / "a.png")
