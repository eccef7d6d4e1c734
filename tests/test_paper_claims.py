"""The claims of Renzaglia & Martinelli (SSRR 2010, section IV) on the paper's scenes, 20 seeds
each (seeded deployments around a corner or edge point), judged by :mod:`troopers.claims` from
paired statistics. Same field parameters for ``leader`` and ``field``: the defaults, untuned for
either. Each test states what was measured, including where the claim holds only in part."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import pytest

from troopers import load_scenario, run_scenario
from troopers.claims import baseline_rows, scene_claims

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SEEDS = range(20)


@lru_cache(maxsize=None)
def runs(scene: str, strategy: str) -> tuple:
    sc = load_scenario(SCENARIOS / f"{scene}.toml")
    out = []
    for s in SEEDS:
        r = run_scenario(sc.replace(strategy=strategy, seed=s))
        out.append((r.summary, r.t, r.explored))
    return tuple(out)


def claims(scene: str, *extra: str) -> dict:
    judged = scene_claims(scene, {s: runs(scene, s) for s in ("leader", "field", *extra)})
    return {c.figure: c for c in judged}


def holds(claim) -> list:
    return [p.holds for p in claim.parts]


def test_fig2_the_leader_explores_the_complex_scene_in_every_run():
    assert claims("paper-fig2")[2].verdict == "agrees"


def test_fig3_when_the_leader_is_done_the_field_has_explored_less():
    """Agrees: 20/20 leader runs complete; at each leader's completion time the field's run of the
    same seed has explored less, and is below 99 % in (nearly) every run."""
    fig3 = claims("paper-fig3")[3]
    assert fig3.verdict == "agrees", [p.measured for p in fig3.parts]


def test_fig4_and_5_are_reproduced_only_in_part():
    """Partly: the leader completes every run and reaches 99 % sooner than the field (paired per
    seed, with less stalling), but the field alone completes only a minority of the runs (4 of 20
    measured), where the paper shows it finishing."""
    fig = claims("paper-fig4")
    assert fig[4].verdict == "partly" and holds(fig[4]) == [True, False, True]
    assert fig[5].verdict == "partly" and holds(fig[5]) == [True, False, True, True]


def test_fig6_and_7_the_field_stops_in_a_local_minimum_and_the_leader_finishes():
    fig = claims("paper-fig6")
    assert fig[6].verdict == "agrees" and fig[7].verdict == "agrees", [p.measured for c in fig.values() for p in c.parts]


@pytest.mark.parametrize("scene", ["paper-fig3", "paper-fig4"])
def test_on_the_papers_small_scenes_nearest_frontier_is_faster_than_the_leader(scene):
    """Not a claim of the paper: measured. Every robot to its own nearest frontier reaches 99 %
    sooner than the leader with troopers, paired per seed (report.md says so)."""
    nearest = {r["strategy"]: r for r in baseline_rows({s: runs(scene, s) for s in ("leader", "nearest")})}["nearest"]
    assert nearest["complete"] == 20 and nearest["beats_reference"], nearest["t99_diff"].text(" s")


@pytest.mark.parametrize("scene", ["paper-fig3", "paper-fig6"])
def test_the_repulsion_keeps_troopers_off_walls(scene):
    """``wall_contacts == 0`` holds by construction of the guarded move; the clearance shows what
    the obstacle repulsion does by itself: in every ``field`` run (all robots in the field) no
    robot came closer than 10 cm to a wall (12-19 cm measured at the defaults)."""
    for s, _, _ in runs(scene, "field"):
        assert s["wall_contacts"] == 0 and s["min_clearance"] > 0.10, s["seed"]
