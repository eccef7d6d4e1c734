"""Clearance-aware paths and view-pose targets (planning.PathCost, the strategies' path options)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from troopers import ScenarioError
from troopers.belief import BeliefMap, frontier_mask
from troopers.planning import PathCost, Planner
from troopers.policies import make_policy
from troopers.scenario import Scenario, build_simulation
from troopers.segment import EPS_PLAN, NO_HIT, segment_free, segment_hit


# ---------------------------------------------------------------- oracles (whole-map, brute force)
def clearance_d2(known: np.ndarray, radius: float) -> np.ndarray:
    """Squared centre distance of every cell to its nearest occupied cell or outside cell, capped
    at floor(radius^2) + 1 (what the planner's lazy clearance must give)."""
    h, w = known.shape
    k = int(math.ceil(radius)) + 1
    padded = np.ones((h + 2 * k, w + 2 * k), dtype=bool)
    padded[k:-k, k:-k] = known == 1
    occ = np.argwhere(padded) - k
    rr, cc = np.mgrid[0:h, 0:w]
    d2 = ((rr[..., None] - occ[:, 0]) ** 2 + (cc[..., None] - occ[:, 1]) ** 2).min(axis=-1)
    cap = int(math.floor(radius * radius)) + 1
    return np.where(d2 < radius * radius, d2, cap)


def penalties(known: np.ndarray, cost: PathCost) -> np.ndarray:
    if not cost.inflated:
        return np.zeros(known.shape)
    d = np.sqrt(clearance_d2(known, cost.radius))
    return np.where(d < cost.radius, cost.weight * (1 - d / cost.radius), 0.0)


def oracle_costs(known: np.ndarray, start: tuple[int, int], cost: PathCost) -> np.ndarray:
    """scipy Dijkstra over the 8-connected known-free cells (no corner cutting), a step of length
    l between u and v costing l (1 + (p(u) + p(v)) / 2)."""
    h, w = known.shape
    free = known == 0
    pen = penalties(known, cost)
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
                length = math.sqrt(2) if dr and dc else 1.0
                rows.append(r * w + c)
                cols.append(rr * w + cc)
                vals.append(length * (1 + 0.5 * (pen[r, c] + pen[rr, cc])))
    g = coo_matrix((vals, (rows, cols)), shape=(h * w, h * w)).tocsr()
    return dijkstra(g, directed=False, indices=start[0] * w + start[1]).reshape(h, w)


def belief_of(known: np.ndarray) -> BeliefMap:
    b = BeliefMap(known.shape)
    b.known[:] = known
    b.mark_changed(np.arange(known.size))
    return b


def wall_distance(known: np.ndarray, points: np.ndarray) -> float:
    """Least distance (cells) from the points to an occupied cell's square."""
    occ = np.argwhere(known == 1)  # (row, col)
    x, y = points[:, 0][:, None], points[:, 1][:, None]
    dx = np.maximum(np.maximum(occ[:, 1] - x, x - (occ[:, 1] + 1)), 0.0)
    dy = np.maximum(np.maximum(occ[:, 0] - y, y - (occ[:, 0] + 1)), 0.0)
    return float(np.hypot(dx, dy).min())


def along(start: tuple[float, float], wps: np.ndarray, step: float = 0.05) -> np.ndarray:
    pts = [np.asarray(start, dtype=float)]
    for p in wps:
        a = pts[-1]
        n = max(1, int(math.ceil(np.hypot(*(p - a)) / step)))
        pts += [a + (p - a) * k / n for k in range(1, n + 1)]
    return np.array(pts)


def polyline_free(known: np.ndarray, start: tuple[float, float], wps: np.ndarray) -> bool:
    pts = [start, *map(tuple, wps)]
    return all(segment_free(known, *a, *b, EPS_PLAN) for a, b in zip(pts, pts[1:]))


def wall_tip_map() -> np.ndarray:
    """A known 40 x 60 room with a wall rising from the floor to row 19 at columns 28-31."""
    known = np.zeros((40, 60), dtype=np.int8)
    known[0, :] = known[-1, :] = known[:, 0] = known[:, -1] = 1
    known[:20, 28:32] = 1
    return known


# ---------------------------------------------------------------- clearance
def test_path_keeps_the_margin_where_the_space_allows():
    known = wall_tip_map()
    start, target = (10.5, 5.5), 5 * 60 + 50
    p = Planner(known.shape)
    margins = {}
    for name, cost in (("plain", None), ("clear", PathCost(8.0, 3.0))):
        assert p.nearest_target(known, np.array([target]), start, cost) == 0
        wps = p.waypoints_to(known, start, target, cost)
        assert polyline_free(known, start, wps)
        pts = along(start, wps)
        margins[name] = wall_distance(known, pts[(pts[:, 1] > 12)])  # around the wall's tip
    assert margins["plain"] < 0.75  # the shortest path grazes the tip
    assert margins["clear"] >= 4.5  # the inflated one keeps more than half of its 8-cell radius


def test_narrow_gap_still_passes():
    known = np.zeros((30, 40), dtype=np.int8)
    known[0, :] = known[-1, :] = known[:, 0] = known[:, -1] = 1
    known[:, 20] = 1
    known[14:16, 20] = 0  # a 2-cell door, far narrower than the radius
    start, target = (5.5, 5.5), 25 * 40 + 35
    p = Planner(known.shape)
    cost = PathCost(10.0, 5.0)
    assert p.nearest_target(known, np.array([target]), start, cost) == 0
    wps = p.waypoints_to(known, start, target, cost)
    assert polyline_free(known, start, wps)
    assert np.allclose(wps[-1], (35.5, 25.5))
    ref = oracle_costs(known, (5, 5), cost)
    assert math.isclose(p.distance_to(target), ref[25, 35], rel_tol=1e-9)


def random_belief(rng, h, w):
    return rng.choice(np.array([-1, 0, 1], np.int8), size=(h, w), p=[0.2, 0.65, 0.15])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 100_000), st.floats(1.5, 6.0), st.floats(0.5, 5.0))
def test_costed_search_is_exact_and_paths_use_known_free_cells(seed, radius, weight):
    rng = np.random.default_rng(seed)
    known = random_belief(rng, 14, 17)
    b = belief_of(known)
    free = np.argwhere(known == 0)
    r0, c0 = free[rng.integers(len(free))]
    x, y = c0 + rng.random(), r0 + rng.random()
    cost = PathCost(radius, weight)
    p = Planner(known.shape)
    ref = oracle_costs(known, (r0, c0), cost)
    fr = frontier_mask(known) & np.isfinite(ref)
    target, wps = p.plan(b.known, b.frontier_bits, (x, y), cost)
    if not fr.any():
        assert target == -1 and wps is None
        return
    w = known.shape[1]
    assert fr[target // w, target % w]
    assert math.isclose(ref[target // w, target % w], ref[fr].min(), rel_tol=1e-9)
    assert polyline_free(known, (x, y), wps)
    # the lazily computed clearances agree with the whole-map oracle, cached ones included
    clr = p._record(b.known).clearance_cache(radius)
    oracle = clearance_d2(known, radius).ravel()
    cached = clr > 0
    assert np.array_equal(clr[cached] - 1, oracle[cached])


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 100_000))
def test_a_frontier_field_guides_the_costed_search_without_changing_its_cost(seed):
    rng = np.random.default_rng(seed)
    known = random_belief(rng, 14, 17)
    b = belief_of(known)
    free = np.argwhere(known == 0)
    r0, c0 = free[rng.integers(len(free))]
    cost = PathCost(3.0, 4.0)
    p = Planner(known.shape)
    p._build_field(p._record(b.known), b.frontier_bits, None)  # the A* bound of later searches
    ref = oracle_costs(known, (r0, c0), cost)
    fr = frontier_mask(known) & np.isfinite(ref)
    target, wps = p.plan(b.known, b.frontier_bits, (c0 + 0.5, r0 + 0.5), cost)
    if not fr.any():
        assert target == -1
        return
    assert math.isclose(ref.ravel()[target], ref[fr].min(), rel_tol=1e-9)
    assert polyline_free(known, (c0 + 0.5, r0 + 0.5), wps)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 100_000))
def test_a_field_on_the_clearance_cost_answers_exactly_after_the_map_grows(seed):
    rng = np.random.default_rng(seed)
    truth = rng.choice(np.array([0, 1], np.int8), size=(14, 17), p=[0.8, 0.2])
    known = np.where(rng.random(truth.shape) < 0.6, truth, -1).astype(np.int8)
    b = belief_of(known)
    cost = PathCost(3.0, 4.0)
    p = Planner(known.shape)
    rec = p._record(b.known)
    p._build_costed_field(rec, b.frontier_bits, None, cost)
    more = (b.known == -1) & (rng.random(truth.shape) < 0.3)  # knowledge grows: walls and free cells appear
    b.known[more] = truth[more]
    b.mark_changed(np.flatnonzero(more))
    free = np.argwhere(b.known == 0)
    for r0, c0 in free[rng.permutation(len(free))[:5]]:
        ref = oracle_costs(b.known, (r0, c0), cost)
        fr = frontier_mask(b.known) & np.isfinite(ref)
        target, wps = p.plan(b.known, b.frontier_bits, (c0 + 0.5, r0 + 0.5), cost)
        if not fr.any():
            assert target == -1
            continue
        assert fr.ravel()[target]
        assert ref.ravel()[target] <= ref[fr].min() * (1 + 1e-6) + 1e-9
        assert polyline_free(b.known, (c0 + 0.5, r0 + 0.5), wps)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 100_000))
def test_shortcuts_come_no_closer_to_walls_than_the_path(seed):
    rng = np.random.default_rng(seed)
    known = rng.choice(np.array([-1, 0, 1], np.int8), size=(16, 20), p=[0.05, 0.85, 0.1])
    b = belief_of(known)
    free = np.argwhere(known == 0)
    r0, c0 = free[rng.integers(len(free))]
    cost = PathCost(4.0, 3.0)
    p = Planner(known.shape)
    target, wps = p.plan(b.known, b.frontier_bits, (c0 + 0.5, r0 + 0.5), cost)
    if target < 0:
        return
    pen = penalties(known, cost)
    cells = p.path_to(target)
    worst_path = pen.ravel()[cells].max()
    pts = along((c0 + 0.5, r0 + 0.5), wps, 0.01)
    crossed = pen[np.floor(pts[:, 1]).astype(int), np.floor(pts[:, 0]).astype(int)]
    assert crossed.max() <= worst_path + 1e-9


def test_clearance_cache_is_final_only_away_from_unknown_cells():
    known = np.zeros((20, 20), dtype=np.int8)
    known[:, 12:] = -1
    known[5, 3] = 1
    b = belief_of(known)
    p = Planner(known.shape)
    cost = PathCost(4.0, 2.0)
    p.plan(b.known, b.frontier_bits, (2.5, 2.5), cost)
    clr = p._record(b.known).clearance_cache(4.0).reshape(known.shape)
    assert clr[5, 4] == 1 + 1  # next to the wall: final at once
    assert clr[5, 10] == 0  # unknown cells 2 columns away, closer than any wall: not final
    # once the unknown becomes a wall next to it, the planner sees the new clearance
    b.known[:, 12] = 1
    b.known[:, 13:] = 0
    b.mark_changed(np.arange(known.size))
    p.plan(b.known, b.frontier_bits, (2.5, 2.5), cost)
    from troopers.path_cost import _clear_d2, disc_offsets

    odr, odc, od2, cap = disc_offsets(4.0)
    got = _clear_d2(b.known.reshape(-1), 20, 20, 5 * 20 + 10, clr.reshape(-1), odr, odc, od2, np.int64(cap))
    assert got == 4


# ---------------------------------------------------------------- view poses
def oracle_pose(known, target, start_rc, dist, view):
    """The cheapest cell cheaper than the target seeing all its unknown neighbours, else the target."""
    h, w = known.shape
    tr, tc = divmod(target, w)
    unknown = [(tr + dr, tc + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)
               if (dr or dc) and 0 <= tr + dr < h and 0 <= tc + dc < w and known[tr + dr, tc + dc] == -1]
    best, best_d = target, dist[tr, tc]
    for (r, c) in np.argwhere(np.isfinite(dist) & (known == 0)):
        if not dist[r, c] < best_d:
            continue
        ok = all(math.hypot(uc - c, ur - r) <= view
                 and segment_hit(known, c + 0.5, r + 0.5, uc + 0.5, ur + 0.5, True, EPS_PLAN)[0] == NO_HIT
                 for ur, uc in unknown)
        if ok:
            best, best_d = r * w + c, dist[r, c]
    return best, best_d


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000), st.floats(2.0, 8.0), st.booleans())
def test_view_pose_is_the_closest_cell_that_sees_the_target(seed, view, inflated):
    rng = np.random.default_rng(seed)
    known = random_belief(rng, 15, 18)
    b = belief_of(known)
    free = np.argwhere(known == 0)
    r0, c0 = free[rng.integers(len(free))]
    cost = PathCost(3.0, 2.0, view) if inflated else PathCost(0.0, 0.0, view)
    p = Planner(known.shape)
    target, wps = p.plan(b.known, b.frontier_bits, (c0 + 0.5, r0 + 0.5), cost)
    if target < 0:
        return
    w = known.shape[1]
    dist = oracle_costs(known, (r0, c0), cost)
    pose, pose_d = oracle_pose(known, target, (r0, c0), dist, view)
    end = int(wps[-1][1]) * w + int(wps[-1][0])
    if pose == r0 * w + c0:
        pose, pose_d = target, dist.ravel()[target]  # the start seeing it: go to the target itself
    assert math.isclose(dist.ravel()[end], pose_d, rel_tol=1e-9)  # as close as the oracle's pose
    if end != target:  # and it does see every unknown neighbour, within range and in sight
        ex, ey = wps[-1]
        tr, tc = divmod(target, w)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                ur, uc = tr + dr, tc + dc
                if (dr or dc) and 0 <= ur < known.shape[0] and 0 <= uc < w and known[ur, uc] == -1:
                    assert math.hypot(uc + 0.5 - ex, ur + 0.5 - ey) <= view
                    assert segment_hit(known, ex, ey, uc + 0.5, ur + 0.5, True, EPS_PLAN)[0] == NO_HIT
    assert polyline_free(known, (c0 + 0.5, r0 + 0.5), wps)


def test_view_pose_in_a_corridor_stops_short_of_the_frontier():
    known = np.zeros((9, 60), dtype=np.int8)
    known[0, :] = known[-1, :] = 1
    known[1:-1, 50:] = -1
    b = belief_of(known)
    p = Planner(known.shape)
    target, wps = p.plan(b.known, b.frontier_bits, (2.5, 4.5), PathCost(0.0, 0.0, 20.0))
    assert target % 60 == 49
    assert 30 <= wps[-1][0] <= 32  # 20 cells short, where all of the target's unknown neighbours are seen


# ---------------------------------------------------------------- strategies
def run(strategy, params=(), seed=0, **kw):
    sc = Scenario(map="paper-fig3", robots=3, strategy=strategy, seed=seed, params=tuple(params), t_max=120, **kw)
    return build_simulation(sc).run(seed=seed)


def test_leader_with_the_options_off_is_the_paper_rule():
    base = run("leader")
    for params in ((("clearance", 0.0), ("view_poses", False)), (("clearance_weight", 0.0), ("clearance", 0.5))):
        other = run("leader", params)
        assert np.array_equal(base.trajectories, other.trajectories)


@pytest.mark.parametrize("strategy", ["leader", "nearest", "utility", "random"])
def test_options_explore_without_wall_contacts(strategy):
    r = run(strategy, (("clearance", 0.4), ("view_poses", True)), seed=1)
    assert r.summary["wall_contacts"] == 0
    assert r.summary["explored_fraction"] > 0.5
    if strategy in ("leader", "nearest"):
        assert r.summary["termination"] == "complete"


@pytest.mark.parametrize("key, value, words", [
    ("clearance", -0.1, "from 0 to 2"), ("clearance", 3.0, "from 0 to 2"), ("clearance", True, "from 0 to 2"),
    ("clearance_weight", -1, "from 0 to 100"), ("clearance_weight", math.nan, "from 0 to 100"),
    ("view_poses", 1, "true or false"), ("view_margin", -0.5, "from 0"),
])
def test_bad_path_options_name_the_key_and_the_range(key, value, words):
    for strategy in ("leader", "nearest", "utility", "random"):
        with pytest.raises(ScenarioError, match=rf"^{key} = .*{words}"):
            make_policy(strategy, **{key: value})


def test_view_margin_must_leave_some_range():
    with pytest.raises(ScenarioError, match="view_margin = 2.5: must be below sensor_range"):
        run("nearest", (("view_poses", True), ("view_margin", 2.5)))
