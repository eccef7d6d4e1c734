"""Dijkstra to the nearest frontier against scipy's csgraph on the same graph."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from troopers.belief import BeliefMap, frontier_mask
from troopers.planning import Planner
from troopers.segment import EPS_PLAN, segment_free


def random_belief(rng, h, w):
    known = rng.choice(np.array([-1, 0, 1], np.int8), size=(h, w), p=[0.25, 0.6, 0.15])
    return known


def csgraph_distances(known, start):
    """Reference: 8-connected known-free graph, diagonals only where both side cells are free."""
    h, w = known.shape
    free = known == 0
    rows, cols, vals = [], [], []
    for r in range(h):
        for c in range(w):
            if not free[r, c]:
                continue
            for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
                rr, cc = r + dr, c + dc
                if not (0 <= rr < h and 0 <= cc < w and free[rr, cc]):
                    continue
                if dr and dc and not (free[r, cc] and free[rr, c]):
                    continue
                rows.append(r * w + c)
                cols.append(rr * w + cc)
                vals.append(math.sqrt(2) if dr and dc else 1.0)
    g = coo_matrix((vals, (rows, cols)), shape=(h * w, h * w)).tocsr()
    return dijkstra(g, directed=False, indices=start[0] * w + start[1]).reshape(h, w)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 100_000))
def test_distances_match_csgraph(seed):
    rng = np.random.default_rng(seed)
    known = random_belief(rng, 15, 18)
    free = np.argwhere(known == 0)
    start = tuple(free[rng.integers(len(free))])
    planner = Planner(known.shape)
    got = planner.distances(known, start)
    ref = csgraph_distances(known, start)
    assert np.array_equal(np.isinf(got), np.isinf(ref))
    assert np.allclose(got[np.isfinite(ref)], ref[np.isfinite(ref)])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 100_000))
def test_nearest_frontier_is_closest_by_path_length_and_path_is_free(seed):
    rng = np.random.default_rng(seed)
    known = random_belief(rng, 15, 18)
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    free = np.argwhere(known == 0)
    r0, c0 = free[rng.integers(len(free))]
    x, y = c0 + rng.random(), r0 + rng.random()
    planner = Planner(known.shape)
    ref = csgraph_distances(known, (r0, c0))
    fr = frontier_mask(known)
    target, wps = planner.plan(b.known, b.frontier_bits, (x, y))
    reachable = fr & np.isfinite(ref)
    if not reachable.any():
        assert target == -1 and wps is None
        return
    w = known.shape[1]
    assert fr[target // w, target % w]
    assert math.isclose(ref[target // w, target % w], ref[reachable].min())
    # way points end at the target's centre and every leg stays on known-free cells
    assert tuple(wps[-1]) == (target % w + 0.5, target // w + 0.5)
    legs = np.vstack([[x, y], wps])
    for (ax, ay), (bx, by) in zip(legs[:-1], legs[1:]):
        assert segment_free(known, ax, ay, bx, by, EPS_PLAN)


def test_shortened_path_in_open_room_is_straight():
    known = np.zeros((30, 30), np.int8)
    known[:, 29] = -1  # frontier along column 28
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    target, wps = Planner(known.shape).plan(b.known, b.frontier_bits, (2.5, 15.5))
    assert target == 15 * 30 + 28
    assert len(wps) == 1


def test_path_goes_around_a_wall():
    known = np.zeros((20, 20), np.int8)
    known[0:15, 10] = 1
    known[:, 19] = -1
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    planner = Planner(known.shape)
    target, wps = planner.plan(b.known, b.frontier_bits, (5.5, 2.5))
    assert len(wps) >= 2 and wps[:, 1].max() >= 15.0  # passes above the wall's end
    assert planner.distance_to(target) > 13


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 40.0))
def test_searches_towards_given_cells_match_csgraph(seed, radius):
    rng = np.random.default_rng(seed)
    known = random_belief(rng, 23, 31)
    known[11, 15] = 0
    ref = csgraph_distances(known, (11, 15)).reshape(-1)
    p = Planner(known.shape)
    targets = rng.choice(known.size, size=12, replace=False)
    within = p.distances_within(known, targets, (15.5, 11.5), radius)
    clear = np.abs(ref[targets] - radius) > 1e-9  # (rounding may put a target on the rim either side)
    expect = np.where(ref[targets] <= radius, ref[targets], np.inf)
    assert np.array_equal(np.isinf(within[clear]), np.isinf(expect[clear]))
    assert np.allclose(within[np.isfinite(within)], ref[targets][np.isfinite(within)])
    for t in targets[np.isfinite(within)]:  # the way points from that search end at the target
        assert p.waypoints_to(known, (15.5, 11.5), int(t))[-1].tolist() == [t % 31 + 0.5, t // 31 + 0.5]
    k = p.nearest_target(known, targets, (15.5, 11.5))
    if np.isinf(ref[targets]).all():
        assert k == -1
    else:
        assert ref[targets[k]] == pytest.approx(ref[targets].min())
        assert p.distance_to(int(targets[k])) == pytest.approx(ref[targets[k]])



@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frontier_field_answers_stay_exact_while_the_map_grows(seed, monkeypatch):
    """A field built on an early map answers later queries only with closest frontiers of the
    later map (checked against a full search each time); lapsed answers fall back to a search."""
    from troopers import planning

    from .conftest import random_truth

    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 50, 70, 0.1)
    known = np.where(rng.random(truth.shape) < 0.55, truth, -1).astype(np.int8)
    known[1:-1, 1:-1][truth[1:-1, 1:-1] == 0] = np.where(rng.random((48, 68)) < 0.9, 0, -1)[truth[1:-1, 1:-1] == 0]
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    monkeypatch.setattr(planning, "_CHEAP", 0)
    monkeypatch.setattr(planning, "_FIRST_FIELD", 1)
    planner, reference = Planner(known.shape), Planner(known.shape)
    free = np.argwhere(b.known == 0)
    r0, c0 = free[0]
    planner.plan(b.known, b.frontier_bits, (c0 + 0.5, r0 + 0.5))  # builds the field
    assert planner.fields_built == 1
    monkeypatch.setattr(planning, "_CHEAP", 10**9)  # no rebuild from here on
    hidden = np.flatnonzero(b.known.reshape(-1) < 0)
    answered = lapsed = 0
    for step in range(6):  # reveal a fifth of the unknown cells, then query from everywhere
        reveal = rng.choice(hidden, size=len(hidden) // 5, replace=False)
        b.known.reshape(-1)[reveal] = truth.reshape(-1)[reveal]
        b.mark_changed(reveal)
        hidden = np.flatnonzero(b.known.reshape(-1) < 0)
        for r, c in np.argwhere(b.known == 0)[::7]:
            target, wps = planner.plan(b.known, b.frontier_bits, (c + 0.5, r + 0.5))
            answered += planner._last_from_field
            lapsed += not planner._last_from_field
            ref = reference.distances(b.known, (r, c))
            frontier = (b.frontier_map()) & np.isfinite(ref)
            if target < 0:
                assert not frontier.any()
                continue
            w = known.shape[1]
            assert frontier[target // w, target % w]
            assert math.isclose(ref[target // w, target % w], ref[frontier].min(), abs_tol=1e-9)
            legs = np.vstack([[c + 0.5, r + 0.5], wps])
            assert all(segment_free(b.known, *p, *q, EPS_PLAN) for p, q in zip(legs[:-1], legs[1:]))
    assert planner.fields_built == 1 and answered > 0 and lapsed > 0


def test_planning_many_robots_at_once_equals_planning_each():
    rng = np.random.default_rng(9)
    known = random_belief(rng, 30, 40)
    known[0:5, 0:5] = 1
    known[2, 2] = 0  # a walled-in cell: no frontier to reach from it
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    free = np.argwhere(known == 0)[::5]
    free[0] = (2, 2)
    xy = np.column_stack([free[:, 1] + rng.random(len(free)), free[:, 0] + rng.random(len(free))])
    robots = np.arange(len(xy))[::-1]
    many = Planner(known.shape).plan_many(b.known, b.frontier_bits, xy, robots)
    one = Planner(known.shape)
    for i, (target, wps) in zip(robots, many):
        t, w = one.plan(b.known, b.frontier_bits, tuple(xy[i]))
        assert target == t and (wps is None) == (w is None)
        assert w is None or np.array_equal(wps, w)
    assert any(t >= 0 for t, _ in many) and any(t < 0 for t, _ in many)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 100_000), st.sampled_from([1, 50, 10**9]))
def test_a_shared_search_gives_each_robot_a_closest_frontier(seed, budget):
    """Robots that replan together share one search from all frontier cells: each still gets a
    closest frontier by path length (csgraph), over free legs; robots it does not reach within its
    budget (1 cell: hardly any) search on their own, and walled-in ones get none."""
    rng = np.random.default_rng(seed)
    known = random_belief(rng, 24, 30)
    known[0:5, 0:5] = 1
    known[2, 2] = 0  # walled in
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    free = np.argwhere(known == 0)
    pick = free[rng.choice(len(free), size=min(12, len(free)), replace=False)]
    pick[0] = (2, 2)
    xy = np.column_stack([pick[:, 1] + rng.random(len(pick)), pick[:, 0] + rng.random(len(pick))])
    robots = np.arange(len(xy))
    planner = Planner(known.shape)
    planner._record(b.known).search_cost = budget
    got = planner.plan_many(b.known, b.frontier_bits, xy, robots, b.frontier_flat())
    assert not planner._marks().any()
    w = known.shape[1]
    for (r, c), (x, y), (target, wps) in zip(pick, xy, got):
        ref = csgraph_distances(known, (r, c))
        reachable = (b.frontier_map()) & np.isfinite(ref)
        if not reachable.any():
            assert target == -1 and wps is None
            continue
        assert reachable.flat[target]
        assert math.isclose(ref.flat[target], ref[reachable].min(), abs_tol=1e-9)
        legs = np.vstack([[x, y], wps])
        assert legs[-1].tolist() == [target % w + 0.5, target // w + 0.5]
        assert all(segment_free(b.known, *p, *q, EPS_PLAN) for p, q in zip(legs[:-1], legs[1:]))
    assert got[0][0] == -1


def test_a_shared_search_that_does_not_pay_is_tried_ever_more_rarely():
    from troopers.planning import _SHARED_BACKOFF_MAX, _FieldRecord

    rec = _FieldRecord(np.zeros((2, 2), np.int8))
    rec.search_cost = 100.0
    skips = []
    for _ in range(8):  # 3 robots answered for 1000 cells: more than their own 300
        rec.shared_paid(1000, 3)
        skips.append(rec.shared_skip)
    assert skips == [2, 4, 8, 16, 32, 64, 64, 64] and _SHARED_BACKOFF_MAX == 64
    rec.shared_skip = 0
    rec.shared_paid(250, 3)  # cheaper than 3 own searches: tried again next time, backoff reset
    assert rec.shared_skip == 0
    rec.shared_paid(1000, 3)
    assert rec.shared_skip == 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_searches_that_run_out_of_their_allowance_are_served_by_one_shared_search(seed, monkeypatch):
    """Late in a mission (a lapsed field, robots far from the frontier) the robots' own A*
    searches share one allowance per call; once it is spent, one shared search from all frontier
    cells answers the rest: each still gets a closest frontier by path length."""
    from troopers import planning

    from .conftest import random_truth

    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 40, 60, 0.1)
    known = np.where(rng.random(truth.shape) < 0.6, truth, -1).astype(np.int8)
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    monkeypatch.setattr(planning, "_CHEAP", 0)
    monkeypatch.setattr(planning, "_FIRST_FIELD", 1)
    planner = Planner(known.shape)
    r0, c0 = np.argwhere(b.known == 0)[0]
    planner.plan(b.known, b.frontier_bits, (c0 + 0.5, r0 + 0.5))  # builds the field
    assert planner.fields_built == 1
    monkeypatch.setattr(planning, "_CHEAP", 10**9)  # no rebuild from here on
    hidden = np.flatnonzero(b.known.reshape(-1) < 0)
    reveal = rng.choice(hidden, size=len(hidden) // 2, replace=False)  # the field lapses in places
    b.known.reshape(-1)[reveal] = truth.reshape(-1)[reveal]
    b.mark_changed(reveal)
    monkeypatch.setattr(planning, "_OWN_SHARE", 10**9)  # an allowance of (about) nothing
    planner._record(b.known).search_cost = 1  # and a first shared search that gives up at once
    free = np.argwhere(b.known == 0)
    pick = free[rng.choice(len(free), size=min(15, len(free)), replace=False)]
    xy = np.column_stack([pick[:, 1] + 0.5, pick[:, 0] + 0.5])
    got = planner.plan_many(b.known, b.frontier_bits, xy, np.arange(len(xy)), b.frontier_flat())
    assert not planner._marks().any()
    reference = Planner(known.shape)
    for (r, c), (target, wps) in zip(pick, got):
        ref = reference.distances(b.known, (r, c))
        reachable = b.frontier_map() & np.isfinite(ref)
        if not reachable.any():
            assert target == -1
            continue
        assert reachable.flat[target]
        assert math.isclose(ref.flat[target], ref[reachable].min(), abs_tol=1e-9)
