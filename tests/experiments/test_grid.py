import pytest

from trailnav.experiments.grid import wilson_interval


@pytest.mark.parametrize(
    "k, n, lo, hi",
    [(200, 200, 0.9812, 1.0), (0, 200, 0.0, 0.0188), (50, 100, 0.4038, 0.5962)],
)
def test_wilson_interval_matches_reference_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-3) and b == pytest.approx(hi, abs=1e-3)


def test_every_summary_group_has_its_wrong_branch_rate():
    from trailnav.experiments.grid import Cell, markdown_table, summarise
    from trailnav.sim.world import RunResult

    def run(seed, outcome):
        return RunResult(
            seed, outcome == "success", outcome, 5.0, 9.0, 0.1, 0.3, 0.05, 1.0, 0, 36, 0
        )

    outcomes = {"improved": ["success", "wrong_branch", "left_trail", "wrong_branch"]}
    outcomes["paper"] = ["success", "stuck", "left_trail", "timeout"]
    results = [
        (Cell("oracle", f, 0.6, i), run(i, o))
        for f, os in outcomes.items()
        for i, o in enumerate(os)
    ]
    rows = {r["filter"]: r for r in summarise(results)}
    assert rows["improved"]["wrong_branch_rate"] == 0.5
    assert rows["paper"]["wrong_branch_rate"] == 0.0
    assert rows["improved"]["outcomes"]["wrong_branch"] == 2
    lines = markdown_table(list(rows.values())).splitlines()
    assert lines[0].split("|")[-3].strip() == "wrong branch"
    assert [line.split("|")[-3].strip() for line in lines[2:]] == ["50.0 %", "0.0 %"]


def test_run_grid_cache_resumes_an_interrupted_grid(tmp_path):
    """Finished runs are read back, a torn last line is ignored, only the rest is run."""
    from dataclasses import replace

    from trailnav.experiments.grid import ExperimentConfig, run_grid
    from trailnav.sim.world import ClosedLoopConfig

    cfg = ExperimentConfig(
        trails=3,
        speeds_m_s=(0.8,),
        filters=("improved",),
        loop=replace(ClosedLoopConfig(), run_length_m=3.0),
        workers=1,
    )
    cache = tmp_path / "runs.jsonl"
    first = run_grid(cfg, progress=False, cache=cache)
    lines = cache.read_text().splitlines()
    assert len(lines) == 3
    cache.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # killed mid-write
    again = run_grid(cfg, progress=False, cache=cache)
    assert [r.row() for _, r in again] == [r.row() for _, r in first]
    assert len(cache.read_text().splitlines()) == 1 + 1 + 2  # kept, torn, two re-run


def test_every_run_of_a_grid_gets_the_grids_scene(monkeypatch):
    from trailnav.experiments import grid as ex
    from trailnav.sim.config import SceneConfig

    seen = []
    real = ex.run_closed_loop

    def spy(*args, **kwargs):
        seen.append(kwargs["scene_cfg"])
        return real(*args, **kwargs)

    monkeypatch.setattr(ex, "run_closed_loop", spy)
    scene = SceneConfig(shadows=False, occluders=False, trail_coloured_grass=False)
    from dataclasses import replace

    from trailnav.sim.world import ClosedLoopConfig

    cfg = ex.ExperimentConfig(
        trails=2,
        speeds_m_s=(0.8,),
        filters=("none",),
        scene=scene,
        loop=replace(ClosedLoopConfig(), run_length_m=2.0),
        workers=1,
    )
    ex.run_grid(cfg, progress=False)
    assert seen == [scene, scene]


def test_saved_configs_are_the_configs_that_ran(monkeypatch, tmp_path):
    """Each (perception, filter, speed) group saves the navigation config its runs used."""
    from dataclasses import replace

    import yaml

    from trailnav.config import NavigationConfig, from_dict
    from trailnav.experiments import grid as ex
    from trailnav.sim.world import ClosedLoopConfig

    ran = {}
    real = ex.run_closed_loop

    def spy(seed, loop, nav, **kwargs):
        ran[(nav.filter.kind, nav.controller.speed_m_s)] = nav
        return real(seed, loop, nav, **kwargs)

    monkeypatch.setattr(ex, "run_closed_loop", spy)
    cfg = ex.ExperimentConfig(
        trails=1,
        speeds_m_s=(0.4, 0.9),
        filters=("none", "improved"),
        loop=replace(ClosedLoopConfig(), run_length_m=1.0, latency_s=0.2),
        workers=1,
    )
    ex.write_outputs(cfg, ex.run_grid(cfg, progress=False), tmp_path)
    saved = sorted(p.name for p in (tmp_path / "configs").iterdir())
    assert saved == [
        "oracle_improved_0.4.yaml",
        "oracle_improved_0.9.yaml",
        "oracle_none_0.4.yaml",
        "oracle_none_0.9.yaml",
    ]
    assert len(ran) == 4
    for (kind, speed), nav in ran.items():
        data = yaml.safe_load((tmp_path / "configs" / f"oracle_{kind}_{speed:g}.yaml").read_text())
        loaded = from_dict(NavigationConfig, data["navigation"])
        assert loaded == nav
        assert loaded.controller.speed_m_s == speed and loaded.filter.kind == kind
        assert loaded.filter.improved.latency_s == 0.2  # the loop's latency, compensated
        assert data["loop"]["latency_s"] == 0.2 and data["faults"] is None


def test_the_saved_grid_config_is_complete_and_holds_only_what_ran(monkeypatch, tmp_path):
    """config.yaml has the trail, the trot and the code version, and no setting no cell ran."""
    from dataclasses import replace

    import yaml

    import trailnav
    from trailnav.experiments import grid as ex
    from trailnav.sim.config import TrailConfig, TrotConfig
    from trailnav.sim.world import ClosedLoopConfig

    seen = []
    real = ex.run_closed_loop

    def spy(seed, loop, nav, **kwargs):
        seen.append((kwargs["trail_cfg"], kwargs["trot"], kwargs["pixel"]))
        return real(seed, loop, nav, **kwargs)

    monkeypatch.setattr(ex, "run_closed_loop", spy)
    trail, trot = TrailConfig(max_width_m=1.5), TrotConfig(frequency_hz=3.0)
    cfg = ex.ExperimentConfig(
        trails=1,
        speeds_m_s=(0.5,),
        filters=("improved",),
        loop=replace(ClosedLoopConfig(), run_length_m=1.0, latency_s=0.15),
        trail=trail,
        trot=trot,
        workers=1,
    )
    ex.write_outputs(cfg, ex.run_grid(cfg, progress=False), tmp_path)
    assert seen == [(trail, trot, None)]  # the grid's trail and trot are what ran
    saved = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert saved["code_version"] == ex.code_version()
    assert saved["code_version"].startswith(trailnav.__version__)
    assert saved["trot"]["frequency_hz"] == 3.0 and saved["trail"]["max_width_m"] == 1.5
    # set per cell (configs/ has them), by the loop, or not run at all: not in the grid's file
    nav = saved["navigation"]
    assert "speed_m_s" not in nav["controller"] and "kind" not in nav["filter"]
    assert "latency_s" not in nav["filter"]["improved"] and "length_m" not in saved["trail"]
    assert not {"fault_rate", "fault_duration_s", "model_path"} & set(saved)
    assert saved["speeds_m_s"] == [0.5] and saved["loop"]["latency_s"] == 0.15
    # read back, the grid runs every cell as it ran
    again = ex.load_experiment(tmp_path / "config.yaml")
    assert ex.cell_setup(again, "oracle", "improved", 0.5) == ex.cell_setup(
        cfg, "oracle", "improved", 0.5
    )
    cell = yaml.safe_load((tmp_path / "configs" / "oracle_improved_0.5.yaml").read_text())
    assert cell["code_version"] == saved["code_version"]
    assert cell["trot"] == saved["trot"] and cell["trail"] == saved["trail"]
    assert cell["navigation"]["controller"]["speed_m_s"] == 0.5


def test_the_pixel_geometry_is_the_experiments_and_reaches_the_paper_filter(monkeypatch):
    from dataclasses import replace

    from trailnav.config import PixelGeometryConfig
    from trailnav.experiments import grid as ex
    from trailnav.navigation.filters.compensation import PaperCompensation
    from trailnav.navigation.pipeline import NavigationPipeline
    from trailnav.sim.world import ClosedLoopConfig

    filters = []
    real = NavigationPipeline.__init__

    def spy(self, *args, **kwargs):
        real(self, *args, **kwargs)
        filters.append(self.planner.filter)

    monkeypatch.setattr(NavigationPipeline, "__init__", spy)
    pixel = PixelGeometryConfig(pixel_offset_scale_m=0.4)
    cfg = ex.ExperimentConfig(
        trails=1,
        speeds_m_s=(0.5,),
        filters=("paper",),
        loop=replace(ClosedLoopConfig(), run_length_m=1.0),
        pixel_geometry=pixel,
        workers=1,
    )
    ex.run_grid(cfg, progress=False)
    (paper,) = filters
    assert isinstance(paper, PaperCompensation) and paper.pixel is pixel
    assert ex.saved_config(cfg)["pixel_geometry"] == {
        "pixel_offset_scale_m": 0.4,
        "sigma_offset_px": 24.0,
    }
