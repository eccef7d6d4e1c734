"""3-D planning, field and motion kernels on small hand-made scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from troopers.space.planning import (EPS_MOVE, NO_HIT, Planner3D, is_frontier3, neighbour_graph, segment_free3,
                                     segment_hit3, shorten3)


def _flat(shape, x, y, z):
    nz, ny, nx = shape
    return (z * ny + y) * nx + x


def _check_against_oracle(known, band, start, res=1.0):
    p = Planner3D(known.shape, res)
    got = p.distances(known, band, np.array(start, dtype=float))
    g = neighbour_graph(known, band, res)
    s = _flat(known.shape, *(int(math.floor(v)) for v in start))
    want = dijkstra(g, indices=s).reshape(known.shape)
    reach = np.isfinite(want)
    assert np.array_equal(np.isfinite(got), reach)
    np.testing.assert_allclose(got[reach], want[reach], rtol=1e-12, atol=1e-12)
    return got


def _samples_free(known, band, start, wps, n=64):
    """Every point sampled along the polyline lies in a known-free band voxel."""
    pts = np.vstack([np.asarray(start)[None], wps])
    for a, b in zip(pts[:-1], pts[1:]):
        for t in np.linspace(0.0, 1.0, n):
            x, y, z = (a + t * (b - a)).astype(float)
            i, j, k = int(math.floor(x)), int(math.floor(y)), int(math.floor(z))
            assert band[0] <= k <= band[1] and known[k, j, i] == 0, (a, b, t)


# ----------------------------------------------------------------------------- segment test
def test_segment_stops_before_the_first_occupied_voxel():
    g = np.zeros((3, 3, 6), dtype=np.int8)
    g[1, 1, 4] = 1
    t, axes, cx, cy, cz = segment_hit3(g, 0, 2, 0.5, 1.5, 1.5, 5.5, 1.5, 1.5, EPS_MOVE)
    assert math.isclose(t, 3.5 / 5.0) and axes == 1 and (cx, cy, cz) == (3, 1, 1)
    assert segment_hit3(g, 0, 2, 0.5, 0.5, 0.5, 5.5, 0.5, 0.5, EPS_MOVE)[0] == NO_HIT


def test_segment_through_an_edge_needs_both_side_voxels_free():
    g = np.zeros((2, 2, 2), dtype=np.int8)
    g[0, 0, 1] = 1  # (x=1, y=0, z=0) blocks; the segment crosses the edge x = 1, y = 1 exactly
    assert not segment_free3(g, 0, 1, 0.5, 0.5, 0.5, 1.5, 1.5, 0.5, EPS_MOVE)
    g[0, 0, 1] = 0
    assert segment_free3(g, 0, 1, 0.5, 0.5, 0.5, 1.5, 1.5, 0.5, EPS_MOVE)


def test_segment_through_a_corner_needs_all_six_side_voxels_free():
    for x, y, z in [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1), (0, 1, 1)]:
        g = np.zeros((2, 2, 2), dtype=np.int8)
        g[z, y, x] = 1
        assert not segment_free3(g, 0, 1, 0.5, 0.5, 0.5, 1.5, 1.5, 1.5, EPS_MOVE), (x, y, z)


def test_segment_leaving_the_band_is_blocked():
    g = np.zeros((4, 1, 1), dtype=np.int8)
    t, axes, *_ = segment_hit3(g, 1, 2, 0.5, 0.5, 1.5, 0.5, 0.5, 3.5, EPS_MOVE)
    assert math.isclose(t, 0.75) and axes == 4


# ------------------------------------------------------------------------------ the search
def test_corridor_distance_and_straight_path():
    known = np.full((3, 3, 12), 1, dtype=np.int8)
    known[1, 1, :] = 0
    known[1, 1, 11] = -1
    p = Planner3D(known.shape, 0.5)
    r = p.closest_frontier(known, (0, 2), np.array([0.5, 1.5, 1.5]))
    assert r.target == _flat(known.shape, 10, 1, 1)
    assert math.isclose(r.cost, 10 * 0.5)
    np.testing.assert_allclose(r.waypoints, [[10.5, 1.5, 1.5]])
    _check_against_oracle(known, (0, 2), (0.5, 1.5, 1.5))


def test_wall_with_a_hole():
    known = np.zeros((5, 7, 9), dtype=np.int8)
    known[:, :, 4] = 1
    known[2, 3, 4] = 0  # the hole
    known[:, :, 8] = -1
    start = (1.5, 0.5, 0.5)
    dist = _check_against_oracle(known, (0, 4), start)
    p = Planner3D(known.shape)
    r = p.closest_frontier(known, (0, 4), np.array(start))
    assert r.target % 9 == 7  # on the far side, beside the unknown column
    assert _flat(known.shape, 4, 3, 2) in r.cells.tolist()  # through the hole
    assert math.isclose(r.cost, dist.reshape(-1)[r.target])
    _samples_free(known, (0, 4), start, r.waypoints)
    # the shortened path is no longer than the voxel path
    pts = np.vstack([np.array(start)[None], r.waypoints])
    assert np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() <= r.cost + 1.0


def test_tower_flown_around_or_over():
    known = np.zeros((6, 9, 9), dtype=np.int8)
    known[:4, 3:6, 3:6] = 1  # a tower 4 layers high
    known[:, :, 0] = -1
    start = (7.5, 4.5, 1.5)
    for band in [(0, 5), (0, 3), (1, 5)]:
        _check_against_oracle(known, band, start)
        r = Planner3D(known.shape).closest_frontier(known, band, np.array(start))
        assert r is not None and r.target % 9 == 1
        _samples_free(known, band, start, r.waypoints)


def test_distances_match_the_oracle_on_random_scenes():
    rng = np.random.default_rng(3)
    for trial in range(6):
        known = np.where(rng.random((5, 8, 8)) < 0.3, 1, 0).astype(np.int8)
        known[rng.random(known.shape) < 0.1] = -1
        band = (1, 4) if trial % 2 else (0, 4)
        free = np.argwhere(known[band[0]:band[1] + 1] == 0)
        z, y, x = free[rng.integers(len(free))]
        start = (x + 0.3, y + 0.6, z + band[0] + 0.5)
        _check_against_oracle(known, band, start, res=0.5)


def test_search_stops_at_the_closest_frontier_and_reuses_buffers():
    known = np.zeros((4, 20, 20), dtype=np.int8)
    known[:, 19, :] = -1
    known[:, :, 19] = -1
    p = Planner3D(known.shape, 1.0)
    dist = p.dist
    r = p.closest_frontier(known, (0, 3), np.array([17.5, 2.5, 1.5]))
    assert r.target % 20 == 18  # the x = 19 side is the nearer
    assert p.settled_last < known.size  # it stopped early
    r2 = p.closest_frontier(known, (0, 3), np.array([2.5, 17.5, 1.5]))
    assert (r2.target // 20) % 20 == 18
    assert p.dist is dist  # the same buffers


def test_no_reachable_frontier_and_skip():
    known = np.zeros((3, 3, 3), dtype=np.int8)
    p = Planner3D(known.shape)
    assert p.closest_frontier(known, (0, 2), np.array([1.5, 1.5, 1.5])) is None
    assert not p.any_reachable_frontier(known, (0, 2), np.array([[1.5, 1.5, 1.5]]))
    known[2, 2, 2] = -1
    assert p.any_reachable_frontier(known, (0, 2), np.array([[0.5, 0.5, 0.5]]))
    r = p.closest_frontier(known, (0, 2), np.array([0.5, 0.5, 0.5]))
    r2 = p.closest_frontier(known, (0, 2), np.array([0.5, 0.5, 0.5]), skip=np.array([r.target]))
    assert r2.target != r.target and is_frontier3(known, 0, 2, r2.target % 3, (r2.target // 3) % 3, r2.target // 9)


def test_shortened_paths_never_cross_voxels_not_known_free():
    rng = np.random.default_rng(7)
    for _ in range(10):
        known = np.where(rng.random((6, 12, 12)) < 0.25, 1, 0).astype(np.int8)
        known[:, :, 11] = -1
        band = (0, 5)
        free = np.argwhere(known == 0)
        z, y, x = free[rng.integers(len(free))]
        start = np.array([x + rng.random(), y + rng.random(), z + rng.random()])
        r = Planner3D(known.shape).closest_frontier(known, band, start)
        if r is None:
            continue
        _samples_free(known, band, start, r.waypoints, n=200)
        pts = np.vstack([start[None], r.waypoints])
        for a, b in zip(pts[:-1], pts[1:]):
            assert segment_free3(known, 0, 5, *a, *b, EPS_MOVE)


def test_shorten_target_in_own_voxel():
    known = np.zeros((2, 2, 2), dtype=np.int8)
    wp = shorten3(known, 0, 1, np.array([0.2, 0.2, 0.2]), np.array([0], dtype=np.int64))
    np.testing.assert_allclose(wp, [[0.5, 0.5, 0.5]])


@pytest.mark.parametrize("start", [(0.5, 0.5, 0.5), (3.9, 2.1, 1.2)])
def test_segment_hit_parameter_lies_on_the_blocking_boundary(start):
    g = np.zeros((3, 4, 8), dtype=np.int8)
    g[:, :, 6] = 1
    end = (7.5, 3.5, 2.5)
    t, axes, cx, cy, cz = segment_hit3(g, 0, 2, *start, *end, EPS_MOVE)
    assert t < 1 and axes & 1 and cx == 5
    x = start[0] + t * (end[0] - start[0])
    assert math.isclose(x, 6.0)
