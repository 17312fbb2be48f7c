"""Bounds that ``trailnav bench planner``'s rows must meet on any machine, however slow."""

from __future__ import annotations

import math
from typing import Any

from trailnav.config import FILTERS

SIZES = ("640x480", "320x240")
#: Far above any planner step on any host (a few milliseconds on a 2-core VM): a value beyond
#: it is a unit mistake or a hang, not a slow machine.
CEILING_MS = 1000.0


def expected_names() -> set[str]:
    """Every row ``bench_planner`` reports, for both sizes."""
    names = set()
    for size in SIZES:
        names |= {f"baseline_count_{size}", f"geometry_{size}", f"controller_{size}"}
        for kind in FILTERS:
            names |= {f"filter_{kind}_{size}", f"total_{kind}_{size}", f"ratio_total_{kind}_{size}"}
    return names


def check_planner_rows(rows: list[dict[str, Any]]) -> None:
    """Each row once, times finite, positive and under a second, ratios the times' ratio."""
    names = [r["name"] for r in rows]
    assert len(names) == len(set(names)), f"a row is reported twice: {names}"
    assert set(names) == expected_names()
    by_name = {r["name"]: r for r in rows}
    for r in rows:
        assert set(r) == {"name", "value", "unit"}
        value = r["value"]
        assert isinstance(value, float) and math.isfinite(value) and value > 0, r
        if r["name"].startswith("ratio_"):
            assert r["unit"] == "x"
        else:
            assert r["unit"] == "ms" and value < CEILING_MS, r
    for size in SIZES:
        base = by_name[f"baseline_count_{size}"]["value"]
        for kind in FILTERS:
            total = by_name[f"total_{kind}_{size}"]["value"]
            ratio = by_name[f"ratio_total_{kind}_{size}"]["value"]
            assert math.isclose(ratio, total / base, rel_tol=1e-9), (kind, size, ratio)
