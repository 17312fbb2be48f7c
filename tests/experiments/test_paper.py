"""``trailnav experiment paper`` end to end on a tiny grid: every step, the report, resuming."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("torch")

from trailnav.errors import ConfigError
from trailnav.experiments import QUICK, run_paper_experiment

TINY = replace(
    QUICK,
    name="tiny",
    garden_frames=16,
    city_frames=8,
    val_frames=6,
    speed_frames=3,
    width_px=160,
    height_px=120,
    epochs=1,
    samples_per_epoch=16,
    seg_speeds_m_s=(0.2, 1.0),
    nav_speeds_m_s=(0.8,),
    nav_trails=1,
    nav_length_m=3.0,
    stress_trails=1,
    ablation_trails=1,
    ablation_speed_m_s=0.8,
    runtime_frames=2,
    workers=1,
)


@pytest.fixture(scope="module")
def experiment(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("paper")
    docs = out / "docs" / "paper" / "report.md"
    run_paper_experiment(TINY, out / "run", progress=False, docs_copy=docs)
    return out


def test_report_has_every_section_and_its_figures(experiment: Path) -> None:
    run = experiment / "run"
    text = (run / "report.md").read_text()
    for heading in (
        "## 1. Training: C, G and CG",
        "## 2. Qualitative predictions",
        "## 3. Segmentation against trotting speed",
        "## 4. Navigation with and without trajectory compensation",
        "### Stress scenes",
        "## 5. Ablations",
        "## 6. Runtime",
    ):
        assert heading in text, heading
    for fig in ("losses.png", "qualitative.png", "iou_vs_speed.png", "navigation_success.png"):
        assert (run / "figures" / fig).stat().st_size > 1000, fig
        assert f"figures/{fig}" in text
    assert "What differs from the paper" in text and "trailnav experiment paper" in text
    # The docs copy is self-contained: its figures and per-step results beside it.
    docs = experiment / "docs" / "paper"
    assert (docs / "report.md").read_text() == text
    assert (docs / "figures" / "losses.png").is_file() and (docs / "grid.json").is_file()
    assert (docs / "results" / "navigation.json").is_file()
    assert not (docs / "runs").exists() and not (docs / "models").exists()


def test_every_model_and_cell_is_measured(experiment: Path) -> None:
    res = experiment / "run" / "results"
    seg = json.loads((res / "segmentation.json").read_text())
    assert set(seg["iou"]) == {"C", "G", "CG"}
    for m in ("C", "G", "CG"):
        assert 0.0 <= seg["iou"][m]["miou"] <= 1.0
        assert set(seg["by_speed"][m]) == {"0.2", "1.0"}
    nav = json.loads((res / "navigation.json").read_text())
    assert {r["filter"] for r in nav["main"]} == {"none", "paper", "improved"}
    assert set(nav["stress"]) == {"plain", "shadows", "trail-coloured grass", "occluders"}
    abl = json.loads((res / "ablations.json").read_text())
    assert {r["variant"] for r in abl["rate_hz"]} == {"2", "4", "8"}
    assert {r["variant"] for r in abl["geometry"]} == {"pixel", "metric"}
    rt = json.loads((res / "runtime.json").read_text())
    assert set(rt) == {"C", "G", "CG", "CG int8"}
    assert all(v["frames_per_s"] > 0 for v in rt.values())


def test_a_second_run_resumes_without_rerunning(experiment: Path) -> None:
    run = experiment / "run"
    caches = sorted((run / "runs").glob("*.jsonl"))
    lines = {p: len(p.read_text().splitlines()) for p in caches}
    model_mtime = (run / "models" / "CG" / "model_fp32.onnx").stat().st_mtime
    # An interrupted navigation step: its result is gone, its finished runs are cached.
    (run / "results" / "navigation.json").unlink()
    run_paper_experiment(TINY, run, progress=False)
    assert {p: len(p.read_text().splitlines()) for p in caches} == lines
    assert (run / "models" / "CG" / "model_fp32.onnx").stat().st_mtime == model_mtime
    assert (run / "results" / "navigation.json").is_file()


def test_another_grid_in_the_same_folder_is_refused(experiment: Path) -> None:
    with pytest.raises(ConfigError, match="another grid"):
        run_paper_experiment(replace(TINY, nav_trails=2), experiment / "run", progress=False)
