"""The layers of marl_uav stay layers, counting imports inside functions.

A part is a subpackage (``core``, ``envs``, ``models``, ``algorithms``, ``policies``,
``training``, ``experiments``, ``bench``, ``results``, ``console``) or a top-level module
(``checks``, ``paths``, and the entry points ``train`` and ``evaluate``). Every ``import`` /
``from ... import`` in every module is read with ``ast`` (also those inside functions and
``TYPE_CHECKING`` blocks, which a run-time check would not see). The graph of parts must
have no cycle, and each part imports only from its own layer or lower ones (``LAYERS``, the
order ``docs/architecture.md`` draws): no function-level import climbs back up.

Inside a part, the modules' own graph has no cycle either: none at module level anywhere,
and none at all (function-level imports counted) but the one listed in ``KNOWN_LOOPS``. No
module is over ``MAX_LINES`` lines (a file of one job).
"""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "marl_uav"

# Each part's layer, lowest first (docs/architecture.md): a part imports only from parts
# of its own layer or lower ones. A new part must be placed here.
LAYERS = {
    # leaves that import no torch: config checks, file locations, the terminal
    "checks": 0,
    "paths": 0,
    "console": 0,
    # the system model (pure torch)
    "core": 1,
    # the PettingZoo and TorchRL adapters over it
    "envs": 2,
    # networks, hand-written policies, and the algorithms that train networks
    "models": 3,
    "policies": 3,
    "algorithms": 3,
    # the config, the loop, checkpoints, evaluation episodes
    "training": 4,
    # the apps and benches that make runs (train and evaluate: their thin entry points)
    "experiments": 5,
    "bench": 5,
    "train": 5,
    "evaluate": 5,
    # run folders read back: summaries, tables, figures
    "results": 6,
}
MAX_LOOSE_MODULES = 4
MAX_LINES = 600
# Module loops through function-level imports that are still to break (each a frozenset).
KNOWN_LOOPS: set[frozenset[str]] = set()


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def part_of(module: str, root: Path) -> str:
    """``marl_uav.algorithms.sac`` -> ``algorithms``; ``marl_uav.checks`` -> ``checks``; the
    package's own ``__init__`` -> its name."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else root.name


def module_level(tree: ast.Module) -> list[ast.AST]:
    """The statements that run when the module is imported: all but function and class
    bodies (``if``, ``try`` and ``with`` blocks included)."""
    found: list[ast.AST] = []
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            continue
        found.append(node)
        for name in ("body", "orelse", "finalbody", "handlers"):
            todo += getattr(node, name, None) or []
    return found


def imported_modules(
    path: Path, module: str, root: Path, top_only: bool = False
) -> list[tuple[str, int]]:
    """``(module, line)`` of every import of ``root``'s package anywhere in ``path`` (with
    ``top_only``, only those that run when it is imported)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in module_level(tree) if top_only else ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package upwards
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                names = [".".join([*base, node.module] if node.module else base)]
            else:
                names = [node.module or ""]
            # ``from marl_uav import checks`` imports the part ``checks``
            names += [f"{names[0]}.{alias.name}" for alias in node.names]
        else:
            continue
        for name in names:
            if name == root.name or name.startswith(root.name + "."):
                found.append((name, node.lineno))
    return found


def part_graph(root: Path) -> dict[str, dict[str, str]]:
    """``{part: {imported part: "file:line" of the first such import}}``."""
    modules = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    parts = {part_of(m, root) for m in modules}
    graph: dict[str, dict[str, str]] = {}
    for module, path in modules.items():
        src = part_of(module, root)
        graph.setdefault(src, {})
        for name, line in imported_modules(path, module, root):
            dst = part_of(name, root)
            if dst not in parts:
                continue  # an attribute of the root package, not a part
            if dst != src and dst != root.name:
                where = f"{path.relative_to(root.parent)}:{line}"
                graph[src].setdefault(dst, where)
    return graph


def module_graph(root: Path, top_only: bool) -> dict[str, dict[str, str]]:
    """``{module: {imported module of the same part: "file:line"}}``; ``from a import b``
    counts as an import of ``a.b`` when that is a module. A package's ``__init__`` and its
    own modules are not edges (Python runs the package first)."""
    modules = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    graph: dict[str, dict[str, str]] = {}
    for module, path in modules.items():
        graph[module] = {}
        for name, line in imported_modules(path, module, root, top_only):
            while name not in modules and "." in name:
                name = name.rpartition(".")[0]
            same_part = part_of(name, root) == part_of(module, root)
            nested = module.startswith(name + ".") or name.startswith(module + ".")
            if name in modules and name != module and same_part and not nested:
                graph[module].setdefault(name, f"{path.relative_to(root.parent)}:{line}")
    return graph


def module_loops(graph: dict[str, dict[str, str]]) -> list[frozenset[str]]:
    """The modules of each loop of ``graph`` (its strongly connected parts of two or more)."""
    reach = {m: set() for m in graph}
    for start in graph:
        todo = list(graph[start])
        while todo:
            node = todo.pop()
            if node not in reach[start]:
                reach[start].add(node)
                todo += graph.get(node, {})
    loops = {frozenset({m, *(n for n in reach[m] if m in reach.get(n, ()))}) for m in graph}
    return sorted((loop for loop in loops if len(loop) > 1), key=sorted)


def find_cycle(graph: dict[str, dict[str, str]]) -> list[str] | None:
    """One cycle of ``graph`` as its parts in order (first repeated at the end), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, {})):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def describe(graph: dict[str, dict[str, str]], cycle: list[str]) -> str:
    return "; ".join(f"{a} -> {b} ({graph[a][b]})" for a, b in itertools.pairwise(cycle))


def layer_violations(graph: dict[str, dict[str, str]], layers: dict[str, int]) -> list[str]:
    """Every import of a part from a higher layer, as ``"a (layer) -> b (layer) at file:line"``."""
    return [
        f"{src} ({layers[src]}) -> {dst} ({layers[dst]}) at {where}"
        for src, imports in sorted(graph.items())
        for dst, where in sorted(imports.items())
        if src in layers and dst in layers and layers[dst] > layers[src]
    ]


def test_no_import_cycle_between_parts():
    graph = part_graph(PACKAGE)
    assert set(LAYERS) <= set(graph)
    cycle = find_cycle(graph)
    assert cycle is None, f"import cycle: {describe(graph, cycle)}"


def test_every_part_has_a_layer():
    graph = part_graph(PACKAGE)
    unplaced = sorted(set(graph) - set(LAYERS) - {PACKAGE.name})
    assert not unplaced, f"parts without a layer in LAYERS: {unplaced}"


def test_each_part_imports_only_its_own_or_lower_layers():
    violations = layer_violations(part_graph(PACKAGE), LAYERS)
    assert not violations, "imports that climb a layer: " + "; ".join(violations)


def test_the_package_top_holds_few_loose_modules():
    loose = sorted(p.stem for p in PACKAGE.glob("*.py") if p.name != "__init__.py")
    assert len(loose) <= MAX_LOOSE_MODULES, loose


def test_the_layers_point_one_way():
    graph = part_graph(PACKAGE)
    assert "training" not in graph["algorithms"]  # the trainer imports algorithms, not back
    # The system model needs nothing of ours but the leaves (checks, and paths: conf_dir).
    assert not set(graph["core"]) - {"checks", "paths"}
    assert not graph.get("checks") and not graph.get("paths")
    # The command line answers --help before anything heavy: only the leaves.
    assert not set(graph["console"]) - {"checks", "paths"}
    # The entry points are thin: the apps are in experiments.
    assert set(graph["train"]) == {"experiments"} and set(graph["evaluate"]) == {"experiments"}


def test_no_module_level_import_cycle_between_modules():
    graph = module_graph(PACKAGE, top_only=True)
    cycle = find_cycle(graph)
    assert cycle is None, f"module-level import cycle: {describe(graph, cycle)}"


def test_no_import_loop_between_modules_of_a_part():
    """Function-level imports counted (the trainer and the checkpoints once called each
    other through them): only ``KNOWN_LOOPS`` remain, and each of them is still a loop."""
    loops = module_loops(module_graph(PACKAGE, top_only=False))
    assert not set(loops) - KNOWN_LOOPS, f"import loops: {[sorted(x) for x in loops]}"
    assert not KNOWN_LOOPS - set(loops), "a known loop is gone: take it out of KNOWN_LOOPS"


def test_no_module_is_over_max_lines():
    long = {
        str(p.relative_to(PACKAGE.parent)): n
        for p in sorted(PACKAGE.rglob("*.py"))
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines (split them by job): {long}"


def test_a_fake_module_loop_is_found(tmp_path):
    files = {
        "__init__.py": "",
        "a/__init__.py": "from fake.a.one import thing\n",  # a package and its modules: no loop
        "a/one.py": "from fake.a.two import other\nthing = 1\n",
        "a/two.py": "def f():\n    from fake.a import one\nother = 2\n",  # in a function
        "a/three.py": "from fake.a import two\n",
    }
    root = write_package(tmp_path, files)
    assert find_cycle(module_graph(root, top_only=True)) is None
    loops = module_loops(module_graph(root, top_only=False))
    assert loops == [frozenset({"fake.a.one", "fake.a.two"})]
    (root / "a" / "two.py").write_text("from fake.a.one import thing\nother = 2\n")
    cycle = find_cycle(module_graph(root, top_only=True))
    assert cycle is not None and set(cycle) == {"fake.a.one", "fake.a.two"}


def test_a_fake_import_up_a_layer_is_found(tmp_path):
    files = {
        "__init__.py": "",
        "low/__init__.py": "",
        "low/mod.py": "def f():\n    from fake.high import mod\n",  # hidden in a function
        "high/__init__.py": "",
        "high/mod.py": "",
    }
    graph = part_graph(write_package(tmp_path, files))
    violations = layer_violations(graph, {"low": 0, "high": 1})
    assert violations == ["low (0) -> high (1) at fake/low/mod.py:2"]
    assert not layer_violations(graph, {"low": 1, "high": 1})  # the same layer: allowed


def write_package(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / "fake" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "fake"


@pytest.mark.parametrize(
    "import_in_b",
    [
        "from fake.a.mod import thing",
        "def f():\n    from fake.a import mod\n",  # hidden in a function
        "def f():\n    from ..a.mod import thing\n",  # relative
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import fake.a.mod\n",
        "from fake import a\n",
    ],
)
def test_a_fake_cycle_is_found(tmp_path, import_in_b):
    files = {
        "__init__.py": "",
        "a/__init__.py": "",
        "a/mod.py": "from fake.b.mod import other\nthing = 1\n",
        "b/__init__.py": "",
        "b/mod.py": import_in_b,
        "top.py": "import fake.a.mod\n",
    }
    graph = part_graph(write_package(tmp_path, files))
    cycle = find_cycle(graph)
    assert cycle is not None and set(cycle) == {"a", "b"}, graph
    assert "fake/b/mod.py:" in describe(graph, cycle)


def test_a_fake_package_without_a_cycle_passes(tmp_path):
    files = {
        "__init__.py": "__version__ = '0'\n",
        "a/__init__.py": "from fake.a.mod import thing\n",
        "a/mod.py": "from fake import __version__\nthing = 1\n",  # the root: not a part
        "b/__init__.py": "",
        "b/mod.py": "def f():\n    from fake.a import mod\n",
        "top.py": "from fake.b import mod\nfrom fake import a\n",
    }
    graph = part_graph(write_package(tmp_path, files))
    assert graph["b"] == {"a": "fake/b/mod.py:2"} and set(graph["top"]) == {"a", "b"}
    assert find_cycle(graph) is None
