"""The layers of docs/architecture.md hold: no import cycle between troopers' modules and packages
(run-time imports; the contracts of pyproject.toml are checked by ``lint-imports`` in CI)."""

from __future__ import annotations

import pytest


def test_no_import_cycle_between_the_top_level_modules():
    grimp = pytest.importorskip("grimp", reason="grimp comes with the test extra (pip install -e '.[test]')")
    graph = grimp.build_graph("troopers", exclude_type_checking_imports=True)
    tops = sorted({".".join(m.split(".")[:2]) for m in graph.modules if m.count(".") >= 1})
    edges = {a: {b for b in tops if b != a and graph.direct_import_exists(importer=a, imported=b, as_packages=True)}
             for a in tops}
    done: set[str] = set()

    def visit(node: str, path: list[str]) -> None:
        for nxt in edges[node]:
            assert nxt not in path, "import cycle: " + " -> ".join(path[path.index(nxt):] + [nxt])
            if nxt not in done:
                visit(nxt, path + [nxt])
        done.add(node)

    for top in tops:
        if top not in done:
            visit(top, [top])


def test_no_module_imports_a_private_name_from_another_package():
    """A name with a leading underscore is its package's own: ``from ..other import _name`` (or
    from a sub-package) is a private import across packages."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "src" / "troopers"
    found = []
    for path in root.rglob("*.py"):
        package = path.parent.relative_to(root).parts
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                target = (*base, *(node.module or "").split(".")) if node.module else base
                other = tuple(target[: len(package)]) != package or len(target) > len(package) + 1
                for alias in node.names:
                    if other and alias.name.startswith("_") and not alias.name.startswith("__"):
                        found.append(f"{path.relative_to(root)}: from {'.' * node.level}{node.module or ''} import {alias.name}")
    assert not found, found


def test_a_planar_scenario_loads_nothing_of_the_3d_simulator():
    import subprocess
    import sys

    code = ("import sys; from troopers import Scenario; Scenario().with_overrides({'map': 'open'}); "
            "print(sorted(m for m in sys.modules if m.startswith('troopers.space')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
