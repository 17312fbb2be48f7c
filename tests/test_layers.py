"""The package's layers point only down, and imports sit at the top of each module.

Layers, lowest first (a module may import its own package and any lower layer):

0. ``errors``, ``types``: names every layer shares.
1. ``config``; 2. ``camera``; 3. ``trailnav`` itself (the package's ``__init__``).
4. ``data``, ``segmentation``, ``navigation``, ``io``: datasets, segmenters, the planner, I/O.
5. ``sim``, ``training``: the simulator (the world: trail, scene, renderer, robot, closed loop)
   and the training loop, built on layer 4.
6. ``runner``, ``ros``, ``adapt``: the replay runner, the ROS 1 and ROS 2 nodes (the only
   package that imports ROS at module level), learning a site from one walk.
7. ``bench``, ``experiments``: the benchmarks (the ROS ones included) and the experiment
   harness (grids, fault maps, the paper, reports, videos, recorded walks).
8. ``cli``; 9. ``__main__``.

An import inside a function is allowed in ``cli`` (each subcommand loads what it runs) and,
elsewhere, only of a module that needs torch, ROS, onnx or scipy (the simulator's) when
imported: those are optional.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

LAYERS = {
    "errors": 0,
    "types": 0,
    "config": 1,
    "camera": 2,
    "": 3,
    "data": 4,
    "segmentation": 4,
    "navigation": 4,
    "io": 4,
    "sim": 5,
    "training": 5,
    "runner": 6,
    "ros": 6,
    "adapt": 6,
    "bench": 7,
    "experiments": 7,
    "cli": 8,
    "__main__": 9,
}
# heavy by design; scipy is the simulator's (the 'sim' extra), which the runtime does without
OPTIONAL = ("torch", "rospy", "rclpy", "rosgraph", "onnx", "tf2_ros", "scipy")


@dataclass(frozen=True)
class Import:
    module: str  # the importing module, e.g. trailnav.sim.world
    target: str  # the imported module, e.g. trailnav.navigation.planner
    line: int
    top: bool  # at module level (TYPE_CHECKING blocks and try/if at top level count)


def module_name(path: Path, src: Path) -> str:
    parts = path.relative_to(src).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, src: Path) -> list[Import]:
    """Every import statement in ``path``, trailnav's and third-party, resolved to a name."""
    mod = module_name(path, src)
    tree = ast.parse(path.read_text(), str(path))
    top = {id(n) for n in tree.body}
    for n in tree.body:
        if isinstance(n, ast.If | ast.Try):
            top |= {id(m) for m in ast.walk(n)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".")
                if path.name != "__init__.py":
                    base = base[:-1]
                base = base[: len(base) - node.level + 1]
                names = [".".join([*base, node.module] if node.module else base)]
            else:
                names = [node.module or ""]
        else:
            continue
        out += [Import(mod, name, node.lineno, id(node) in top) for name in names]
    return out


def layer_of(module: str) -> str | None:
    """The layer key of a trailnav module (None: not in the table)."""
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else ""
    return key if key in LAYERS else None


def violations(src: Path) -> list[str]:
    """What breaks the rules under ``src/trailnav``, one line each."""
    files = sorted((src / "trailnav").rglob("*.py"))
    found = {f: imports(f, src) for f in files}
    by_name = {module_name(f, src): imps for f, imps in found.items()}

    heavy: set[str] = set()  # modules that import an optional dependency when imported
    changed = True
    while changed:
        changed = False
        for name, imps in by_name.items():
            if name in heavy:
                continue
            for imp in imps:
                if imp.top and (imp.target.split(".")[0] in OPTIONAL or imp.target in heavy):
                    heavy.add(name)
                    changed = True
                    break

    problems = []
    for f, imps in found.items():
        mod = module_name(f, src)
        here = layer_of(mod)
        where = f.relative_to(src)
        if here is None:
            problems.append(f"{where}: package not in the layer table")
            continue
        for imp in imps:
            if not imp.target.startswith("trailnav"):
                continue
            there = layer_of(imp.target)
            if there is None:
                problems.append(f"{where}:{imp.line}: imports {imp.target}, not in the table")
            elif there != here and LAYERS[there] >= LAYERS[here]:
                problems.append(
                    f"{where}:{imp.line}: {here or 'trailnav'} (layer {LAYERS[here]}) imports "
                    f"{imp.target} (layer {LAYERS[there]}): upward or sideways"
                )
            if not imp.top and here != "cli" and imp.target not in heavy:
                target_mod = imp.target
                # "from trailnav.x import name" may name a module: resolve it.
                if target_mod not in by_name:
                    target_mod = target_mod.rpartition(".")[0]
                if target_mod not in heavy:
                    problems.append(
                        f"{where}:{imp.line}: imports {imp.target} inside a function; it needs "
                        "no optional dependency, so import it at the top"
                    )
    return problems


def test_the_package_imports_only_downwards_and_at_the_top():
    assert violations(SRC) == []


def write(root: Path, rel: str, text: str) -> None:
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_the_check_fails_on_a_planted_upward_import(tmp_path):
    write(tmp_path, "trailnav/__init__.py", "")
    write(tmp_path, "trailnav/sim/__init__.py", "from trailnav.navigation.planner import P\n")
    write(tmp_path, "trailnav/navigation/__init__.py", "")
    write(tmp_path, "trailnav/navigation/planner.py", "from trailnav.sim import Trail\nP = 1\n")
    write(
        tmp_path,
        "trailnav/experiments/lazy.py",
        "def f():\n    from trailnav.config import X\n    from trailnav.training.loop import T\n",
    )
    write(tmp_path, "trailnav/training/loop.py", "import torch\nT = 1\n")
    write(tmp_path, "trailnav/cli/__init__.py", "def main():\n    from trailnav.config import X\n")
    write(tmp_path, "trailnav/newpkg/x.py", "")
    got = violations(tmp_path)
    assert any(
        "navigation/planner.py:1: navigation (layer 4) imports trailnav.sim (layer 5)" in p
        for p in got
    ), got
    assert any("lazy.py:2: imports trailnav.config inside a function" in p for p in got), got
    assert not any("lazy.py:3" in p for p in got), got  # a torch module may be imported late
    assert not any("cli/__init__" in p for p in got), got  # the CLI loads subcommands late
    assert any("newpkg/x.py: package not in the layer table" in p for p in got), got
    assert not any("sim/__init__" in p for p in got), got  # downward is fine
