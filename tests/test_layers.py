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
