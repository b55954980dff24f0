"""The package's imports form no circle, and the layers stay where they are.

Every ``import`` and ``from ... import`` of ``src/sfdqn`` counts, wherever it stands: at the top,
inside a function, under ``if TYPE_CHECKING:``; relative imports are resolved. A circle hidden
in a function-level import is a circle all the same: the two modules cannot be read, tested or
changed apart.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import sfdqn

ROOT = Path(sfdqn.__file__).resolve().parent


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (every import statement of its source)."""
    paths = {_module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    graph: dict[str, set[str]] = {name: set() for name in paths}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                targets = [module] + [f"{module}.{alias.name}" for alias in node.names]
            else:
                continue
            for target in targets:
                while target and target not in graph:  # ``import a.b.c``: the deepest module
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def _importers(graph: dict[str, set[str]], module: str) -> set[str]:
    return {name for name, targets in graph.items() if module in targets}


def test_the_graph_sees_every_kind_of_import(tmp_path):
    """Top-level, function-level, TYPE_CHECKING and relative imports all make edges."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from pkg import b\n")
    (pkg / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.sub.c import X\n"
    )
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "c.py").write_text("from .. import a\nimport pkg.sub\n")
    graph = import_graph(pkg)
    assert graph["pkg.a"] == {"pkg", "pkg.b"}
    assert graph["pkg.b"] == {"pkg.sub.c"}
    assert graph["pkg.sub.c"] == {"pkg", "pkg.a", "pkg.sub"}
    assert cycles(graph) == [["pkg.a", "pkg.b", "pkg.sub.c"]]


def test_the_package_has_no_import_cycle():
    found = cycles(import_graph())
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_the_store_imports_no_learner():
    """The store keeps files, keys and records; the stages collect and train."""
    graph = import_graph()
    learners = {
        "sfdqn.behaviour",
        "sfdqn.checkpoint",
        "sfdqn.dqn",
        "sfdqn.engines",
        "sfdqn.experiments.stages",
        "sfdqn.runtime",
    }
    assert not graph["sfdqn.experiments.store"] & learners


def test_no_module_of_the_package_reads_the_orchestrator():
    """``sfdqn.reproduce`` runs the studies; only the command line above it imports it."""
    assert _importers(import_graph(), "sfdqn.reproduce") == {"sfdqn.cli"}


@pytest.mark.parametrize(
    "name",
    ["get_dataset", "get_split", "get_training", "validation_split", "run_key", "training_key"],
)
def test_the_stages_have_one_address(name):
    """The store holds no stage runner, not even as a forward; nothing asks the store for one."""
    import sfdqn.experiments.stages as stages
    import sfdqn.experiments.store as store

    assert callable(getattr(stages, name))
    assert not hasattr(store, name)
    repo = ROOT.parents[1]
    paths = [
        *ROOT.rglob("*.py"),
        *(repo / "tests").glob("*.py"),
        *(repo / "benchmarks").glob("*.py"),
    ]
    for path in sorted(paths):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module == "sfdqn.experiments.store":
                assert name not in {alias.name for alias in node.names}, path


def test_the_presets_have_one_home():
    """``ReproduceConfig`` lives in ``sfdqn.presets``; ``sfdqn.reproduce`` re-exports it."""
    import sfdqn.presets
    import sfdqn.reproduce

    assert sfdqn.reproduce.ReproduceConfig is sfdqn.presets.ReproduceConfig
    assert sfdqn.reproduce.PRESETS is sfdqn.presets.PRESETS
    assert sfdqn.presets.ReproduceConfig.__module__ == "sfdqn.presets"
