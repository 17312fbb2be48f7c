"""The examples in the docstrings run and give what they show.

Every module under ``src/trailnav`` is read (not imported) and each one whose docstrings hold
an example that runs is tested; nothing is listed by hand. Only the modules that import ROS
(``rospy``, ``rclpy``: the nodes in ``trailnav/ros/``, the ROS benchmarks in ``trailnav/bench/``)
are skipped, with the reason, where that client library is not importable; every other module
must import.
"""

from __future__ import annotations

import ast
import doctest
import importlib
import importlib.util
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROS_CLIENTS = ("rospy", "rclpy")
_PARSER = doctest.DocTestParser()


def _docstrings(tree: ast.Module) -> list[str]:
    """The module's docstring and those of every class and function in it."""
    kinds = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    nodes = [n for n in ast.walk(tree) if isinstance(n, kinds)]  # the module itself first
    return [d for n in nodes if (d := ast.get_docstring(n, clean=False))]


def _examples(tree: ast.Module) -> int:
    """How many docstring examples of the module run (those marked ``+SKIP`` do not)."""
    return sum(
        1
        for text in _docstrings(tree)
        for ex in _PARSER.get_examples(text)
        if not ex.options.get(doctest.SKIP, False)
    )


def _ros_imports(tree: ast.Module) -> set[str]:
    """The ROS client libraries the module imports (directly or through ``trailnav.ros.node*``)."""
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            roots.add(node.module)
    found = {r for r in roots if r.split(".")[0] in ROS_CLIENTS}
    if "trailnav.ros.node" in roots:
        found.add("rospy")
    if "trailnav.ros.node2" in roots:
        found.add("rclpy")
    return {r.split(".")[0] for r in found}


def _found() -> dict[str, tuple[int, set[str]]]:
    """Module name -> (examples that run, ROS client libraries it imports)."""
    out = {}
    for path in sorted((SRC / "trailnav").rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        n = _examples(tree)
        if n:
            name = ".".join(path.relative_to(SRC).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = (n, _ros_imports(tree))
    return out


FOUND = _found()


def test_the_examples_are_found() -> None:
    # A few modules known to hold examples, from different subpackages: the finder works.
    assert {"trailnav.config.checks", "trailnav.io.sinks", "trailnav.ros.config"} <= set(FOUND)
    assert len(FOUND) >= 20


@pytest.mark.parametrize("name", sorted(FOUND))
def test_docstring_examples(name: str) -> None:
    expected, ros = FOUND[name]
    missing = sorted(lib for lib in ros if importlib.util.find_spec(lib) is None)
    if missing:
        pytest.skip(f"{name} imports {', '.join(missing)}, which is not importable here")
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in finder.find(module, name):
        runner.run(test)
    result = runner.summarize(verbose=False)
    # Every example in the source is run: one that doctest cannot reach (a docstring of a
    # nested function, say) is no test at all.
    assert result.attempted == expected, (
        f"{name}: {expected} docstring example(s) in the source, doctest ran {result.attempted}"
    )
    assert result.failed == 0, f"{name}: {result.failed} docstring example(s) failed"
