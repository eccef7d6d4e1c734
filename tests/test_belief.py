"""The incremental frontier set against a full-map recomputation, during real runs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers.belief import BUCKET, BeliefMap, frontier_mask
from troopers.grid import Grid
from troopers.policies import make_policy
from troopers.sim import SimConfig, Simulation
from troopers.team import Deployment

from .conftest import random_truth


def frontier_set(b: BeliefMap) -> set[tuple[int, int]]:
    return {tuple(rc) for rc in b.frontier_index().tolist()}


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
            assert np.array_equal(b.frontier_set[3][0], block_counts(ref))
        known = sim.beliefs[0].known
        assert ((previous >= 0) <= (known >= 0)).all()  # knowledge is monotone
        assert np.array_equal(known[previous >= 0], previous[previous >= 0])
        previous = known.copy()


def block_counts(mask: np.ndarray) -> np.ndarray:
    h, w = mask.shape
    padded = np.zeros((-(-h // BUCKET) * BUCKET, -(-w // BUCKET) * BUCKET), int)
    padded[:h, :w] = mask
    return padded.reshape(padded.shape[0] // BUCKET, BUCKET, -1, BUCKET).sum(axis=(1, 3))


def brute_nearest(b: BeliefMap, qx: float, qy: float, res: float) -> int:
    """The closest frontier cell, the lowest flat index among equally close ones (the reference)."""
    w = b.shape[1]
    best, out = np.inf, -1
    for f in np.sort(b.frontier_flat()):
        d2 = ((f % w + 0.5) * res - qx) ** 2 + ((f // w + 0.5) * res - qy) ** 2
        if d2 < best:
            best, out = d2, int(f)
    return out


@pytest.mark.parametrize("n_cells", [0, 40, 3000])
def test_nearest_frontier_equals_a_scan_of_the_whole_list(n_cells):
    rng = np.random.default_rng(n_cells)
    h, w, res = 93, 141, 0.05
    b = BeliefMap((h, w))
    flat = rng.choice(h * w, size=n_cells, replace=False)
    b.known.reshape(-1)[flat] = 0  # isolated free cells in unknown space: every one is a frontier
    b.mark_changed(flat)
    assert b.n_frontier == n_cells
    queries = [(rng.uniform(-2, w + 2), rng.uniform(-2, h + 2)) for _ in range(200)]
    queries += [(c + 0.5, r + 0.5) for r, c in rng.integers(0, (h, w), size=(100, 2))]  # many exact ties
    for x, y in queries:
        assert b.nearest((x * res, y * res), res) == brute_nearest(b, x * res, y * res, res), (x, y)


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
    assert np.array_equal(a.frontier_set[3][0], block_counts(frontier_mask(a.known)))


def test_outside_of_the_map_is_not_unknown():
    b = BeliefMap((3, 3))
    b.known[:] = 0
    b.mark_changed(np.arange(9))
    assert b.n_frontier == 0


# ------------------------------------------------------------- any dimension: plane and space
def _reveal(belief, truth, flat):
    k = belief.known.reshape(-1)
    flat = flat[k[flat] < 0]
    k[flat] = truth.reshape(-1)[flat]
    belief.mark_changed(flat, len(flat))
    return flat


def _counts_of(mask):
    """Frontier cells per block of BUCKET cells a side, in the belief's layout (planar maps one layer deep)."""
    m = mask[None] if mask.ndim == 2 else mask
    padded = np.zeros(tuple(-(-n // BUCKET) * BUCKET for n in m.shape), int)
    padded[tuple(slice(0, n) for n in m.shape)] = m
    nz, ny, nx = (n // BUCKET for n in padded.shape)
    return padded.reshape(nz, BUCKET, ny, BUCKET, nx, BUCKET).sum(axis=(1, 3, 5))


def _check(belief):
    oracle = frontier_mask(belief.known, belief.band)
    assert np.array_equal(belief.frontier_map(), oracle)
    assert belief.n_frontier == oracle.sum()
    flat = belief.frontier_flat()
    assert len(set(flat.tolist())) == len(flat) and np.array_equal(np.sort(flat), np.flatnonzero(oracle))
    assert np.array_equal(belief._counts, _counts_of(oracle))
    assert np.array_equal(belief.frontier_at(np.arange(belief.known.size)), oracle.reshape(-1))


def _random_belief(rng, shape):
    if len(shape) == 2:
        return BeliefMap(shape)
    k_lo = int(rng.integers(0, shape[0]))
    return BeliefMap(shape, (k_lo, int(rng.integers(k_lo, shape[0]))))


@pytest.mark.parametrize("dimension", [2, 3])
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), sides=st.lists(st.integers(2, 19), min_size=3, max_size=3))
def test_incremental_frontier_matches_the_oracle(dimension, seed, sides):
    rng = np.random.default_rng(seed)
    shape = tuple(sides[:dimension])
    truth = (rng.random(shape) < 0.3).astype(np.int8)
    b = _random_belief(rng, shape)
    for _ in range(6):
        _reveal(b, truth, rng.choice(truth.size, int(rng.integers(1, truth.size + 1)), replace=True))
        _check(b)
        assert (b.known[b.known >= 0] == truth[b.known >= 0]).all()


@pytest.mark.parametrize("shape", [(17, 23), (6, 7, 8)])
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_merge_equals_the_oracle_of_the_union(shape, seed):
    rng = np.random.default_rng(seed)
    truth = (rng.random(shape) < 0.25).astype(np.int8)
    a = _random_belief(rng, shape)
    b = BeliefMap(shape, a.band if len(shape) == 3 else None)
    _reveal(a, truth, rng.choice(truth.size, 120))
    _reveal(b, truth, rng.choice(truth.size, 120))
    union = np.maximum(a.known, b.known)
    before = a.copy()
    a.merge(b)
    assert np.array_equal(a.known, union)
    _check(a)
    _check(before)  # the copy is independent
    assert (before.known <= a.known).all()


@pytest.mark.parametrize("shape", [(3, 4), (3, 4, 5)])
def test_copy_index_and_rebuild(shape):
    b = BeliefMap(shape)
    cell = tuple(n // 2 for n in shape)
    b.known[cell] = 0
    b.mark_changed(np.array([np.ravel_multi_index(cell, shape)]))
    assert b.frontier_index().tolist() == [list(cell)]
    c = b.copy()
    nxt = cell[:-1] + (cell[-1] + 1,)
    c.known[nxt] = 0
    c.mark_changed(np.array([np.ravel_multi_index(nxt, shape)]))
    assert b.n_frontier == 1 and c.n_frontier == 2
    c.rebuild_frontiers()
    _check(c)


def test_a_belief_refuses_a_band_outside_the_scene():
    with pytest.raises(ValueError, match="band"):
        BeliefMap((4, 5, 6), (2, 4))


@pytest.mark.parametrize("n_cells", [5, 300, 3000])
def test_nearest_frontier_voxel_equals_a_scan_of_the_whole_list(n_cells):
    rng = np.random.default_rng(11)
    shape, res = (17, 40, 33), 0.5
    b = BeliefMap(shape)
    flat = rng.choice(b.known.size, n_cells, replace=False)
    b.known.reshape(-1)[flat] = 0  # isolated free voxels in unknown space: every one is a frontier
    b.mark_changed(flat)
    z, y, x = np.unravel_index(flat, shape)
    centres = (np.stack([x, y, z], axis=1) + 0.5) * res
    for q in rng.uniform(-1, 1.1, (60, 3)) * np.array(shape[::-1]) * res:
        d2 = ((centres - q) ** 2).sum(axis=1)
        assert b.nearest(tuple(q), res) == flat[d2 == d2.min()].min()
