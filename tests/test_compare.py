"""Comparing strategies on the same seeds."""

from __future__ import annotations

import csv
import io
import math
from concurrent.futures import Executor

import pytest

from troopers import Scenario
from troopers.cli import main
from troopers.compare import COLUMNS, compare, mean_ci

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

class Serial(Executor):
    def map(self, fn, *iterables, **kwargs):  # type: ignore[override]
        return map(fn, *iterables)


SC = Scenario(map="open", robots=2, t_max=120.0)


def test_mean_ci():
    assert mean_ci([None, None]) == (None, None)
    assert mean_ci([3.0]) == (3.0, None)
    m, h = mean_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and h == pytest.approx(4.302652729911275 * 1.0 / math.sqrt(3))


def test_processes_and_serial_give_the_same_table():
    a = compare(SC, ["nearest", "leader"], range(3), executor=Serial())
    b = compare(SC, ["nearest", "leader"], range(3), workers=2)
    assert a.csv() == b.csv()
    rows = list(csv.DictReader(io.StringIO(a.csv())))
    assert [r["strategy"] for r in rows] == ["nearest", "leader"] and list(rows[0]) == COLUMNS
    assert all(float(r["completion_rate"]) == 1.0 and r["runs"] == "3" for r in rows)
    assert "| nearest | 3 | 100 % |" in a.markdown()
    seeds = sorted((r["strategy"], r["seed"]) for r in a.runs)
    assert seeds == sorted((s, k) for s in ("nearest", "leader") for k in range(3))


def test_compare_command(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--strategies", "nearest,leader", "--seeds", "2", "--workers", "1",
                 "--out", str(out), "--quiet"]) == 0
    assert {p.name for p in out.iterdir()} >= {"comparison.csv", "comparison.md", "runs.csv"}
    assert main(["compare", "--strategies", "nearest,warp", "--out", str(tmp_path / "x")]) == 2
    assert main(["compare", "--seeds", "0", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()
    assert "warp" in capsys.readouterr().err
