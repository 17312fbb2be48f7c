"""Grids of closed-loop runs: seeded trails x speeds x filters x perception modes.

Runs go to worker processes; the results are a CSV of runs, a markdown table of success rates
with Wilson 95 % intervals, plots, a JSON summary, the grid's configuration and, for each
(perception, filter, speed), the configuration that ran.

The grid axes are the only place the forward speed, the filter and the filter's latency
compensation are set: :func:`cell_setup` makes each cell's navigation configuration from the
base one (speed and filter from the cell, latency compensation equal to the loop's latency),
and the run uses that configuration as it is.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import multiprocessing as mp
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml
from tqdm import tqdm

from trailnav.config import (
    FILTERS,
    NavigationConfig,
    check_choice,
    check_instance,
    check_int,
    check_pair,
    check_positive,
    check_probability,
    check_str,
    to_dict,
)
from trailnav.errors import ConfigError
from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path
from trailnav.sim.config import SceneConfig
from trailnav.sim.faults import FaultConfig
from trailnav.sim.robot import RobotConfig
from trailnav.sim.world import ClosedLoopConfig, RunResult, run_closed_loop

__all__ = [
    "PERCEPTIONS",
    "Cell",
    "CellSetup",
    "ExperimentConfig",
    "cell_setup",
    "model_segmenter",
    "run_grid",
    "summarise",
    "wilson_interval",
    "write_outputs",
]


@dataclass(frozen=True)
class ExperimentConfig:
    """A grid of closed-loop runs.

    Attributes:
        trails: seeded trails per cell (seeds ``seed0 .. seed0 + trails - 1``; the same trails
            in every cell, so cells differ only in what the grid varies).
        speeds_m_s, filters, perceptions: the grid axes.
        fault_rate: rate of each injected fault in ``oracle+faults`` (see FaultConfig.uniform).
        fault_duration_s: (min, max) length of the false-trail-blob and false-edge episodes.
        model_path: the ONNX model of the ``model`` perception mode (None: the bundled fp32
            model). Frames are rendered at the model's input size and segmented by ONNX
            Runtime with one thread per worker process.
        scene: what stands around the trail (stress features on or off).
        workers: processes (default: all cores).
    """

    trails: int = 20
    seed0: int = 0
    speeds_m_s: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
    filters: tuple[str, ...] = tuple(FILTERS)
    perceptions: tuple[str, ...] = ("oracle",)
    fault_rate: float = 0.2
    fault_duration_s: tuple[float, float] = (0.0, 0.5)
    model_path: str | None = None
    loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    workers: int = 0

    def __post_init__(self) -> None:
        check_int("trails", self.trails, lo=1)
        check_int("seed0", self.seed0, lo=0)
        check_int("workers", self.workers, lo=0)
        for name, allowed in (("perceptions", PERCEPTIONS), ("filters", tuple(FILTERS))):
            values = getattr(self, name)
            if not isinstance(values, tuple | list) or not values:
                raise ConfigError(f"expected at least one of {list(allowed)}", path=name)
            for i, v in enumerate(values):
                check_choice(f"{name}[{i}]", v, allowed)
        if not isinstance(self.speeds_m_s, tuple | list) or not self.speeds_m_s:
            raise ConfigError("expected at least one speed", path="speeds_m_s")
        for i, v in enumerate(self.speeds_m_s):
            check_positive(f"speeds_m_s[{i}]", v)
        check_probability("fault_rate", self.fault_rate)
        check_pair("fault_duration_s", self.fault_duration_s, lo=0.0)
        if self.model_path is not None:
            check_str("model_path", self.model_path, nonempty=True)
        for name, cls in (
            ("loop", ClosedLoopConfig),
            ("scene", SceneConfig),
            ("navigation", NavigationConfig),
            ("robot", RobotConfig),
        ):
            check_instance(name, getattr(self, name), cls)


PERCEPTIONS = ("oracle", "oracle+faults", "model")


@dataclass(frozen=True)
class Cell:
    """One run of the grid."""

    perception: str
    filter: str
    speed_m_s: float
    seed: int


_SEGMENTERS: dict[str, OnnxSegmenter] = {}  # per process: model path -> OnnxSegmenter


def model_segmenter(model_path: str | None, num_threads: int | None = 1) -> OnnxSegmenter:
    """The (cached, per process) ONNX segmenter of the ``model`` perception mode.

    Raises:
        ModelError: the model file is missing, truncated or not a trailnav model.
    """
    path = str(model_path) if model_path else str(bundled_model_path("fp32"))
    seg = _SEGMENTERS.get(path)
    if seg is None:
        seg = OnnxSegmenter(path, num_threads=num_threads)
        _SEGMENTERS[path] = seg
    return seg


@dataclass(frozen=True)
class CellSetup:
    """What one cell runs with: its loop, navigation configuration and faults."""

    loop: ClosedLoopConfig
    navigation: NavigationConfig
    faults: FaultConfig | None


def cell_setup(cfg: ExperimentConfig, perception: str, filter: str, speed_m_s: float) -> CellSetup:
    """The configuration a cell of ``cfg`` runs with.

    The navigation configuration is the grid's with the cell's forward speed and filter, and
    the improved filter's latency compensation set to the loop's latency; ``model`` perception
    renders at the model's input size; ``oracle+faults`` injects the grid's faults.
    """
    nav = cfg.navigation
    nav = replace(
        nav,
        controller=replace(nav.controller, speed_m_s=speed_m_s),
        filter=replace(
            nav.filter,
            kind=filter,  # type: ignore[arg-type]
            improved=replace(nav.filter.improved, latency_s=cfg.loop.latency_s),
        ),
    )
    loop = cfg.loop
    if perception == "model":
        h, w = model_segmenter(cfg.model_path).input_size
        loop = replace(loop, render_width_px=w, render_height_px=h)
    faults = (
        FaultConfig.uniform(cfg.fault_rate, cfg.fault_duration_s)
        if perception == "oracle+faults"
        else None
    )
    return CellSetup(loop, nav, faults)


def _run_cell(args: tuple[ExperimentConfig, Cell]) -> tuple[Cell, RunResult]:
    cfg, cell = args
    setup = cell_setup(cfg, cell.perception, cell.filter, cell.speed_m_s)
    res = run_closed_loop(
        cell.seed,
        setup.loop,
        setup.navigation,
        scene_cfg=cfg.scene,
        robot_cfg=cfg.robot,
        faults=setup.faults,
        segmenter=model_segmenter(cfg.model_path) if cell.perception == "model" else None,
    )
    return cell, res


def cells_of(cfg: ExperimentConfig) -> list[Cell]:
    """Every run of the grid, in a stable order."""
    return [
        Cell(p, f, s, cfg.seed0 + i)
        for p, f, s, i in itertools.product(
            cfg.perceptions, cfg.filters, cfg.speeds_m_s, range(cfg.trails)
        )
    ]


def _load_cache(path: Path) -> dict[Cell, RunResult]:
    """Finished runs recorded in a JSON-lines cache (a torn last line is ignored)."""
    done: dict[Cell, RunResult] = {}
    if not path.is_file():
        return done
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
            done[Cell(**rec["cell"])] = RunResult(**rec["result"])
        except (ValueError, KeyError, TypeError):
            continue  # an interrupted write
    return done


def run_grid(
    cfg: ExperimentConfig,
    progress: bool = True,
    cache: Path | None = None,
    desc: str = "closed-loop runs",
) -> list[tuple[Cell, RunResult]]:
    """Run every cell of the grid in worker processes; results in grid order.

    Args:
        cfg: the grid.
        progress: show a progress bar.
        cache: a JSON-lines file of finished runs: runs found there are not run again, and
            every run is appended as it finishes, so an interrupted grid resumes where it
            stopped. One cache belongs to one configuration (the caller names it so).
        desc: the progress bar's label.
    """
    cells = cells_of(cfg)
    results: dict[Cell, RunResult] = {}
    if cache is not None:
        done = _load_cache(cache)
        results.update({c: done[c] for c in cells if c in done})
    todo = [c for c in cells if c not in results]
    if "model" in cfg.perceptions and todo:
        model_segmenter(cfg.model_path)  # a bad model fails here, before any worker starts
    workers = min(cfg.workers or os.cpu_count() or 1, max(1, len(todo)))
    jobs = [(cfg, c) for c in todo]
    bar = tqdm(total=len(cells), initial=len(results), desc=desc, unit="run", disable=not progress)
    sink = None
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        torn = False
        if cache.is_file() and cache.stat().st_size:
            with cache.open("rb") as fh:
                fh.seek(-1, os.SEEK_END)
                torn = fh.read(1) != b"\n"
        sink = cache.open("a")
        if torn:
            sink.write("\n")  # end an interrupted write, so the next record starts a line

    def finished(cell: Cell, res: RunResult) -> None:
        results[cell] = res
        if sink is not None:
            rec = {"cell": dataclasses.asdict(cell), "result": res.row()}
            sink.write(json.dumps(rec) + "\n")
            sink.flush()
        bar.update()

    try:
        if workers == 1:
            for job in jobs:
                finished(*_run_cell(job))
        elif jobs:
            ctx = mp.get_context("spawn" if os.name == "nt" else "fork")
            with ctx.Pool(workers) as pool:
                for cell, res in pool.imap_unordered(_run_cell, jobs, chunksize=1):
                    finished(cell, res)
    finally:
        bar.close()
        if sink is not None:
            sink.close()
    return [(c, results[c]) for c in cells]


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(results: Iterable[tuple[Cell, RunResult]]) -> list[dict[str, Any]]:
    """One row per (perception, filter, speed) group."""
    groups: dict[tuple[str, str, float], list[RunResult]] = {}
    for cell, res in results:
        groups.setdefault((cell.perception, cell.filter, cell.speed_m_s), []).append(res)
    rows = []
    for (p, f, s), rs in groups.items():
        k = sum(r.success for r in rs)
        lo, hi = wilson_interval(k, len(rs))
        rows.append(
            {
                "perception": p,
                "filter": f,
                "speed_m_s": s,
                "trails": len(rs),
                "successes": k,
                "success_rate": k / len(rs),
                "ci95": [round(lo, 4), round(hi, 4)],
                "mean_distance_m": sum(r.distance_m for r in rs) / len(rs),
                "mean_abs_lateral_m": sum(r.mean_abs_lateral_m for r in rs) / len(rs),
                "max_abs_lateral_m": max(r.max_abs_lateral_m for r in rs),
                "mean_abs_heading_rad": sum(r.mean_abs_heading_rad for r in rs) / len(rs),
                "yaw_jerk_rms_rad_s2": sum(r.yaw_jerk_rms_rad_s2 for r in rs) / len(rs),
                "time_lost_s": sum(r.time_lost_s for r in rs) / len(rs),
                "outcomes": {
                    o: sum(r.outcome == o for r in rs) for o in sorted({r.outcome for r in rs})
                },
            }
        )
    return rows


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The summary as a markdown table."""
    head = (
        "| perception | filter | speed (m/s) | trails | success | 95 % CI | distance (m) "
        "| mean abs lat (m) | max abs lat (m) | mean abs heading (deg) | yaw jerk (rad/s²) "
        "| time lost (s) | failures |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        fails = ", ".join(f"{k} {v}" for k, v in r["outcomes"].items() if k != "success") or "-"
        lines.append(
            f"| {r['perception']} | {r['filter']} | {r['speed_m_s']:.1f} | {r['trails']} "
            f"| {100 * r['success_rate']:.1f} % "
            f"| {100 * r['ci95'][0]:.1f}-{100 * r['ci95'][1]:.1f} % "
            f"| {r['mean_distance_m']:.1f} | {r['mean_abs_lateral_m']:.3f} "
            f"| {r['max_abs_lateral_m']:.3f} | {math.degrees(r['mean_abs_heading_rad']):.1f} "
            f"| {r['yaw_jerk_rms_rad_s2']:.2f} | {r['time_lost_s']:.2f} | {fails} |"
        )
    return head + "\n".join(lines) + "\n"


def write_outputs(
    cfg: ExperimentConfig, results: list[tuple[Cell, RunResult]], out_dir: Path
) -> list[dict[str, Any]]:
    """Write runs.csv, summary.md, summary.json, config.yaml, configs/ and plots into ``out_dir``.

    ``config.yaml`` is the grid; ``configs/PERCEPTION_FILTER_SPEED.yaml`` the loop, navigation
    configuration and faults each group of runs ran with (:func:`cell_setup`).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = summarise(results)
    with (out_dir / "runs.csv").open("w", newline="") as fh:
        writer: csv.DictWriter[str] | None = None
        for cell, res in results:
            row = {
                "perception": cell.perception,
                "filter": cell.filter,
                "speed_m_s": cell.speed_m_s,
            }
            row.update(res.row())
            if writer is None:
                writer = csv.DictWriter(fh, fieldnames=list(row))
                writer.writeheader()
            writer.writerow(row)
    (out_dir / "summary.md").write_text(markdown_table(rows))
    (out_dir / "summary.json").write_text(json.dumps({"groups": rows}, indent=2))
    (out_dir / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    ran = out_dir / "configs"
    ran.mkdir(exist_ok=True)
    for p, f, v in sorted({(c.perception, c.filter, c.speed_m_s) for c, _ in results}):
        setup = cell_setup(cfg, p, f, v)
        text = yaml.safe_dump(to_dict(setup), sort_keys=False)
        (ran / f"{p}_{f}_{v:g}.yaml").write_text(text)
    plot_success(rows, out_dir / "success_vs_speed.png")
    return rows


def plot_success(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Success rate against speed, one line per (perception, filter), with 95 % intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    keys = sorted({(r["perception"], r["filter"]) for r in rows})
    for p, f in keys:
        rs = sorted(
            (r for r in rows if r["perception"] == p and r["filter"] == f),
            key=lambda r: r["speed_m_s"],
        )
        xs = [r["speed_m_s"] for r in rs]
        ys = [100 * r["success_rate"] for r in rs]
        lo = [100 * (r["success_rate"] - r["ci95"][0]) for r in rs]
        hi = [100 * (r["ci95"][1] - r["success_rate"]) for r in rs]
        ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=f"{p} / {f}")
    ax.set_xlabel("forward speed (m/s)")
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
