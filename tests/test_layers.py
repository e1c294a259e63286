"""The package map's layers (docs/architecture.md): a sub-package imports only from layers below it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import graspgen

ROOT = Path(graspgen.__file__).parent
# lowest first, as in docs/architecture.md's package map
LAYERS = [
    "geometry",
    "body",
    "data",
    "synthetic",
    "nn",
    "metrics",
    "fitting",
    "refine",
    "pretrain",
    "stages",
    "pipeline",
    "evaluate",
    "ablation",
    "models",  # the shipped model and train-default (the pipeline finds the bundle by path)
    "export",
    "viz",
    "cli",
]


def _imported_packages(path: Path) -> set[str]:
    """The graspgen sub-packages a file imports (at any depth of the file, lazy imports too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        found |= {name.split(".")[1] for name in names if name.startswith("graspgen.") and name.count(".") >= 1}
    return found


def test_every_sub_package_is_a_layer():
    packages = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()}
    assert packages == set(LAYERS)


@pytest.mark.parametrize("layer", LAYERS)
def test_no_upward_imports(layer):
    rank = {name: i for i, name in enumerate(LAYERS)}
    upward = {
        str(path.relative_to(ROOT)): sorted(p for p in _imported_packages(path) if rank.get(p, -1) > rank[layer])
        for path in (ROOT / layer).rglob("*.py")
    }
    assert not {k: v for k, v in upward.items() if v}, f"{layer} imports from layers above it"


# ---- import cycles between modules ------------------------------------------------------------

MODULES = {
    ".".join(("graspgen", *path.relative_to(ROOT).with_suffix("").parts)).removesuffix(".__init__"): path
    for path in ROOT.rglob("*.py")
}


def _imported_modules(path: Path) -> set[str]:
    """The graspgen modules a file imports (lazy imports too): ``from a.b import c`` counts as
    ``a.b.c`` where that is a module, else as ``a.b``; ``import a.b.c`` as the longest module."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES else node.module
                     for a in node.names]  # fmt: skip
        else:
            continue
        for name in names:
            while name and name not in MODULES:
                name = name.rpartition(".")[0]
            if name.startswith("graspgen"):
                found.add(name)
    return found


def _import_graph() -> dict[str, set[str]]:
    """Module → the modules it imports, without the root package ``graspgen`` (every module may
    read ``graspgen.__version__``; its ``__getattr__`` imports the pipeline on first use)."""
    graph = {name: _imported_modules(path) - {name, "graspgen"} for name, path in MODULES.items()}
    graph.pop("graspgen")
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while not component or component[-1] != v:
                component.append(stack.pop())
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_lazy_imports_are_seen():
    assert "graspgen.ablation.report" in _imported_modules(MODULES["graspgen.ablation.runner"])
    assert "graspgen.synthetic" in _imported_modules(MODULES["graspgen.ablation.runner"])  # inside run_ablation


@pytest.mark.parametrize(
    "low, high",
    [
        ("graspgen.ablation.report", "graspgen.ablation.runner"),
        ("graspgen.pipeline.bundle", "graspgen.pipeline.pipeline"),
    ],
)
def test_one_way_imports(low, high):
    """Once circles: the report and the bundle are imported by the runner and the pipeline, not the other way."""
    assert low in _imported_modules(MODULES[high])
    assert high not in _imported_modules(MODULES[low])


def test_no_import_cycles():
    """No modules import each other, directly or round a circle, at any depth of a file."""
    assert _cycles(_import_graph()) == []
