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

Inside ``navigation`` the modules follow the data flow too (:data:`NAVIGATION_STAGES`): the
class map's rows and fits, the plausibility rules, the observation, the filters (one package),
the controller and the scene check, the planner, the pipeline, the driver loop; a module may
import its own stage and those before it.

The simulator is the world, below what drives it: ``sim`` imports nothing from ``experiments``,
``bench``, ``runner``, ``ros`` or ``cli``; importing ``runner`` or any ``ros`` module does not
load ``sim``, and ``runner`` does not import it even inside a function (``sim:SEED`` is a
registered source).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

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
    names: tuple[str, ...] = ()  # what "from target import a, b" imports (modules or not)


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
            out += [Import(mod, a.name, node.lineno, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".")
                if path.name != "__init__.py":
                    base = base[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            names = tuple(a.name for a in node.names)
            out.append(Import(mod, target, node.lineno, id(node) in top, names))
    return out


def all_imports(src: Path) -> dict[str, list[Import]]:
    """Every module under ``src/trailnav`` by name, with its imports."""
    files = sorted((src / "trailnav").rglob("*.py"))
    return {module_name(f, src): imports(f, src) for f in files}


def in_package(module: str, key: str) -> bool:
    """Whether ``module`` is ``trailnav.KEY`` or inside it."""
    return module == f"trailnav.{key}" or module.startswith(f"trailnav.{key}.")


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


# The stages of ``trailnav.navigation``, in the order of the data flow, by module (a package
# counts as one: ``filters`` is every module in ``navigation/filters/``); "" is the package's
# ``__init__``.
NAVIGATION_STAGES = (
    ("linalg3", "runs", "fits", "rows", "branches"),  # runs, rows and forks; fitted on the ground
    ("plausibility",),  # whether what was tracked looks like a trail, and what follows from it
    ("observation", "geometry"),  # one class map -> one TrailObservation
    ("filters",),  # the path filters, their parts and their registry
    # the controller, the scene check, the no-frame watchdog, the intent at forks
    ("control", "scene", "watchdog", "forks"),
    ("planner",),
    ("pipeline",),
    ("driver",),  # the loop every front end runs
    ("",),
)
_NAV_STAGE = {key: i for i, keys in enumerate(NAVIGATION_STAGES) for key in keys}


def navigation_stage(module: str) -> str | None:
    """The stage key of a module inside ``trailnav.navigation`` (None: outside it)."""
    parts = module.split(".")
    if parts[:2] != ["trailnav", "navigation"]:
        return None
    return parts[2] if len(parts) > 2 else ""


def navigation_violations(src: Path) -> list[str]:
    """Imports inside ``navigation`` that point up the data flow, and modules not in the table."""
    problems = []
    for name, imps in all_imports(src).items():
        here = navigation_stage(name)
        if here is None:
            continue
        if here not in _NAV_STAGE:
            problems.append(f"{name}: not in NAVIGATION_STAGES")
            continue
        for imp in imps:
            there = navigation_stage(imp.target)
            if there is None or there == here:
                continue
            if there not in _NAV_STAGE:
                problems.append(f"{name}:{imp.line}: imports {imp.target}, not in the table")
            elif _NAV_STAGE[there] > _NAV_STAGE[here]:
                problems.append(
                    f"{name}:{imp.line}: {here} (stage {_NAV_STAGE[here]}) imports "
                    f"{imp.target} (stage {_NAV_STAGE[there]}): up the data flow"
                )
    return problems


SIM_MUST_NOT_IMPORT = ("experiments", "bench", "runner", "ros", "cli")


def sim_imports_of_its_drivers(src: Path) -> list[str]:
    """Imports in ``sim`` (at the top or inside a function) of what sits above the world."""
    return [
        f"{imp.module}:{imp.line}: imports {imp.target}"
        for name, imps in all_imports(src).items()
        if in_package(name, "sim")
        for imp in imps
        if any(in_package(imp.target, key) for key in SIM_MUST_NOT_IMPORT)
    ]


def runner_imports_of_sim(src: Path) -> list[str]:
    """Imports of the simulator in the runner, at the top or inside a function."""
    return [
        f"{imp.module}:{imp.line}: imports {imp.target}"
        for name, imps in all_imports(src).items()
        if in_package(name, "runner")
        for imp in imps
        if in_package(imp.target, "sim")
    ]


def loaded_at_import(name: str, by_name: dict[str, list[Import]]) -> dict[str, str]:
    """The trailnav modules that importing ``name`` loads, each with the module that loads it.

    Importing ``a.b.c`` runs ``a``, ``a.b`` and ``a.b.c``, and each of them runs what it
    imports at module level (``from a.b import c`` runs ``a.b.c`` where that is a module).
    """
    loaded: dict[str, str] = {}
    todo = [(name, "")]
    while todo:
        wanted, by = todo.pop()
        parts = wanted.split(".")
        for i in range(1, len(parts) + 1):
            mod = ".".join(parts[:i])
            if mod not in by_name or mod in loaded:
                continue
            loaded[mod] = by
            for imp in by_name[mod]:
                if imp.top and imp.target.startswith("trailnav"):
                    todo.append((imp.target, mod))
                    todo += [(f"{imp.target}.{n}", mod) for n in imp.names]
    return loaded


def sim_loaded_by(src: Path, key: str) -> list[str]:
    """The modules of ``trailnav.KEY`` whose import loads the simulator, with the chain."""
    by_name = all_imports(src)
    found = []
    for name in sorted(by_name):
        if not in_package(name, key):
            continue
        loaded = loaded_at_import(name, by_name)
        sims = sorted(m for m in loaded if in_package(m, "sim"))
        if sims:
            chain = [sims[0]]
            while loaded[chain[-1]]:
                chain.append(loaded[chain[-1]])
            found.append(f"{name} loads the simulator when imported: {' <- '.join(chain)}")
    return found


def test_the_package_imports_only_downwards_and_at_the_top():
    assert violations(SRC) == []


def test_navigation_imports_follow_the_data_flow():
    assert navigation_violations(SRC) == []


def test_the_simulator_imports_nothing_of_experiments_bench_runner_ros_or_cli():
    assert sim_imports_of_its_drivers(SRC) == []


def test_the_runner_does_not_import_the_simulator_even_inside_a_function():
    assert runner_imports_of_sim(SRC) == []


@pytest.mark.parametrize("key", ["runner", "ros"])
def test_importing_the_runner_or_a_ros_module_does_not_load_the_simulator(key):
    assert any(in_package(name, key) for name in all_imports(SRC)), f"no trailnav.{key}"
    assert sim_loaded_by(SRC, key) == []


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


def test_the_simulator_checks_fail_on_planted_imports(tmp_path):
    write(tmp_path, "trailnav/__init__.py", "")
    write(tmp_path, "trailnav/sim/__init__.py", "")
    write(tmp_path, "trailnav/sim/frames.py", "")
    write(tmp_path, "trailnav/sim/world.py", "from trailnav.experiments.grid import run_grid\n")
    write(tmp_path, "trailnav/sim/scene.py", "def f():\n    from trailnav.cli import main\n")
    write(tmp_path, "trailnav/experiments/grid.py", "from trailnav.sim.world import W\n")
    write(tmp_path, "trailnav/runner.py", "def f():\n    from trailnav.sim.source import S\n")
    write(tmp_path, "trailnav/ros/__init__.py", "")
    write(tmp_path, "trailnav/ros/node.py", "from trailnav.ros.helper import h\n")
    write(tmp_path, "trailnav/ros/helper.py", "from trailnav.sim import frames\n")
    write(tmp_path, "trailnav/ros/node2.py", "def f():\n    import trailnav.sim.frames\n")
    assert sim_imports_of_its_drivers(tmp_path) == [
        "trailnav.sim.scene:2: imports trailnav.cli",  # inside a function counts too
        "trailnav.sim.world:1: imports trailnav.experiments.grid",
    ]
    assert runner_imports_of_sim(tmp_path) == ["trailnav.runner:2: imports trailnav.sim.source"]
    got = sim_loaded_by(tmp_path, "ros")
    assert got == [
        "trailnav.ros.helper loads the simulator when imported: "
        "trailnav.sim <- trailnav.ros.helper",
        "trailnav.ros.node loads the simulator when imported: "
        "trailnav.sim <- trailnav.ros.helper <- trailnav.ros.node",
    ], got  # node2 imports the simulator only inside a function


def test_the_navigation_check_fails_on_planted_imports(tmp_path):
    write(tmp_path, "trailnav/__init__.py", "")
    write(
        tmp_path, "trailnav/navigation/__init__.py", "from trailnav.navigation.planner import P\n"
    )
    write(tmp_path, "trailnav/navigation/planner.py", "from trailnav.navigation.filters import F\n")
    write(tmp_path, "trailnav/navigation/filters/__init__.py", "from .kalman import K\n")
    write(
        tmp_path,
        "trailnav/navigation/filters/kalman.py",
        "from trailnav.navigation.fits import f\nfrom trailnav.navigation.planner import P\n",
    )
    write(
        tmp_path,
        "trailnav/navigation/fits.py",
        "from trailnav.navigation.filters.kalman import K\n",
    )
    write(tmp_path, "trailnav/navigation/odometry.py", "")
    assert sorted(navigation_violations(tmp_path)) == [
        "trailnav.navigation.filters.kalman:2: filters (stage 3) imports "
        "trailnav.navigation.planner (stage 5): up the data flow",
        "trailnav.navigation.fits:1: fits (stage 0) imports "
        "trailnav.navigation.filters.kalman (stage 3): up the data flow",
        "trailnav.navigation.odometry: not in NAVIGATION_STAGES",
    ]
