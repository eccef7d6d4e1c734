"""One suite for every strategy: invariants, determinism, completion; then what sets the frontier
baselines apart: the frontier targets, the random draw, and the coordination of ``utility``."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import ndimage

from troopers import Scenario, load_scenario, run_scenario
from troopers.belief import BeliefMap, frontier_mask
from troopers.errors import ScenarioError
from troopers.grid import Grid
from troopers.planning import Planner
from troopers.policies import BUILTIN_STRATEGIES, make_policy, strategy_names, strategy_parameters
from troopers.policies.planned import FrontierChaser, frontier_targets
from troopers.policies.random_frontier import RandomChaser
from troopers.policies.utility import UtilityChaser
from troopers.scenario import build_simulation
from troopers.sim import Simulation
from troopers.team import Deployment
from troopers.view import Planning, TeamView

ALL = ["leader", "field", "nearest", "utility", "random", "troopers"]
PLANNED = ["leader", "nearest", "utility", "random", "troopers"]  # a robot on shortest paths never stalls
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
strip = lambda s: {k: v for k, v in s.items() if k != "wall_clock_s"}  # noqa: E731


def test_the_suite_covers_every_shipped_strategy():
    assert sorted(ALL) == sorted(BUILTIN_STRATEGIES) and set(ALL) <= set(strategy_names())


def sealed_rooms() -> Grid:
    """Two rooms of 2.5 m x 3 m; the right one can never be reached."""
    occ = np.zeros((60, 100), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 50] = True
    return Grid(occ, 0.05, name="sealed")


@pytest.mark.parametrize("strategy", ALL)
def test_invariants_hold_every_step(strategy):
    sc = Scenario(map="office", robots=3, strategy=strategy, seed=4, t_max=40.0)
    sim = build_simulation(sc)
    sim.reset(sc.seed)
    explored = [sim.series.explored[-1]]
    travelled = sim.travelled.copy()
    while not sim.step():
        live = np.flatnonzero(sim.active)
        cells = np.floor(sim.xy[live]).astype(int)
        assert not sim.grid.occupied[cells[:, 1], cells[:, 0]].any()  # never in a wall
        for i, (c, r) in zip(live, cells):  # ... and only where its own map knows it is free
            assert sim.belief_of(int(i)).known[r, c] == 0
        assert np.isfinite(sim.xy).all() and np.isfinite(sim.vel).all()
        assert (sim.travelled >= travelled).all()
        travelled = sim.travelled.copy()
        explored.append(sim.series.explored[-1])
    f = np.asarray(explored)
    assert (f >= 0).all() and (f <= 1).all() and (np.diff(f) >= 0).all()
    r = sim.result()
    assert r.wall_contacts == 0 and r.is_finite()
    assert all(p >= 0 for p in r.path_length) and 0 <= r.explored_fraction <= 1
    assert f[-1] > f[0]  # and every strategy gets beyond its first scans


@pytest.mark.parametrize("strategy", ALL)
def test_same_seed_same_run_and_seeds_differ(strategy):
    sc = Scenario(map="paper-fig3", robots=3, strategy=strategy, t_max=15.0)
    a, b, c = (run_scenario(sc.replace(seed=s)) for s in (5, 5, 6))
    assert strip(a.summary) == strip(b.summary)
    assert np.array_equal(a.trajectories, b.trajectories) and np.array_equal(a.explored, b.explored)
    assert not np.array_equal(a.trajectories[0], c.trajectories[0])  # seeded deployment differs


@pytest.mark.parametrize("strategy", ALL)
def test_every_strategy_completes_an_open_room(strategy):
    r = run_scenario(Scenario(map="open", robots=3, strategy=strategy, seed=0, t_max=300.0))
    assert r.termination == "complete" and r.explored_fraction >= 0.99 and r.wall_contacts == 0
    assert r.t_50 <= r.t_90 <= r.t_99 <= r.t_complete == r.sim_time


@pytest.mark.parametrize("strategy", PLANNED)
def test_planned_strategies_complete_rooms_with_doors(strategy):
    # (the field alone stalls here; tests/test_paper_claims.py holds that claim)
    r = run_scenario(Scenario(map="office", robots=3, strategy=strategy, seed=2, t_max=400.0))
    assert r.termination == "complete" and r.explored_fraction >= 0.99 and r.wall_contacts == 0


@pytest.mark.parametrize("strategy", PLANNED)
def test_unreachable_region_still_completes(strategy):
    sim = Simulation(sealed_rooms(), Deployment(((0.5, 0.5),), robots=2), make_policy(strategy))
    r = sim.run(seed=0)
    assert r.termination == "complete" and r.explored_fraction >= 0.99 and r.wall_contacts == 0


@pytest.mark.parametrize("strategy, key, value", [("utility", "beta", 0.0), ("utility", "beta", float("inf")),
                                                   ("utility", "target_spacing", -1.0),
                                                   ("random", "target_spacing", True)])
def test_bad_parameters_name_the_key(strategy, key, value):
    assert key in strategy_parameters(strategy)
    with pytest.raises(ScenarioError, match=key):
        make_policy(strategy, **{key: value})


# ------------------------------------------------------------------------ frontier targets
@pytest.mark.parametrize("seed", range(6))
def test_one_target_per_piece_of_frontier(seed):
    rng = np.random.default_rng(seed)
    known = rng.choice(np.array([-1, 0, 0, 1], dtype=np.int8), size=(37, 53))
    belief = BeliefMap(known.shape)
    belief.known[:] = known
    belief.mark_changed(np.arange(known.size))
    spacing = int(rng.integers(1, 12))
    targets = frontier_targets(belief, spacing)
    # the oracle: 8-connected components of the full-map frontier mask, cut by the square grid
    labels, _ = ndimage.label(frontier_mask(known), structure=np.ones((3, 3)))
    rows, cols = np.nonzero(labels)
    pieces = {(labels[r, c], r // spacing, c // spacing) for r, c in zip(rows, cols)}
    tr, tc = targets // known.shape[1], targets % known.shape[1]
    assert frontier_mask(known)[tr, tc].all()
    assert sorted((labels[r, c], r // spacing, c // spacing) for r, c in zip(tr, tc)) == sorted(pieces)
    assert (np.diff(targets) > 0).all()


# --------------------------------------------------------------- choosing targets directly
def corridor(length: int = 120) -> BeliefMap:
    """A known corridor 3 cells wide along row 4, open to unknown space at both ends."""
    b = BeliefMap((9, length))
    b.known[:] = 1
    b.known[3:6, 5:length - 5] = -1
    b.known[3:6, 10:length - 10] = 0
    b.mark_changed(np.arange(b.known.size))
    return b


def team(belief: BeliefMap, xy, own_maps: bool = False) -> TeamView:
    """The view a chaser reads: one sub-team on ``belief``, robots at ``xy`` (cells), 0.05 m cells,
    2 m sensors; with ``own_maps``, one radio sub-team whose robots each hold a copy of ``belief``
    (maps sent by messages)."""
    n = len(xy)
    grid = Grid(np.zeros(belief.shape, bool), 0.05)
    beliefs = [belief] + [belief.copy() for _ in range(n - 1)] if own_maps else [belief]
    team_of = np.arange(n, dtype=np.int64) if own_maps else np.zeros(n, np.int64)
    state = SimpleNamespace(n_robots=n, xy=np.asarray(xy, float), team_of=team_of, labels=np.zeros(n, np.int64),
                            active=np.ones(n, bool), beliefs=beliefs, planner=Planner(belief.shape),
                            resolution=0.05, grid=grid, world=grid, config=SimpleNamespace(sensor_range=2.0))
    state._planning_service = lambda: Planning(state)
    return TeamView(state)


@pytest.mark.parametrize("own_maps", [False, True], ids=["one map", "maps sent"])
def test_nearest_sends_a_pair_to_one_end_and_utility_splits_it(own_maps):
    """With maps sent by messages each robot has its own; the radio's sub-team still splits the pair."""
    b = corridor()  # from column 50 the left frontier (column 10) is 2 m away, the right (109) 2.95 m
    sim = team(b, [(50.5, 4.5), (50.7, 4.5)], own_maps)
    robots = np.arange(2)
    near = FrontierChaser(2).choose(sim, robots)
    assert near[0][0] % 120 == near[1][0] % 120 == 10
    split = UtilityChaser(2, beta=0.2, spacing_cells=20).choose(sim, robots)
    assert sorted(t % 120 for t, _ in split.values()) == [10, 109]
    for t, route in split.values():  # way points end at the target's centre, in metres
        assert route.waypoints[-1].tolist() == pytest.approx([(t % 120 + 0.5) * 0.05, (t // 120 + 0.5) * 0.05])
    # with cost weighted heavily, the 0.95 m detour is not worth it: both take the near end
    both = UtilityChaser(2, beta=5.0, spacing_cells=20).choose(sim, robots)
    assert [t % 120 for t, _ in both.values()] == [10, 10]


def test_utility_avoids_a_target_another_robot_holds():
    b = corridor()
    sim = team(b, [(50.5, 4.5), (50.5, 4.5)])
    chaser = UtilityChaser(2, beta=0.2, spacing_cells=20)
    alone = chaser.choose(sim, np.array([0]))[0][0]
    assert alone % 120 == 10
    chaser.target[1] = alone  # robot 1 already heads for the near end
    assert chaser.choose(sim, np.array([0]))[0][0] % 120 == 109


def test_random_draws_uniformly_among_reachable_targets_only():
    b = BeliefMap((20, 60))
    b.known[:] = 1
    b.known[2:18, 2:58] = -1
    b.known[4:16, 4:28] = 0  # the robot's room ...
    b.known[4:16, 32:56] = 0  # ... and a room it cannot reach
    b.mark_changed(np.arange(b.known.size))
    sim = team(b, [(10.5, 10.5)])
    cands = frontier_targets(b, 6)
    reachable = cands[cands % 60 < 30]
    assert 0 < len(reachable) < len(cands)
    chaser = RandomChaser(1, np.random.default_rng(0), 6)
    picks = [chaser.choose(sim, np.array([0]))[0][0] for _ in range(60 * len(reachable))]
    counts = np.array([picks.count(t) for t in reachable])
    assert set(picks) == set(reachable.tolist())
    assert counts.min() > 30 and counts.max() < 90  # about 60 each


# -------------------------------------------------------------------- spreading the team
def shared_target_share(strategy: str, seed: int) -> float:
    """Share of the steps in which two robots head for the same frontier target."""
    sc = load_scenario(SCENARIOS / "paper-fig2.toml").replace(strategy=strategy, seed=seed)
    sim = build_simulation(sc)
    sim.reset(seed)
    shared = steps = 0
    while not sim.step():
        t = sim.policy._chaser.target[sim.active]
        t = t[t >= 0]
        steps += 1
        shared += len(np.unique(t)) < len(t)
    return shared / steps


def test_utility_spreads_the_team_over_the_frontier():
    near = np.mean([shared_target_share("nearest", s) for s in range(3)])
    util = np.mean([shared_target_share("utility", s) for s in range(3)])
    assert util < 0.5 * near

