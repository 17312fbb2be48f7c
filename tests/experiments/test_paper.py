"""``trailnav experiment paper`` end to end on a tiny grid: every step, the report, resuming."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("torch")

from trailnav.config import FILTERS
from trailnav.errors import ConfigError
from trailnav.experiments import QUICK, run_paper_experiment
from trailnav.experiments.grid import wilson_interval
from trailnav.experiments.report import compare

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


def _tables(text: str) -> list[list[list[str]]]:
    """Every markdown table in ``text``, in order: header row, then data rows, cells stripped."""
    tables: list[list[list[str]]] = []
    current: list[list[str]] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            if not set(line) <= set("|-"):  # not the |---| rule under the header
                current.append([c.strip() for c in line.strip("|").split("|")])
        elif current:
            tables.append(current)
            current = []
    return tables


def _results(experiment: Path) -> dict[str, dict]:
    res = experiment / "run" / "results"
    return {p.stem: json.loads(p.read_text()) for p in res.glob("*.json")}


def test_segmentation_tables_are_the_measured_ious_within_plausible_bounds(experiment: Path):
    seg = _results(experiment)["segmentation"]
    text = (experiment / "run" / "report.md").read_text()
    tables = _tables(text)
    (iou_table,) = [t for t in tables if t[0][0] == "model" and "mIoU" in t[0]]
    rows = {r[0]: r for r in iou_table[1:]}
    assert set(rows) == {"C", "G", "CG"}
    for m, cells in rows.items():
        d = seg["iou"][m]
        classes = [d["iou"][c] for c in ("traversable", "untraversable", "sky")]
        want = [f"{v:.3f}" for v in (*classes, d["miou"], d["pixel_accuracy"])]
        assert cells[2:] == want, m
        # Every held-out frame is scored, and mIoU is the mean of the three class IoUs.
        assert d["images"] == TINY.val_frames and not d["skipped"]
        assert 0 < d["pixels"] <= TINY.val_frames * TINY.width_px * TINY.height_px
        assert d["miou"] == pytest.approx(sum(classes) / 3)
        assert all(0.0 <= v <= 1.0 for v in classes) and 0.0 < d["pixel_accuracy"] <= 1.0
        # One epoch on 16 crops: far from perfect (held-out seeds, so no leak to score ~1),
        # but it predicts the classes it is scored on.
        assert 0.05 < d["miou"] < 0.95, (m, d["miou"])
    best = max(rows, key=lambda m: seg["iou"][m]["miou"])
    if best == "CG":
        assert "- CG has the highest mIoU, as in the paper." in text
    else:
        assert f"- **{best} has a higher mIoU than CG**" in text
    (speed_table,) = [t for t in tables if t[0][0] == "speed (m/s)" and "CG mIoU" in t[0]]
    assert [r[0] for r in speed_table[1:]] == [f"{v:.1f}" for v in TINY.seg_speeds_m_s]
    for cells in speed_table[1:]:
        by = {m: seg["by_speed"][m][cells[0]] for m in ("C", "G", "CG")}
        want = [
            f"{x:.3f}"
            for m in ("C", "G", "CG")
            for x in (by[m]["iou"]["traversable"], by[m]["miou"])
        ]
        assert cells[1:] == want
        assert all(d["images"] == TINY.speed_frames for d in by.values())
    lo, hi = (f"{v:.1f}" for v in (TINY.seg_speeds_m_s[0], TINY.seg_speeds_m_s[-1]))
    change = seg["by_speed"]["CG"][hi]["miou"] - seg["by_speed"]["CG"][lo]["miou"]
    assert f"- CG's mIoU changes by {change:+.3f} from {lo} to {hi} m/s" in text


def test_navigation_tables_count_every_run_and_claim_only_separated_differences(experiment: Path):
    res = _results(experiment)
    nav, abl = res["navigation"], res["ablations"]
    text = (experiment / "run" / "report.md").read_text()
    stress = [r for rows in nav["stress"].values() for r in rows]
    groups = [(nav["main"], TINY.nav_trails), (stress, TINY.stress_trails)] + [
        (abl[k], TINY.ablation_trails) for k in ("geometry", "poly_order", "rate_hz", "latency_s")
    ]
    tables = [t for t in _tables(text) if t[0][1:4] == ["filter", "trails", "success"]]
    assert len(tables) == len(groups)
    for table, (rows, trails) in zip(tables, groups, strict=True):
        assert len(table) - 1 == len(rows)
        for cells, r in zip(table[1:], rows, strict=True):
            n, k = r["trails"], r["successes"]
            assert n == trails and 0 <= k <= n and r["success_rate"] == k / n
            assert sum(r["outcomes"].values()) == n and r["outcomes"].get("success", 0) == k
            lo, hi = wilson_interval(k, n)
            assert r["ci95"] == pytest.approx([lo, hi], abs=1e-4) and lo <= k / n <= hi
            assert cells[1] == FILTERS[r["filter"]] and cells[2] == str(n)
            assert cells[3] == f"{100 * k / n:.1f} %"
            assert cells[4] == f"{100 * r['ci95'][0]:.0f}-{100 * r['ci95'][1]:.0f} %"
            # A run ends on the trail's end at the latest; every trail run to its end succeeds.
            assert 0.0 < r["mean_distance_m"] <= TINY.nav_length_m + 0.05
            if k == n:
                assert r["mean_distance_m"] == pytest.approx(TINY.nav_length_m, abs=0.05)
            assert 0.0 <= r["mean_abs_lateral_m"] <= r["max_abs_lateral_m"]
    # With one trail a cell, no two intervals separate: the report claims no difference, even
    # where one filter finishes its trail and learning only does not.
    phrase = {"higher": "raises success against", "lower": "lowers success against"}
    phrase["not separated"] = "does not separate from"
    cells_by_label = [
        (f"at {v:.1f} m/s", [r for r in nav["main"] if r["speed_m_s"] == v])
        for v in TINY.nav_speeds_m_s
    ] + [(f"scene {scene}", rows) for scene, rows in nav["stress"].items()]
    for label, rows in cells_by_label:
        by = {r["filter"]: r for r in rows}
        verdict = compare(by["improved"], by["none"])
        assert verdict == "not separated"
        assert (
            f"- {label}: the improved filter ({100 * by['improved']['success_rate']:.1f} %) "
            f"{phrase[verdict]} learning only ({100 * by['none']['success_rate']:.1f} %)."
        ) in text


def test_runtime_table_is_the_measured_rate_at_the_grid_size(experiment: Path):
    rt = _results(experiment)["runtime"]
    text = (experiment / "run" / "report.md").read_text()
    (table,) = [t for t in _tables(text) if t[0][0] == "model" and "frames/s here" in t[0]]
    assert [r[0] for r in table[1:]] == list(rt)
    for cells in table[1:]:
        d = rt[cells[0]]
        assert d["input"] == [TINY.height_px, TINY.width_px]
        assert cells[1] == str((TINY.height_px, TINY.width_px))
        assert cells[2] == f"{d['frames_per_s']:.1f}" and d["frames_per_s"] > 1.0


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
