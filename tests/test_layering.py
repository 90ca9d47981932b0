"""The import layering of docs/design.md §2: sim <- planner_service <- analytics <- dock, never the
reverse. Every import statement counts, at the top of a module or inside a function (the heavy
libraries are imported where they are used, and so may a layer's modules be)."""

from __future__ import annotations

import ast

import pytest

from planner_service import REPO_ROOT

LAYERS = ["sim", "planner_service", "analytics", "dock"]  # each may import those before it


def _imported_packages(path) -> set[tuple[str, int]]:
    tree = ast.parse(path.read_text(), str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {(alias.name.split(".")[0], node.lineno) for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add((node.module.split(".")[0], node.lineno))
    return found


@pytest.mark.parametrize("layer", LAYERS)
def test_no_package_imports_one_above_it(layer):
    above = set(LAYERS[LAYERS.index(layer) + 1 :])
    offences = [
        f"{path.relative_to(REPO_ROOT)}:{line} imports {pkg}"
        for path in sorted((REPO_ROOT / layer).rglob("*.py"))
        for pkg, line in _imported_packages(path)
        if pkg in above
    ]
    assert not offences, "; ".join(offences)
