"""`trailnav eval` reports what a user needs to judge a model on real photos: pooled and
per-image traversable IoU, and the false trail on photos without a path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trailnav.cli.main import main

REAL = Path(__file__).parents[1] / "data" / "real_photos"


def test_eval_defaults_to_the_bundled_model_and_reports_false_trail(tmp_path, capsys) -> None:
    out = tmp_path / "real.json"
    assert main(["eval", "--data", str(REAL), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("the bundled int8 model on 10 images")
    assert "IoU traversable" in text and "pooled" in text
    assert "mean traversable IoU over images" in text
    res = json.loads(out.read_text())
    without = [r for r in res["per_image"] if r["false_trail"] is not None]
    # The two forest floors are the photos whose labels show no path.
    assert sorted(Path(r["name"]).name for r in without) == [
        "wvn_forest_clean.jpg",
        "wvn_forest_grass.jpg",
    ]
    assert res["images_without_path"] == 2
    pooled = sum(r["false_trail"] * r["ground_px"] for r in without) / sum(
        r["ground_px"] for r in without
    )
    assert res["false_trail"] == pytest.approx(pooled)
    assert 0.0 < res["false_trail"] < 1.0
    assert f"false trail: {100 * res['false_trail']:.1f} %" in text
    assert res["iou"]["traversable"] < res["mean_image_iou"]["traversable"]


def stems(path: Path) -> set[str]:
    return {ln.split("#")[0].strip() for ln in path.read_text().splitlines()} - {""}


def test_the_development_photos_split_into_a_deciding_and_a_reporting_half(tmp_path) -> None:
    decide, report = stems(REAL / "decide.txt"), stems(REAL / "report.txt")
    every = {p.stem for p in (REAL / "images").glob("*.jpg")}
    assert decide.isdisjoint(report) and decide | report == every
    assert len(decide) == len(report) == 5
    out = tmp_path / "report.json"
    rc = main(["eval", "--data", str(REAL), "--only", str(REAL / "report.txt"), "--json", str(out)])
    assert rc == 0
    res = json.loads(out.read_text())
    assert {Path(r["name"]).stem for r in res["per_image"]} == report


def test_only_names_an_image_that_is_not_there(tmp_path, capsys) -> None:
    names = tmp_path / "names.txt"
    names.write_text("findpath_1\nno_such_photo\n")
    rc = main(["eval", "--data", str(REAL), "--only", str(names)])
    assert rc != 0
    assert "no_such_photo" in capsys.readouterr().err
