"""The paper experiment's report: ``report.md`` with its tables and figures.

Every statement that compares two methods is made from the numbers, by rule: a difference is
called one only when the two 95 % (Wilson) intervals do not overlap; otherwise the report says
that the runs do not separate them. Where the result contradicts the paper, it says so.
"""

from __future__ import annotations

import os
import platform
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from trailnav.config import FILTERS
from trailnav.experiments.grid import plot_success
from trailnav.training.plots import plot_losses

__all__ = ["compare", "write_report"]

PAPER_MODELS = ("C", "G", "CG")


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _ci(r: dict[str, Any]) -> str:
    lo, hi = r["ci95"]
    return f"{100 * lo:.0f}-{100 * hi:.0f} %"


def compare(a: dict[str, Any], b: dict[str, Any]) -> str:
    """``"higher"``, ``"lower"`` or ``"not separated"``: a's success rate against b's.

    >>> lo = {"success_rate": 0.5, "ci95": [0.4, 0.6]}
    >>> compare({"success_rate": 0.9, "ci95": [0.8, 0.95]}, lo)
    'higher'
    >>> compare({"success_rate": 0.9, "ci95": [0.5, 0.95]}, lo)
    'not separated'
    """
    if a["ci95"][0] > b["ci95"][1]:
        return "higher"
    if a["ci95"][1] < b["ci95"][0]:
        return "lower"
    return "not separated"


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{os.cpu_count()} CPU cores ({cpu}), Python {platform.python_version()}, "
        f"{platform.system()}; no GPU was used"
    )


def _plot_iou_speed(seg: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    for i, m in enumerate(PAPER_MODELS):
        pts = sorted((float(v), d) for v, d in seg["by_speed"][m].items())
        xs = [p[0] for p in pts]
        ax.plot(xs, [p[1]["miou"] for p in pts], "o-", color=f"C{i}", label=f"{m} mIoU")
        trav = [p[1]["iou"]["traversable"] for p in pts]
        ax.plot(xs, trav, "s--", color=f"C{i}", label=f"{m} traversable IoU")
    ax.set_xlabel("trotting speed of the rendered frames (m/s)")
    ax.set_ylabel("IoU")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _nav_table(rows: Sequence[dict[str, Any]], first: str = "speed (m/s)") -> str:
    head = (
        f"| {first} | filter | trails | success | 95 % CI | distance before failure (m) "
        "| mean abs lateral (m) | max abs lateral (m) | yaw jerk (rad/s²) | failures |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        fails = ", ".join(f"{k} {v}" for k, v in r["outcomes"].items() if k != "success") or "-"
        key = r.get("variant", f"{r['speed_m_s']:.1f}")
        lines.append(
            f"| {key} | {FILTERS.get(r['filter'], r['filter'])} | {r['trails']} "
            f"| {_pct(r['success_rate'])} | {_ci(r)} | {r['mean_distance_m']:.1f} "
            f"| {r['mean_abs_lateral_m']:.3f} | {r['max_abs_lateral_m']:.2f} "
            f"| {r['yaw_jerk_rms_rad_s2']:.2f} | {fails} |"
        )
    return head + "\n".join(lines) + "\n"


def _filter_statements(rows: Sequence[dict[str, Any]], where: str) -> list[str]:
    """Plain sentences: each filter against learning only, and improved against paper."""
    out = []
    by = {(r.get("variant", r["speed_m_s"]), r["filter"]): r for r in rows}
    keys = sorted({k for k, _ in by}, key=str)
    for k in keys:
        base = by.get((k, "none"))
        paper = by.get((k, "paper"))
        imp = by.get((k, "improved"))
        label = f"{where} {k:.1f} m/s" if isinstance(k, float) else f"{where} {k}"
        if base and paper:
            c = compare(paper, base)
            verdict = {
                "higher": "raises success over learning only, as the paper claims",
                "lower": "LOWERS success below learning only, against the paper's claim",
                "not separated": "does not separate from learning only (the paper claims it helps)",
            }[c]
            out.append(
                f"- {label}: the paper's compensation ({_pct(paper['success_rate'])}) {verdict} "
                f"({_pct(base['success_rate'])})."
            )
        if base and imp:
            c = compare(imp, base)
            word = {"higher": "raises", "lower": "lowers", "not separated": "does not separate"}
            out.append(
                f"- {label}: the improved filter ({_pct(imp['success_rate'])}) {word[c]} "
                f"{'from' if c == 'not separated' else 'success against'} learning only "
                f"({_pct(base['success_rate'])})."
            )
    return out


def _seg_section(res: dict[str, Any], fig: Path) -> list[str]:
    seg, train = res["segmentation"], res["train"]

    loss_png = fig / "losses.png"
    plot_losses({m: train[m]["history"] for m in PAPER_MODELS}, loss_png)
    speed_png = fig / "iou_vs_speed.png"
    _plot_iou_speed(seg, speed_png)
    lines = [
        "## 1. Training: C, G and CG",
        "",
        "![training and validation loss](figures/losses.png)",
        "",
        "Per-class IoU on the held-out garden frames (full labels, another seed than any "
        "training frame):",
        "",
        "| model | trained on | traversable | untraversable | sky | mIoU | pixel accuracy |",
        "|---|---|---|---|---|---|---|",
    ]
    what = {"C": "city (full labels)", "G": "garden (boxes)", "CG": "both, garden 2 : city 1"}
    for m in PAPER_MODELS:
        d = seg["iou"][m]
        i = d["iou"]
        lines.append(
            f"| {m} | {what[m]} | {i['traversable']:.3f} | {i['untraversable']:.3f} "
            f"| {i['sky']:.3f} | {d['miou']:.3f} | {d['pixel_accuracy']:.3f} |"
        )
    best = max(PAPER_MODELS, key=lambda m: seg["iou"][m]["miou"])
    best_trav = max(PAPER_MODELS, key=lambda m: seg["iou"][m]["iou"]["traversable"])
    lines.append("")
    if best == "CG":
        lines.append("- CG has the highest mIoU, as in the paper.")
    else:
        lines.append(
            f"- **{best} has a higher mIoU than CG** "
            f"({seg['iou'][best]['miou']:.3f} against {seg['iou']['CG']['miou']:.3f}): this "
            "contradicts the paper's finding that mixing the two datasets gives the best model."
        )
    if best_trav != "CG":
        lines.append(
            f"- For the traversable class alone, {best_trav} is best "
            f"({seg['iou'][best_trav]['iou']['traversable']:.3f} against CG's "
            f"{seg['iou']['CG']['iou']['traversable']:.3f})."
        )
    lines += [
        "",
        "## 2. Qualitative predictions",
        "",
        "Raw frame, then the C, G and CG predictions (traversable blue, untraversable green, "
        "sky red):",
        "",
        "![raw | C | G | CG](figures/qualitative.png)",
        "",
        "## 3. Segmentation against trotting speed",
        "",
        "Held-out garden frames rendered at each speed (the trot's bob, pitch, roll and the "
        "motion blur grow with speed):",
        "",
        "![IoU against speed](figures/iou_vs_speed.png)",
        "",
        "| speed (m/s) | " + " | ".join(f"{m} trav. IoU | {m} mIoU" for m in PAPER_MODELS) + " |",
        "|---|" + "---|---|" * len(PAPER_MODELS),
    ]
    speeds = sorted(seg["by_speed"]["CG"], key=float)
    for v in speeds:
        cells = []
        for m in PAPER_MODELS:
            d = seg["by_speed"][m][v]
            cells.append(f"{d['iou']['traversable']:.3f} | {d['miou']:.3f}")
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    lo, hi = speeds[0], speeds[-1]
    drop = seg["by_speed"]["CG"][lo]["miou"] - seg["by_speed"]["CG"][hi]["miou"]
    lines += [
        "",
        f"- CG's mIoU changes by {-drop:+.3f} from {lo} to {hi} m/s"
        + (" (it degrades with speed, as the paper reports)." if drop > 0.01 else "."),
        "",
    ]
    return lines


def _nav_section(res: dict[str, Any], fig: Path) -> list[str]:

    nav = res["navigation"]
    plot_success(nav["main"], fig / "navigation_success.png")
    lines = [
        "## 4. Navigation with and without trajectory compensation (CG model)",
        "",
        "The CG model segments the rendered camera frames in the closed loop (4 Hz, 0.1 s "
        "latency); the same trails in every cell.",
        "",
        "![success against speed](figures/navigation_success.png)",
        "",
        _nav_table(nav["main"]),
    ]
    lines += _filter_statements(nav["main"], "at")
    lines += [
        "",
        f"### Stress scenes ({res['grid_speed']:.1f} m/s)",
        "",
        "`plain`: no shadows, no trail-coloured grass, no occluders; then each on its own and "
        "stronger than in the default garden.",
        "",
    ]
    for scene, rows in nav["stress"].items():
        for r in rows:
            r["variant"] = scene
    all_rows = [r for rows in nav["stress"].values() for r in rows]
    lines.append(_nav_table(all_rows, first="scene"))
    lines += _filter_statements(all_rows, "scene")
    lines.append("")
    return lines


def _ablation_section(res: dict[str, Any]) -> list[str]:
    abl = res["ablations"]
    titles = {
        "geometry": "Pixel-space (the paper) vs metric geometry",
        "poly_order": "Polynomial order of the paper's fit",
        "rate_hz": "Perception rate (Hz)",
        "latency_s": "Latency from capture to command (s)",
    }
    lines = [f"## 5. Ablations (CG model, {res['grid_speed']:.1f} m/s)", ""]
    for key, title in titles.items():
        rows = abl.get(key, [])
        if not rows:
            continue
        lines += [f"### {title}", "", _nav_table(rows, first=key.replace("_", " "))]
        if key in ("rate_hz", "latency_s"):
            lines += _filter_statements(rows, f"{key.replace('_', ' ')} =")
        if key == "geometry":
            paper = {r["variant"]: r for r in rows if r["filter"] == "paper"}
            if "pixel" in paper and "metric" in paper:
                c = compare(paper["metric"], paper["pixel"])
                lines.append(
                    f"- The paper's compensation with metric geometry: {c} against pixel "
                    f"geometry ({_pct(paper['metric']['success_rate'])} vs "
                    f"{_pct(paper['pixel']['success_rate'])})."
                )
        lines.append("")
    return lines


def _runtime_section(res: dict[str, Any]) -> list[str]:
    rt = res["runtime"]
    lines = [
        "## 6. Runtime",
        "",
        "Frames/s of `OnnxSegmenter.segment` (preprocessing, ONNX Runtime on all cores, class "
        'map and confidence) on this machine, beside the paper\'s "more than 6 Hz" on a '
        "Jetson Xavier NX. C, G and CG share one architecture, so they run at the same speed "
        "up to noise.",
        "",
        "| model | input (h, w) | frames/s here | paper (Xavier NX) |",
        "|---|---|---|---|",
    ]
    for name, d in rt.items():
        lines.append(f"| {name} | {tuple(d['input'])} | {d['frames_per_s']:.1f} | > 6 |")
    lines.append("")
    return lines


def write_report(
    grid: Any, results: dict[str, Any], out_dir: Path, docs_copy: Path | None = None
) -> Path:
    """Write ``out_dir/report.md`` (and figures under ``out_dir/figures``); return its path.

    With ``docs_copy``, a copy goes there too, its links rewritten to point into ``out_dir``.
    """
    fig = out_dir / "figures"
    fig.mkdir(parents=True, exist_ok=True)
    quick = " --quick" if grid.name == "quick" else ""
    lines = [
        f"# The paper's experiments as numbers ({grid.name} grid)",
        "",
        f"Machine: {_machine()}. Regenerate with:",
        "",
        "```",
        f"trailnav experiment paper{quick} --out {out_dir}",
        "```",
        "",
        f"Grid `{grid.name}` (key `{grid.key()}`): {grid.garden_frames} garden training frames "
        f"(path boxes plus a few grass and sky boxes), {grid.city_frames} city frames (full "
        f"labels), {grid.val_frames} held-out garden frames (full labels), "
        f"{grid.speed_frames} frames per trotting speed; model `{grid.model}` at "
        f"{grid.width_px}x{grid.height_px}, {grid.epochs} epochs of {grid.samples_per_epoch} "
        f"samples (batch {grid.batch_size}, Adam 5e-4 with poly decay, the bundled model's "
        f"augmentation); closed loop: {grid.nav_trails} trails of {grid.nav_length_m:g} m per "
        f"cell ({grid.stress_trails} per stress cell, {grid.ablation_trails} per ablation "
        f"cell). Seeds: data {grid.seed + 1} (garden), {grid.seed + 2} (city), "
        f"{grid.seed + 1000} (validation), {grid.seed + 2000}+ (speed sets); training seed "
        f"{grid.seed}; trail seeds {grid.seed}..{grid.seed + grid.nav_trails - 1}.",
        "",
        "What differs from the paper's set-up:",
        "",
        "- The garden is the simulator's procedural garden, not a real one; the city "
        "(Cityscapes' stand-in) is the simulator's city domain with Cityscapes' label ids.",
        "- The garden boxes include a few grass and sky boxes besides the path boxes (the paper "
        "labels only the path); without them the G model has no negative examples.",
        "- The network is the reduced ERFNet the robot runs here "
        f"(`{grid.model}`), at {grid.width_px}x{grid.height_px} and for "
        f"{grid.epochs} epochs on a CPU, where the paper trains its ERFNet at 640x480 for up to "
        "150 epochs on a GPU.",
        "- Success is measured in closed loop (the body centre stays on the trail to its end), "
        "where the paper shows pictures.",
        "- Intervals are Wilson 95 %; a difference is claimed only where they do not overlap.",
        "",
    ]
    results = {**results, "grid_speed": grid.ablation_speed_m_s}
    lines += _seg_section(results, fig)
    lines += _nav_section(results, fig)
    lines += _ablation_section(results)
    lines += _runtime_section(results)
    text = "\n".join(lines)
    path = out_dir / "report.md"
    path.write_text(text)
    if docs_copy is not None:
        # A self-contained copy to commit: the report with its figures, per-step results and
        # grid beside it (not the models, data or per-run logs of the run folder).
        dest = docs_copy.parent
        dest.mkdir(parents=True, exist_ok=True)
        if dest.resolve() != out_dir.resolve():
            for sub in ("figures", "results"):
                if (out_dir / sub).is_dir():
                    shutil.copytree(out_dir / sub, dest / sub, dirs_exist_ok=True)
            if (out_dir / "grid.json").is_file():
                shutil.copy2(out_dir / "grid.json", dest / "grid.json")
        docs_copy.write_text(text)
    return path
