"""``trailnav experiment faults``: the rate x episode-length map, its verdicts, resuming."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from trailnav.cli.main import main
from trailnav.errors import ConfigError
from trailnav.experiments import faults as fm
from trailnav.experiments import grid as ex
from trailnav.experiments.grid import ExperimentConfig
from trailnav.sim.world import ClosedLoopConfig

SHORT = ExperimentConfig(loop=replace(ClosedLoopConfig(), run_length_m=5.0))
TINY = fm.FaultMapGrid(
    trails=2,
    speeds_m_s=(0.8,),
    rates=(0.0, 1.0),
    durations_s=((0.0, 0.25),),
    filters=("none", "improved"),
    workers=1,
)


@pytest.fixture(scope="module")
def tiny_map(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("faults")
    return out, fm.run_fault_map(TINY, out, base=SHORT, progress=False)


def test_map_has_a_cell_per_rate_duration_filter_and_writes_its_files(tiny_map):
    out, result = tiny_map
    assert {(c["rate"], c["filter"]) for c in result["cells"]} == {
        (0.0, "none"),
        (0.0, "improved"),
        (1.0, "none"),
        (1.0, "improved"),
    }
    for c in result["cells"]:
        k, n = c["successes"], c["trails"]
        assert n == TINY.trails and 0 <= k <= n and c["success_rate"] == k / n
        lo, hi = ex.wilson_interval(k, n)
        assert c["ci95"] == pytest.approx([lo, hi], abs=1e-4) and lo <= k / n <= hi
    assert json.loads((out / "fault_map.json").read_text()) == result
    assert (out / "fault_map.png").stat().st_size > 0
    # The table shows each cell's success and interval in percent, the JSON's numbers.
    text = (out / "fault_map.md").read_text()
    rows = {
        (float(cells[0]), cells[1]): cells[2]
        for line in text.splitlines()
        if line.startswith("| ")
        and (cells := [c.strip() for c in line.strip("|").split("|")])
        and cells[0] != "rate"
    }
    assert set(rows) == {(c["rate"], c["filter"]) for c in result["cells"]}
    for c in result["cells"]:
        lo, hi = c["ci95"]
        want = f"{100 * c['success_rate']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f})"
        if c["filter"] == TINY.baseline and c["success_rate"] < TINY.regime_below:
            want += " *"
        assert rows[(c["rate"], c["filter"])] == want
    # The verdict counts the cells where learning only is below 80 % (rate 1 only).
    assert "- `improved`: in 1 of 2 cells `none` is below 80 %" in text


def test_without_faults_learning_only_follows_the_short_trails(tiny_map):
    _, result = tiny_map
    clean = [c for c in result["cells"] if c["rate"] == 0.0]
    assert all(c["success_rate"] == 1.0 for c in clean)
    v = next(v for v in result["verdicts"] if v["rate"] == 0.0)
    assert not v["in_regime"] and v["gain"] == 0.0 and not v["separated_above"]


def test_every_frame_dropped_fails_every_filter(tiny_map):
    # Rate 1: every frame is dropped (and would carry every other fault), so nothing is seen.
    _, result = tiny_map
    faulty = [c for c in result["cells"] if c["rate"] == 1.0]
    assert all(c["success_rate"] == 0.0 for c in faulty)
    v = next(v for v in result["verdicts"] if v["rate"] == 1.0)
    assert v["in_regime"] and v["baseline_success_rate"] == 0.0


def test_rerun_reads_every_run_from_the_cache(tiny_map, monkeypatch):
    out, result = tiny_map

    def no_runs(args):
        raise AssertionError("a cached run was run again")

    monkeypatch.setattr(ex, "_run_cell", no_runs)
    assert fm.run_fault_map(TINY, out, base=SHORT, progress=False) == result
    # The number of processes is not part of what was run.
    assert fm.run_fault_map(replace(TINY, workers=2), out, base=SHORT, progress=False) == result


def test_verdict_separates_only_when_the_intervals_do():
    def cell(filt: str, k: int) -> dict:
        lo, hi = ex.wilson_interval(k, 60)
        return {
            "rate": 0.2,
            "duration_s": [1.0, 2.0],
            "speed_m_s": 0.6,
            "filter": filt,
            "trails": 60,
            "successes": k,
            "success_rate": k / 60,
            "ci95": [lo, hi],
        }

    grid = replace(fm.FaultMapGrid(), filters=("none", "paper", "improved"))
    # learning only 30 / 60; the improved filter 50 / 60 (separated); the paper's 36 / 60 (not).
    vs = fm._verdicts(grid, [cell("none", 30), cell("paper", 36), cell("improved", 50)])
    by = {v["filter"]: v for v in vs}
    assert by["improved"]["separated_above"] and by["improved"]["in_regime"]
    assert not by["paper"]["separated_above"] and not by["paper"]["separated_below"]
    assert by["paper"]["gain"] == pytest.approx(0.1)
    text = fm.fault_map_markdown(
        replace(grid, rates=(0.2,), durations_s=((1.0, 2.0),)),
        {"cells": [cell("none", 30), cell("paper", 36), cell("improved", 50)], "verdicts": vs},
    )
    assert "**83 %" in text  # the separated win is bold
    assert "50 % (38-62) *" in text  # learning only below 80 % is marked
    assert "`improved`: in 1 of 1 cells" in text and "beats it by separated intervals in 1" in text


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"rates": (1.5,)}, "rates"),
        ({"durations_s": ((2.0, 1.0),)}, "durations_s"),
        ({"speeds_m_s": (0.0,)}, "speeds_m_s"),
        ({"filters": ("paper", "improved")}, "baseline"),
        ({"filters": ("none", "kalman")}, "filters"),
        ({"trails": 0}, "trails"),
    ],
)
def test_bad_grid_names_the_field(change, field):
    with pytest.raises(ConfigError, match=field):
        replace(TINY, **change)


def test_cli_runs_a_map_from_a_config_and_rejects_bad_flags(tmp_path, capsys):
    cfg = tmp_path / "short.yaml"
    cfg.write_text("loop:\n  run_length_m: 4.0\n")
    out = tmp_path / "map"
    rc = main(
        [
            "experiment", "faults", "--out", str(out), "--config", str(cfg), "--trails", "1",
            "--speeds", "0.8", "--rates", "0", "--durations", "0:0.25", "--filters", "none",
            "paper", "--workers", "1", "--quiet",
        ]
    )  # fmt: skip
    assert rc == 0
    said = capsys.readouterr().out
    assert "`paper`: in 0 of 1 cells" in said and "fault_map.md" in said
    assert (out / "fault_map.json").is_file()
    assert main(["experiment", "faults", "--out", str(out), "--durations", "1-2"]) == 1
    assert "MIN:MAX" in capsys.readouterr().err
    assert main(["experiment", "paper", "--out", str(out), "--rates", "0.2"]) == 1
    assert "only apply to 'faults'" in capsys.readouterr().err
    assert main(["experiment", "faults", "--out", str(out), "--docs-copy", str(out / "r.md")]) == 1
    assert "only applies to 'paper'" in capsys.readouterr().err
