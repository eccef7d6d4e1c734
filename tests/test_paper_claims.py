"""The claims of Renzaglia & Martinelli (SSRR 2010, section IV) on the paper's scenes, 20 seeds
each (seeded deployments around a corner or edge point). Same field parameters for ``leader`` and
``field``: the defaults, untuned for either."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from troopers import load_scenario, run_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SEEDS = range(20)


@lru_cache(maxsize=None)
def runs(figure: str, strategy: str) -> tuple[dict, ...]:
    sc = load_scenario(SCENARIOS / f"{figure}.toml")
    return tuple(run_scenario(sc.replace(strategy=strategy, seed=s)).summary for s in SEEDS)


@pytest.mark.parametrize("figure", ["paper-fig2", "paper-fig3", "paper-fig4", "paper-fig6"])
def test_leader_always_completes(figure):
    for s in runs(figure, "leader"):
        assert s["termination"] == "complete", s["seed"]
        assert s["explored_fraction"] >= 0.99 and s["wall_contacts"] == 0


@pytest.mark.parametrize("figure", ["paper-fig3", "paper-fig6"])
def test_field_alone_fails_in_a_clear_share_of_runs(figure):
    failed = [s["termination"] != "complete" or s["explored_fraction"] < 0.99 for s in runs(figure, "field")]
    assert np.mean(failed) >= 0.5
    assert all(s["wall_contacts"] == 0 for s in runs(figure, "field"))


def test_fig4_both_can_finish_and_the_leader_is_faster():
    leader, field = runs("paper-fig4", "leader"), runs("paper-fig4", "field")
    finished = [s for s in field if s["termination"] == "complete"]
    assert finished, "the field alone should finish some fig. 4 runs"
    t_max = load_scenario(SCENARIOS / "paper-fig4.toml").t_max
    mean_t99 = lambda rs: np.mean([s["t_99"] if s["t_99"] is not None else t_max for s in rs])  # noqa: E731
    assert mean_t99(leader) < mean_t99(finished) <= mean_t99(field)
