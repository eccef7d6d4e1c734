"""The layers of docs/architecture.md hold: no import cycle between troopers' modules and packages
(run-time imports; the contracts of pyproject.toml are checked by ``lint-imports`` in CI)."""

from __future__ import annotations

import pytest

grimp = pytest.importorskip("grimp")


def test_no_import_cycle_between_the_top_level_modules():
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
