"""The examples in the docstrings run and give what they show."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _has_examples(path: Path) -> bool:
    """Whether ``path`` holds a docstring example that runs (not marked ``+SKIP``)."""
    return any(">>> " in ln and "+SKIP" not in ln for ln in path.read_text().splitlines())


# Every module whose docstrings hold an example: none can be left out by hand.
MODULES = tuple(
    sorted(
        ".".join(p.relative_to(SRC).with_suffix("").parts)
        for p in (SRC / "trailnav").rglob("*.py")
        if _has_examples(p)
    )
)


def test_the_examples_are_found() -> None:
    assert {"trailnav.config.checks", "trailnav.config.limits", "trailnav.io.sinks"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name}: no docstring examples found"
    assert result.failed == 0, f"{name}: {result.failed} docstring example(s) failed"
