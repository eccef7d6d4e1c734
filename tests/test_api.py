"""The Python API: troopers.run and the Result object."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import troopers
from troopers.errors import ScenarioError

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_run_from_a_file_with_overrides():
    r = troopers.run(SCENARIOS / "paper-fig3.toml", strategy="field", seed=1, t_max=20.0)
    assert r.strategy == "field" and r.seed == 1 and r.termination in ("timeout", "stalled", "complete")
    t, f = r.coverage
    assert len(t) == r.steps + 1 and np.all(np.diff(f) >= 0)


def test_strategy_parameters_are_validated():
    with pytest.raises(ScenarioError, match="no parameter 'k_atx'"):
        troopers.run(k_atx=1.0)
    with pytest.raises(ScenarioError, match="no parameter 'k_att'"):
        troopers.run(strategy="nearest", k_att=1.0)


def test_result_save_and_plot(tmp_path):
    r = troopers.run(map="open", robots=1, strategy="nearest")
    out = r.save(tmp_path / "r")
    assert (out / "summary.json").exists() and (out / "coverage.csv").exists()
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    from troopers.viz import plot_result

    assert len(plot_result(r)) >= 4


def test_to_frame():
    pytest.importorskip("pandas")
    r = troopers.run(map="open", robots=1, strategy="nearest")
    df = r.to_frame()
    assert list(df.columns) == ["t", "explored_fraction"] and len(df) == r.steps + 1
