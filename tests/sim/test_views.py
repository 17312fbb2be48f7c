"""Labelled perspective views of the shipped real panoramas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trailnav.cli.main import main
from trailnav.data.masks import MaskDataset
from trailnav.errors import SimError
from trailnav.sim.views import labelled_panorama, perspective_view, view_names
from trailnav.types import IGNORE, SKY, TRAVERSABLE, UNTRAVERSABLE


def test_the_labelled_panoramas_hold_paths_and_meadows_without_one() -> None:
    names = view_names()
    meadows = ("noon_grass", "rooitou_park", "immenstadter_horn", "kloppenheim_05")
    assert {"rainforest_trail", "chinese_garden", *meadows} <= set(names)
    for name in names:
        rgb, label = labelled_panorama(name)
        assert rgb.shape[:2] == label.shape
        assert set(np.unique(label)) <= {TRAVERSABLE, UNTRAVERSABLE, SKY, IGNORE}
        # the tripod blur at the nadir is never a class
        assert (label[-10:] == IGNORE).all(), name
    # the meadows have no path; the trail and the garden do, below the horizon only
    for name in meadows:
        assert not (labelled_panorama(name)[1] == TRAVERSABLE).any()
        assert (labelled_panorama(name)[1][:100] == SKY).mean() > 0.9
    for name in ("rainforest_trail", "chinese_garden"):
        label = labelled_panorama(name)[1]
        h = label.shape[0]
        assert (label[h // 2 :] == TRAVERSABLE).mean() > 0.1
        assert not (label[: h // 2] == TRAVERSABLE).any()


def test_a_view_looks_up_the_ray_of_each_pixel() -> None:
    # a synthetic panorama whose columns encode azimuth and rows elevation
    h, w = 180, 360
    rows, cols = np.mgrid[0:h, 0:w]
    rgb = np.stack([cols * 255 // w, rows * 255 // h, np.zeros_like(rows)], -1).astype(np.uint8)
    label = (rows >= h // 2).astype(np.uint8)  # below the horizon: untraversable
    for yaw, pitch in ((0.0, 0.0), (90.0, 20.0), (250.0, -10.0)):
        view, lab = perspective_view(
            rgb,
            label,
            yaw_deg=yaw,
            pitch_deg=pitch,
            roll_deg=0.0,
            hfov_deg=60.0,
            width_px=64,
            height_px=48,
        )
        centre = view[24, 32].astype(float)
        assert centre[0] == pytest.approx(yaw % 360 / 360 * 255, abs=2.0)
        assert centre[1] == pytest.approx((0.5 + pitch / 180) * 255, abs=2.0)
        # the horizon row: the label changes where the elevation crosses zero
        f = 32 / math.tan(math.radians(30))
        horizon_row = 24 - f * math.tan(math.radians(pitch))
        column = lab[:, 32]
        first_ground = int(np.argmax(column == 1))
        assert abs(first_ground - horizon_row) <= 1.5
    # roll tilts the horizon: the left and right ends sit on different rows
    _, lab = perspective_view(
        rgb, label, yaw_deg=0, pitch_deg=0, roll_deg=10, hfov_deg=60, width_px=64, height_px=48
    )
    assert int(np.argmax(lab[:, 2] == 1)) != int(np.argmax(lab[:, 61] == 1))


def test_views_of_one_asset_split_never_use_the_other() -> None:
    train, heldout = set(view_names("train")), set(view_names("heldout"))
    assert "rooitou_park" in heldout and "kloppenheim_05" in train
    assert not train & heldout and train | heldout == set(view_names())


def test_views_are_refused_with_a_clear_reason() -> None:
    rgb, label = labelled_panorama("noon_grass")
    with pytest.raises(SimError, match="hfov_deg"):
        perspective_view(
            rgb, label, yaw_deg=0, pitch_deg=0, roll_deg=0, hfov_deg=0, width_px=8, height_px=8
        )
    with pytest.raises(SimError, match="unknown labelled panorama 'nope'"):
        labelled_panorama("nope")


def test_generate_views_writes_a_mask_set_that_training_reads(tmp_path, capsys) -> None:
    out = tmp_path / "views"
    assert (
        main(
            [
                "generate",
                "--domain",
                "views",
                "--n",
                "6",
                "--seed",
                "2",
                "--out",
                str(out),
                "--width",
                "160",
                "--height",
                "120",
            ]
        )
        == 0
    )
    assert "wrote 6 views" in capsys.readouterr().out
    ds = MaskDataset(out / "images", out / "labels", out / "mapping.yaml")
    assert len(ds) == 6
    seen: set[int] = set()
    for i in range(len(ds)):
        s = ds.load(i)
        assert s.image.shape == (120, 160, 3)
        assert (s.label == IGNORE).mean() <= 0.5
        seen |= set(np.unique(s.label).tolist())
    assert UNTRAVERSABLE in seen
    # the same seed gives the same files
    again = tmp_path / "again"
    main(
        [
            "generate",
            "--domain",
            "views",
            "--n",
            "6",
            "--seed",
            "2",
            "--out",
            str(again),
            "--width",
            "160",
            "--height",
            "120",
        ]
    )
    a = (out / "labels" / "view_00003.png").read_bytes()
    assert a == (again / "labels" / "view_00003.png").read_bytes()
