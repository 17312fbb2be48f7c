"""Grids of closed-loop runs: seeded trails x speeds x filters x perception modes.

Runs go to worker processes; the results are a CSV of runs, a markdown table of success rates
with Wilson 95 % intervals, plots, a JSON summary, the grid's configuration and, for each
(perception, filter, speed), the configuration that ran.

The grid axes are the only place the forward speed, the filter and the filter's latency
compensation are set: :func:`cell_setup` makes each cell's navigation configuration from the
base one (speed and filter from the cell, latency compensation equal to the loop's latency),
and the run uses that configuration as it is. The saved configurations hold every setting the
runs used (the trail's and the trot's too) and the code version, and none that no run used
(:func:`saved_config`).
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import logging
import multiprocessing as mp
import os
import subprocess
import typing
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import yaml
from tqdm import tqdm

import trailnav
from trailnav.config import (
    FILTERS,
    ControllerConfig,
    FilterKind,
    NavigationConfig,
    PixelGeometryConfig,
    check_params,
    from_dict,
    param,
    to_dict,
)
from trailnav.config.params import declared
from trailnav.config.yamlfile import read_yaml
from trailnav.errors import ConfigError
from trailnav.experiments.summary import markdown_table, plot_success, summarise, wilson_interval
from trailnav.navigation.pipeline import Segmenter
from trailnav.segmentation.backends import OnnxSegmenter, bundled_model_path
from trailnav.sim.config import SceneConfig, TrailConfig, TrotConfig
from trailnav.sim.faults import FaultConfig
from trailnav.sim.robot import RobotConfig
from trailnav.sim.world import ClosedLoopConfig, RunResult, run_closed_loop

__all__ = [
    "PERCEPTIONS",
    "Cell",
    "CellSetup",
    "ExperimentConfig",
    "cell_setup",
    "code_version",
    "load_experiment",
    "markdown_table",
    "model_segmenter",
    "run_grid",
    "saved_config",
    "summarise",
    "wilson_interval",
    "write_outputs",
]

log = logging.getLogger(__name__)

Perception = Literal["oracle", "oracle+faults", "model"]
PERCEPTIONS: tuple[str, ...] = typing.get_args(Perception)


@dataclass(frozen=True)
class ExperimentConfig:
    """A grid of closed-loop runs.

    Attributes:
        trails: the seeds are ``seed0 .. seed0 + trails - 1``, the same trails in every cell, so
            cells differ only in what the grid varies.
        model_path: frames are rendered at the model's input size and segmented by ONNX
            Runtime with one thread per worker process.
        loop, scene, navigation, robot, trail, trot: what every run of the grid runs with
            (its speed, filter and latency compensation set per cell, and the trail's length
            from the loop's ``run_length_m``).
        pixel_geometry: the paper's pixel-space geometry for the paper's two filters (the paper
            experiment's geometry ablation); None: the robot's metric geometry.
    """

    trails: int = param(20, "", (1, None), help="seeded trails per cell")
    seed0: int = param(0, "", (0, None), help="the first trail seed")
    speeds_m_s: tuple[float, ...] = param(
        (0.2, 0.4, 0.6, 0.8, 1.0),
        like=declared(ControllerConfig, "speed_m_s"),
        nonempty=True,
        help="forward speeds, each a cell's controller speed",
    )
    filters: tuple[FilterKind, ...] = param(
        tuple(FILTERS),
        nonempty=True,
        help="path filters to compare",
    )
    perceptions: tuple[Perception, ...] = param(
        ("oracle",),
        nonempty=True,
        help="perception modes: oracle (rendered labels), oracle+faults, model (a segmenter "
        "on the rendered RGB frames)",
    )
    fault_rate: float = param(0.2, "", (0.0, 1.0), help="rate of each fault in oracle+faults")
    fault_duration_s: tuple[float, float] = param(
        (0.0, 0.5),
        "s",
        (0.0, 10.0),
        help="length range (min, max) of the false-trail and false-edge episodes",
    )
    model_path: str | None = param(
        None,
        nonempty=True,
        help="ONNX model of the model perception mode (unset: the bundled fp32 model)",
    )
    loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    trail: TrailConfig = field(default_factory=TrailConfig)
    trot: TrotConfig = field(default_factory=TrotConfig)
    pixel_geometry: PixelGeometryConfig | None = param(
        None, help="the paper's pixel-space geometry for its filters (unset: metric)"
    )
    workers: int = param(0, "", (0, None), help="processes (0: all cores)")

    def __post_init__(self) -> None:
        check_params(self)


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
    """Everything one cell runs with, but the seed: what :meth:`run` passes to the closed loop.

    ``model_path`` is set only for ``model`` perception, ``faults`` only for ``oracle+faults``.
    """

    loop: ClosedLoopConfig
    navigation: NavigationConfig
    faults: FaultConfig | None
    scene: SceneConfig
    robot: RobotConfig
    trail: TrailConfig
    trot: TrotConfig
    pixel_geometry: PixelGeometryConfig | None
    model_path: str | None

    def run(self, seed: int, segmenter: Segmenter | None = None, **hooks: Any) -> RunResult:
        """The closed-loop run of trail ``seed`` (``hooks``: ``record``, ``on_step``).

        ``model`` perception segments with ``segmenter``, by default :func:`model_segmenter`
        of ``model_path``.
        """
        if segmenter is None and self.model_path is not None:
            segmenter = model_segmenter(self.model_path)
        return run_closed_loop(
            seed,
            self.loop,
            self.navigation,
            trail_cfg=self.trail,
            scene_cfg=self.scene,
            robot_cfg=self.robot,
            faults=self.faults,
            trot=self.trot,
            segmenter=segmenter,
            pixel=self.pixel_geometry,
            **hooks,
        )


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
    model_path = None
    if perception == "model":
        model_path = cfg.model_path or str(bundled_model_path("fp32"))
        h, w = model_segmenter(model_path).input_size
        loop = replace(loop, render_width_px=w, render_height_px=h)
    faults = None
    if perception == "oracle+faults":
        faults = FaultConfig.uniform(cfg.fault_rate, cfg.fault_duration_s)
    world = (cfg.scene, cfg.robot, cfg.trail, cfg.trot, cfg.pixel_geometry)
    return CellSetup(loop, nav, faults, *world, model_path)


def _run_cell(args: tuple[ExperimentConfig, Cell]) -> tuple[Cell, RunResult]:
    cfg, cell = args
    setup = cell_setup(cfg, cell.perception, cell.filter, cell.speed_m_s)
    return cell, setup.run(cell.seed)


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


def code_version() -> str:
    """The version of the code that runs: trailnav's, with ``git describe`` of its checkout.

    ``0.1.0 (v0.1.0-12-gabc1234-dirty)`` from a git checkout, ``0.1.0`` from an installed
    package (or where git cannot say).
    """
    root = Path(trailnav.__file__).resolve().parents[2]
    described = ""
    if (root / ".git").exists():
        try:
            described = subprocess.run(
                ["git", "-C", str(root), "describe", "--always", "--dirty", "--tags"],
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            ).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            described = ""
    return f"{trailnav.__version__} ({described})" if described else trailnav.__version__


# Settings of a grid that each cell sets itself (configs/ holds each cell's value), and the
# trail's length, which the loop's run_length_m sets (plus a margin beyond the finish).
_SET_PER_CELL = (
    ("navigation", "controller", "speed_m_s"),
    ("navigation", "filter", "kind"),
    ("navigation", "filter", "improved", "latency_s"),
    ("trail", "length_m"),
)


def _drop(data: dict[str, Any], keys: tuple[str, ...]) -> None:
    node = data
    for k in keys[:-1]:
        node = node[k]
    node.pop(keys[-1], None)


def saved_config(cfg: ExperimentConfig) -> dict[str, Any]:
    """The grid's configuration as it ran, with the code version, for ``config.yaml``.

    Every setting the runs used is there (the loop, scene, navigation, robot, trail and trot
    configurations); the ones no run used are not: the speed, filter and latency compensation
    each cell sets itself (``configs/`` has them), the trail's length (the loop's
    ``run_length_m`` sets it), the fault settings without ``oracle+faults`` and the model
    without ``model`` perception. :func:`load_experiment` reads it back.
    """
    data = to_dict(cfg)
    for keys in _SET_PER_CELL:
        _drop(data, keys)
    if "oracle+faults" not in cfg.perceptions:
        del data["fault_rate"], data["fault_duration_s"]
    if "model" not in cfg.perceptions:
        del data["model_path"]
    return {"code_version": code_version(), **data}


def load_experiment(path: str | Path) -> ExperimentConfig:
    """An :class:`ExperimentConfig` from a YAML file, a grid's saved ``config.yaml`` included.

    The saved ``code_version`` is not a setting: it is logged when it is not this code's.

    Raises:
        ConfigError: naming the file and the field.
    """
    data = read_yaml(path)
    if data is None:
        data = {}
    if isinstance(data, dict) and "code_version" in data:
        data = dict(data)
        saved = data.pop("code_version")
        if saved != code_version():
            log.warning("%s was written by trailnav %s; this is %s", path, saved, code_version())
    try:
        return from_dict(ExperimentConfig, data)
    except ConfigError as err:
        raise err.in_file(path) from err


def write_outputs(
    cfg: ExperimentConfig, results: list[tuple[Cell, RunResult]], out_dir: Path
) -> list[dict[str, Any]]:
    """Write runs.csv, summary.md, summary.json, config.yaml, configs/ and plots into ``out_dir``.

    ``config.yaml`` is the grid (:func:`saved_config`); ``configs/PERCEPTION_FILTER_SPEED.yaml``
    everything each group of runs ran with (:func:`cell_setup`), with the code version.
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
    (out_dir / "config.yaml").write_text(yaml.safe_dump(saved_config(cfg), sort_keys=False))
    ran = out_dir / "configs"
    ran.mkdir(exist_ok=True)
    version = code_version()
    for p, f, v in sorted({(c.perception, c.filter, c.speed_m_s) for c, _ in results}):
        data = to_dict(cell_setup(cfg, p, f, v))
        _drop(data, ("trail", "length_m"))
        text = yaml.safe_dump({"code_version": version, **data}, sort_keys=False)
        (ran / f"{p}_{f}_{v:g}.yaml").write_text(text)
    plot_success(rows, out_dir / "success_vs_speed.png")
    return rows
