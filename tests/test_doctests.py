"""The examples in the docstrings run and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = (
    "trailnav.config.checks",
    "trailnav.config.loading",
    "trailnav.config.yamlfile",
    "trailnav.data.boxes",
    "trailnav.errors",
    "trailnav.sim.box_labels",
    "trailnav.experiments.report",
    "trailnav.navigation.arc",
    "trailnav.navigation.compensation",
    "trailnav.navigation.control",
    "trailnav.navigation.fits",
    "trailnav.navigation.linalg3",
    "trailnav.navigation.observation",
    "trailnav.ros.config",
    "trailnav.segmentation.deploy",
    "trailnav.segmentation.registry",
    "trailnav.sim.renderer",
    "trailnav.sim.trail",
    "trailnav.training.metrics",
)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name}: no docstring examples found"
    assert result.failed == 0, f"{name}: {result.failed} docstring example(s) failed"
