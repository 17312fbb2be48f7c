"""``trailnav experiment faults``: where, over fault rate and episode length, a filter pays.

A temporal filter of the trail estimate (the paper's compensation, trailnav's improved filter)
is there for the frames that mislead. Whether it beats learning only (no filter) depends on two
things the injected faults vary (:class:`~trailnav.sim.faults.FaultConfig`): how often a fault
starts, and how long a false trail blob or false edge stays in view. This experiment runs the
whole map, rate x episode length x filter, on the same seeded trails, and says for every cell
whether learning only is in trouble there (below ``regime_below``, 80 % of trails by default)
and whether each filter beats it by a margin the 95 % intervals separate.

Each cell's closed-loop runs are cached one by one under ``out/runs/`` (named by a hash of the
cell's configuration), so an interrupted map resumes and a rerun reruns nothing.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from trailnav.config import (
    FILTERS,
    FilterKind,
    check_choice,
    check_int,
    check_pair,
    check_positive,
    check_probability,
    to_dict,
)
from trailnav.errors import ConfigError
from trailnav.experiments.grid import ExperimentConfig, run_grid, summarise

__all__ = ["QUICK_FAULT_MAP", "FaultMapGrid", "fault_map_markdown", "run_fault_map"]


@dataclass(frozen=True)
class FaultMapGrid:
    """The axes of the fault map.

    Attributes:
        trails: seeded trails per cell (seeds ``seed0 ..``; the same trails in every cell).
        seed0: the first trail seed.
        speeds_m_s: forward speeds.
        rates: per-frame rate of each fault (:meth:`~trailnav.sim.faults.FaultConfig.uniform`).
        durations_s: (min, max) length of the false-trail-blob and false-edge episodes.
        filters: path filters; ``baseline`` must be among them.
        baseline: the filter the others are compared with (learning only).
        regime_below: the baseline's success rate below which a filter is needed: a cell where
            the baseline succeeds less often is "in the regime".
        workers: processes (0: all cores).
    """

    trails: int = 60
    seed0: int = 0
    speeds_m_s: tuple[float, ...] = (0.6,)
    rates: tuple[float, ...] = (0.1, 0.2, 0.3, 0.5)
    durations_s: tuple[tuple[float, float], ...] = (
        (0.0, 0.25),
        (0.25, 0.75),
        (0.5, 1.0),
        (1.0, 2.0),
    )
    filters: tuple[FilterKind, ...] = tuple(FILTERS)
    baseline: str = "none"
    regime_below: float = 0.8
    workers: int = 0

    def __post_init__(self) -> None:
        check_int("trails", self.trails, lo=1)
        check_int("seed0", self.seed0, lo=0)
        check_int("workers", self.workers, lo=0)
        check_probability("regime_below", self.regime_below)
        for name in ("speeds_m_s", "rates", "durations_s", "filters"):
            v = getattr(self, name)
            if not isinstance(v, tuple | list) or not v:
                raise ConfigError("expected at least one value", path=name)
        for i, v in enumerate(self.speeds_m_s):
            check_positive(f"speeds_m_s[{i}]", v)
        for i, r in enumerate(self.rates):
            check_probability(f"rates[{i}]", r)
        for i, d in enumerate(self.durations_s):
            check_pair(f"durations_s[{i}]", d, lo=0.0)
        for i, f in enumerate(self.filters):
            check_choice(f"filters[{i}]", f, tuple(FILTERS))
        if self.baseline not in self.filters:
            raise ConfigError(
                f"{self.baseline!r} must be one of the filters {list(self.filters)} (the map "
                "compares each filter with it)",
                path="baseline",
            )


QUICK_FAULT_MAP = FaultMapGrid(trails=4, rates=(0.2, 0.5), durations_s=((0.0, 0.25), (1.0, 2.0)))


def _duration_tag(d: tuple[float, float]) -> str:
    return f"{d[0]:g}-{d[1]:g} s"


def run_fault_map(
    grid: FaultMapGrid,
    out: Path,
    base: ExperimentConfig | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the map; write ``fault_map.md``, ``fault_map.json`` and a figure.

    Args:
        grid: the axes.
        out: output folder (resumable).
        base: everything else of every run (closed loop, scene, robot, navigation); the
            grid's axes replace its trails, speeds, filters, perception and faults.
        progress: show progress bars.

    Returns:
        ``{"cells": [...], "verdicts": [...]}``: one cell per (rate, duration, speed, filter)
        with its success rate and Wilson 95 % interval; one verdict per (rate, duration, speed,
        filter other than the baseline): the gain over the baseline, whether the intervals
        separate, and whether the baseline is in the regime (below ``regime_below``).
    """
    base = base or ExperimentConfig()
    out.mkdir(parents=True, exist_ok=True)
    cells: list[dict[str, Any]] = []
    for rate in grid.rates:
        for dur in grid.durations_s:
            cfg = replace(
                base,
                trails=grid.trails,
                seed0=grid.seed0,
                speeds_m_s=grid.speeds_m_s,
                filters=grid.filters,
                perceptions=("oracle+faults",),
                fault_rate=rate,
                fault_duration_s=dur,
                workers=grid.workers,
            )
            # The runs, not how many processes made them, name the cache.
            canon = json.dumps(to_dict(replace(cfg, workers=0)), sort_keys=True, default=str)
            key = hashlib.sha1(canon.encode())
            cache = (
                out / "runs" / f"rate{rate:g}_dur{dur[0]:g}-{dur[1]:g}-{key.hexdigest()[:10]}.jsonl"
            )
            desc = f"rate {rate:g}, episodes {_duration_tag(dur)}"
            for row in summarise(run_grid(cfg, progress=progress, cache=cache, desc=desc)):
                cells.append(
                    {
                        "rate": rate,
                        "duration_s": list(dur),
                        "speed_m_s": row["speed_m_s"],
                        "filter": row["filter"],
                        "trails": row["trails"],
                        "successes": row["successes"],
                        "success_rate": row["success_rate"],
                        "ci95": row["ci95"],
                    }
                )
    result = {"cells": cells, "verdicts": _verdicts(grid, cells)}
    (out / "fault_map.json").write_text(json.dumps(result, indent=2))
    (out / "fault_map.md").write_text(fault_map_markdown(grid, result))
    _plot(grid, result, out / "fault_map.png")
    return result


def _key(d: dict[str, Any]) -> tuple[float, tuple[float, ...], float, str]:
    """(rate, duration, speed, filter) of a cell or a verdict."""
    return (d["rate"], tuple(d["duration_s"]), d["speed_m_s"], d["filter"])


def _verdicts(grid: FaultMapGrid, cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by = {_key(c): c for c in cells}
    out = []
    for (rate, dur, speed, filt), c in by.items():
        if filt == grid.baseline:
            continue
        b = by[(rate, dur, speed, grid.baseline)]
        out.append(
            {
                "rate": rate,
                "duration_s": list(dur),
                "speed_m_s": speed,
                "filter": filt,
                "gain": c["success_rate"] - b["success_rate"],
                "baseline_success_rate": b["success_rate"],
                "in_regime": b["success_rate"] < grid.regime_below,
                "separated_above": c["ci95"][0] > b["ci95"][1],
                "separated_below": c["ci95"][1] < b["ci95"][0],
            }
        )
    return out


def fault_map_markdown(grid: FaultMapGrid, result: dict[str, Any]) -> str:
    """Tables of success per (rate, duration), one per speed, and the verdict in words."""
    cells = {_key(c): c for c in result["cells"]}
    verdicts = {_key(v): v for v in result["verdicts"]}
    lines = [
        "# Fault map",
        "",
        f"Success over {grid.trails} trails (seeds {grid.seed0}-{grid.seed0 + grid.trails - 1}) "
        "with the four injected faults (false trail blob, false edge, missing chunk, dropped "
        "frame) each at the rate of its row; blob and false-edge episodes last the row's "
        "duration. Wilson 95 % intervals. **bold**: the filter beats "
        f"`{grid.baseline}` by intervals that separate; _italic_: below it, separated. "
        f"A cell whose `{grid.baseline}` succeeds on fewer than "
        f"{100 * grid.regime_below:.0f} % of trails is marked with *.",
        "",
    ]
    durs = grid.durations_s
    for speed in grid.speeds_m_s:
        lines += [
            f"## {speed:g} m/s",
            "",
            "| rate | filter | " + " | ".join(_duration_tag(d) for d in durs) + " |",
            "|---|---|" + "---|" * len(durs),
        ]
        for rate in grid.rates:
            for filt in grid.filters:
                row = []
                for d in durs:
                    c = cells[(rate, d, speed, filt)]
                    v = verdicts.get((rate, d, speed, filt))  # None: the baseline's own cell
                    txt = (
                        f"{100 * c['success_rate']:.0f} % "
                        f"({100 * c['ci95'][0]:.0f}-{100 * c['ci95'][1]:.0f})"
                    )
                    if v is not None and v["separated_above"]:
                        txt = f"**{txt}**"
                    elif v is not None and v["separated_below"]:
                        txt = f"_{txt}_"
                    if v is None and c["success_rate"] < grid.regime_below:
                        txt += " *"
                    row.append(txt)
                lines.append(f"| {rate:g} | {filt} | " + " | ".join(row) + " |")
        lines.append("")
    lines += ["## Verdict", ""]
    for filt in grid.filters:
        if filt == grid.baseline:
            continue
        vs = [v for v in result["verdicts"] if v["filter"] == filt]
        regime = [v for v in vs if v["in_regime"]]
        wins = [v for v in regime if v["separated_above"]]
        lines.append(
            f"- `{filt}`: in {len(regime)} of {len(vs)} cells `{grid.baseline}` is below "
            f"{100 * grid.regime_below:.0f} %; there `{filt}` beats it by separated intervals "
            f"in {len(wins)}"
            + (
                " ("
                + "; ".join(
                    f"rate {v['rate']:g}, {_duration_tag(tuple(v['duration_s']))}, "
                    f"{v['speed_m_s']:g} m/s"
                    for v in wins
                )
                + ")"
                if wins
                else ""
            )
            + f"; it is below `{grid.baseline}` by separated intervals in "
            f"{sum(v['separated_below'] for v in vs)} of {len(vs)} cells."
        )
    return "\n".join(lines) + "\n"


def _plot(grid: FaultMapGrid, result: dict[str, Any], path: Path) -> None:
    """Gain over the baseline (percentage points) per filter, rate x duration, first speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    others = [f for f in grid.filters if f != grid.baseline]
    if not others:
        return
    speed = grid.speeds_m_s[0]
    fig, axes = plt.subplots(
        1, len(others), figsize=(4.6 * len(others), 3.8), dpi=120, constrained_layout=True
    )
    axes = np.atleast_1d(axes)
    vmax = 50.0
    for ax, filt in zip(axes, others, strict=True):
        gain = np.zeros((len(grid.rates), len(grid.durations_s)))
        for v in result["verdicts"]:
            if v["filter"] == filt and v["speed_m_s"] == speed:
                i = grid.rates.index(v["rate"])
                j = grid.durations_s.index(tuple(v["duration_s"]))
                gain[i, j] = 100 * v["gain"]
        im = ax.imshow(gain, cmap="RdBu", vmin=-vmax, vmax=vmax, origin="lower", aspect="auto")
        for i in range(gain.shape[0]):
            for j in range(gain.shape[1]):
                ax.text(j, i, f"{gain[i, j]:+.0f}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(grid.durations_s)), [f"{a:g}-{b:g}" for a, b in grid.durations_s])
        ax.set_yticks(range(len(grid.rates)), [f"{r:g}" for r in grid.rates])
        ax.set_xlabel("blob / false-edge episode length (s)")
        ax.set_ylabel("fault rate")
        ax.set_title(f"{filt} minus {grid.baseline}, {speed:g} m/s", fontsize=9)
    fig.colorbar(im, ax=list(axes), shrink=0.8, label="success gain (points)")
    fig.savefig(path)
    plt.close(fig)
