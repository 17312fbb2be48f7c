"""The README and docs/navigation.md say what the code is: its modules and its defaults."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from trailnav.config import NavigationConfig

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "src" / "trailnav"


def _defaults(cls: type, out: dict[str, set[float]]) -> dict[str, set[float]]:
    """Every numeric field default of ``cls`` and the dataclasses inside it, by field name."""
    for f in dataclasses.fields(cls):
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(value):
            _defaults(type(value), out)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            out.setdefault(f.name, set()).add(float(value))
    return out


def test_navigation_md_states_the_defaults_of_the_code() -> None:
    """Each "`field` = value" in docs/navigation.md is that field's default."""
    defaults = _defaults(NavigationConfig, {})
    text = (REPO / "docs" / "navigation.md").read_text()
    stated = re.findall(r"`([a-z][a-z0-9_]*)`\s*=\s*([0-9]+(?:\.[0-9]+)?)(\s*%)?", text)
    assert len(stated) >= 20, "the pattern no longer finds the stated defaults"
    for name, number, percent in stated:
        assert name in defaults, f"docs/navigation.md names `{name}`, which is no setting"
        value = float(number) / (100.0 if percent else 1.0)
        assert any(value == pytest.approx(d) for d in defaults[name]), (
            f"docs/navigation.md: `{name}` = {number}{percent.strip()}, "
            f"the code's default is {sorted(defaults[name])}"
        )


def _layout() -> dict[str, str]:
    """README's layout block, by its entries (``camera.py``, ``navigation/``, ...)."""
    text = (REPO / "README.md").read_text()
    start = text.index("```\nsrc/trailnav/\n")
    block = text[start : text.index("```", start + 3)]
    entries: dict[str, str] = {}
    for part in re.split(r"\n  (?=\S)", block)[1:]:
        head, _, rest = part.partition(" ")
        entries[head.strip()] = rest
    return entries


def test_readme_layout_names_every_module_and_data_folder() -> None:
    entries = _layout()
    on_disk = {
        p.name + "/" if p.is_dir() else p.name
        for p in PACKAGE.iterdir()
        if p.name not in ("__init__.py", "__pycache__")
    }
    assert set(entries) == on_disk, "README's layout and src/trailnav differ"
    for folder in (p for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"):
        described = entries[folder.name + "/"]
        for item in folder.iterdir():
            if item.name in ("__init__.py", "__pycache__"):
                continue
            name = item.stem if item.suffix == ".py" else item.name
            assert re.search(rf"\b{re.escape(name)}\b", described), (
                f"README's layout does not name {folder.name}/{item.name}"
            )
