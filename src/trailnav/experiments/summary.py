"""The summary of a grid's runs: success rates with Wilson 95 % intervals, a table, a plot."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from trailnav.sim.world import RunResult

__all__ = ["markdown_table", "plot_success", "summarise", "wilson_interval"]


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(results: Iterable[tuple[Any, RunResult]]) -> list[dict[str, Any]]:
    """One row per (perception, filter, speed) group.

    ``wrong_branch_rate`` is the fraction of the group's trails whose run ended on a fork's
    decoy (``wrong_branch``; 0 on trails without forks).
    """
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
                "wrong_branch_rate": sum(r.outcome == "wrong_branch" for r in rs) / len(rs),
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
        "| time lost (s) | wrong branch | failures |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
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
            f"| {r['yaw_jerk_rms_rad_s2']:.2f} | {r['time_lost_s']:.2f} "
            f"| {100 * r['wrong_branch_rate']:.1f} % | {fails} |"
        )
    return head + "\n".join(lines) + "\n"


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
