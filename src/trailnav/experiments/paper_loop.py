"""The paper experiment's closed-loop steps: the CG model on trails, then the ablations.

Each grid is cached run by run under the experiment's ``runs/`` folder
(:func:`~trailnav.experiments.grid.run_grid`), keyed by its whole configuration.

The geometry ablation compares the paper's pixel-space geometry with the metric one. The pixel
space (:class:`~trailnav.config.PixelGeometryConfig`: the fit in pixel columns against the row
index, 0.5 m at half the image width, an offset deviation of 24 px per 160 px) is this
experiment's setting, passed to the paper's two filters through the grid
(``ExperimentConfig.pixel_geometry``), not a setting of the robot.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

from trailnav.config import FILTERS, PixelGeometryConfig, to_dict
from trailnav.experiments.grid import ExperimentConfig, run_grid, summarise
from trailnav.sim.config import SceneConfig
from trailnav.sim.world import ClosedLoopConfig

__all__ = ["STRESS_SCENES", "step_ablations", "step_navigation"]


class Context(Protocol):
    """What a step sees of the experiment's run: its grid, the results so far, its folder."""

    grid: Any  # the PaperGrid
    progress: bool
    results: dict[str, Any]

    def path(self, *parts: str) -> Path:
        """A path in the experiment's folder."""
        ...


def _experiment(ctx: Context, **kw: Any) -> Any:

    g = ctx.grid
    base = ExperimentConfig(
        perceptions=("model",),
        model_path=ctx.results["train"]["CG"]["onnx"],
        seed0=g.seed,
        loop=replace(ClosedLoopConfig(), run_length_m=g.nav_length_m),
        workers=g.workers,
    )
    return replace(base, **kw)


def _grid_rows(ctx: Context, name: str, cfg: Any) -> list[dict[str, Any]]:

    key = hashlib.sha1(json.dumps(to_dict(cfg), sort_keys=True, default=str).encode())
    cache = ctx.path("runs", f"{name}-{key.hexdigest()[:10]}.jsonl")
    results = run_grid(cfg, progress=ctx.progress, cache=cache, desc=name)
    return summarise(results)


STRESS_SCENES: dict[str, dict[str, Any]] = {
    # Every stress feature off, then each on its own, stronger than in the default garden.
    "plain": {"shadows": False, "trail_coloured_grass": False, "occluders": False},
    "shadows": {
        "shadows": True,
        "shadow_rate_per_m": 0.3,
        "shadow_strength": 0.7,
        "trail_coloured_grass": False,
        "occluders": False,
    },
    "trail-coloured grass": {
        "shadows": False,
        "trail_coloured_grass": True,
        "grass_patch_rate_per_m": 0.25,
        "occluders": False,
    },
    "occluders": {
        "shadows": False,
        "trail_coloured_grass": False,
        "occluders": True,
        "occluder_density_per_m": 0.8,
        "occluder_clearance_m": 0.05,
    },
}


def step_navigation(ctx: Context) -> dict[str, Any]:
    """CG model in closed loop: filters x speeds, then filters x stress scenes."""
    g = ctx.grid
    main = _grid_rows(
        ctx,
        "navigation",
        _experiment(ctx, trails=g.nav_trails, speeds_m_s=g.nav_speeds_m_s, filters=tuple(FILTERS)),
    )
    stress: dict[str, list[dict[str, Any]]] = {}
    for scene, kw in STRESS_SCENES.items():
        cfg = _experiment(
            ctx,
            trails=g.stress_trails,
            speeds_m_s=(g.ablation_speed_m_s,),
            filters=tuple(FILTERS),
            scene=SceneConfig(**kw),
        )
        stress[scene] = _grid_rows(ctx, f"stress-{scene.replace(' ', '_')}", cfg)
    return {"main": main, "stress": stress}


def step_ablations(ctx: Context) -> dict[str, Any]:
    """Geometry space, polynomial order, perception rate and latency, one at a time."""
    g = ctx.grid
    base = _experiment(ctx, trails=g.ablation_trails, speeds_m_s=(g.ablation_speed_m_s,))
    nav, loop = base.navigation, base.loop
    out: dict[str, list[dict[str, Any]]] = {}

    def run(name: str, variant: str, cfg: Any) -> None:
        rows = _grid_rows(ctx, f"ablation-{name}-{variant}", cfg)
        for r in rows:
            r["variant"] = variant
        out.setdefault(name, []).extend(rows)

    def nav_with(**kw: Any) -> Any:
        return replace(nav, filter=replace(nav.filter, **kw))

    for space, pixel in (("pixel", PixelGeometryConfig()), ("metric", None)):
        run("geometry", space, replace(base, filters=("none", "paper"), pixel_geometry=pixel))
    for order in (1, 2, 3):
        paper = replace(nav.filter.paper, poly_order=order)
        run(
            "poly_order",
            str(order),
            replace(base, filters=("paper",), navigation=nav_with(paper=paper)),
        )
    for hz in (2.0, 4.0, 8.0):
        run(
            "rate_hz",
            f"{hz:g}",
            replace(base, filters=tuple(FILTERS), loop=replace(loop, perception_hz=hz)),
        )
    for lat in (0.0, 0.1, 0.25):
        run(
            "latency_s",
            f"{lat:g}",
            replace(base, filters=tuple(FILTERS), loop=replace(loop, latency_s=lat)),
        )
    return out
