import pytest

from trailnav.experiments.grid import wilson_interval


@pytest.mark.parametrize(
    "k, n, lo, hi",
    [(200, 200, 0.9812, 1.0), (0, 200, 0.0, 0.0188), (50, 100, 0.4038, 0.5962)],
)
def test_wilson_interval_matches_reference_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-3) and b == pytest.approx(hi, abs=1e-3)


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
