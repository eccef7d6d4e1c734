"""The incremental frontier set against a full-map recomputation, during real runs."""

from __future__ import annotations

import numpy as np
import pytest

from troopers.belief import BeliefMap, frontier_mask
from troopers.grid import Grid
from troopers.policies import make_policy
from troopers.sim import SimConfig, Simulation
from troopers.team import Deployment

from .conftest import random_truth


def frontier_set(b: BeliefMap) -> set[tuple[int, int]]:
    return {tuple(rc) for rc in b.frontier_rc().tolist()}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_incremental_frontiers_equal_full_recompute_every_step(seed):
    rng = np.random.default_rng(seed)
    occ = random_truth(rng, 70, 70, 0.08).astype(bool)
    occ[1:6, 1:6] = False
    grid = Grid(occ, 0.05, name="random")
    sim = Simulation(grid, Deployment(((0.15, 0.15),), robots=3, spread=0.2), make_policy("nearest"),
                     SimConfig(sensor_range=0.6, t_max=40.0))
    sim.reset(seed)
    previous = sim.beliefs[0].known.copy()
    done = False
    while not done:
        done = sim.step()
        for b in sim.beliefs:
            ref = frontier_mask(b.known)
            assert frontier_set(b) == {tuple(rc) for rc in np.argwhere(ref).tolist()}
            assert b.n_frontier == ref.sum()
        known = sim.beliefs[0].known
        assert ((previous >= 0) <= (known >= 0)).all()  # knowledge is monotone
        assert np.array_equal(known[previous >= 0], previous[previous >= 0])
        previous = known.copy()


def test_merge_is_a_union_and_keeps_frontiers_exact():
    rng = np.random.default_rng(3)
    truth = random_truth(rng, 30, 30, 0.2)
    a, b = BeliefMap(truth.shape), BeliefMap(truth.shape)
    ma, mb = rng.random(truth.shape) < 0.4, rng.random(truth.shape) < 0.4
    a.known[ma] = truth[ma]
    b.known[mb] = truth[mb]
    a.mark_changed(np.flatnonzero(ma))
    b.mark_changed(np.flatnonzero(mb))
    a.merge(b)
    assert np.array_equal(a.known >= 0, ma | mb)
    assert frontier_set(a) == {tuple(rc) for rc in np.argwhere(frontier_mask(a.known)).tolist()}


def test_outside_of_the_map_is_not_unknown():
    b = BeliefMap((3, 3))
    b.known[:] = 0
    b.mark_changed(np.arange(9))
    assert b.n_frontier == 0
