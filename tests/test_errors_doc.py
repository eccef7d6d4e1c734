"""docs/errors.md names a test for every class of bad input and fault: each must exist."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_test_the_error_table_names_exists():
    named = re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", (ROOT / "docs" / "errors.md").read_text())
    assert len(named) >= 20
    for file, name in named:
        tree = ast.parse((ROOT / file).read_text())
        tests = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert name in tests, f"docs/errors.md names {file}::{name}, which does not exist"
