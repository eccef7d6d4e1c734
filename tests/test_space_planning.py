"""3-D planning, field and motion kernels on small hand-made scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from troopers.segment import EPS_MOVE, NO_HIT, segment_free3, segment_hit3
from troopers.space.planning import Planner3D, is_frontier3, neighbour_graph, shorten3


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


def _belief(known, band):
    from troopers.belief import BeliefMap

    b = BeliefMap(known.shape, band)
    b.known[...] = known
    b.mark_changed(np.arange(known.size))
    return b


def test_no_reachable_frontier_and_skip():
    known = np.zeros((3, 3, 3), dtype=np.int8)
    p = Planner3D(known.shape)
    assert p.closest_frontier(known, (0, 2), np.array([1.5, 1.5, 1.5])) is None
    assert not p.any_reachable_frontier(_belief(known, (0, 2)), np.array([[1.5, 1.5, 1.5]]))
    known[2, 2, 2] = -1
    assert p.any_reachable_frontier(_belief(known, (0, 2)), np.array([[0.5, 0.5, 0.5]]))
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


# ------------------------------------------------------------------------------- the field
from troopers.belief import frontier_mask  # noqa: E402
from troopers.fields import closest_obstacle_point  # noqa: E402
from troopers.motion import follow_paths, integrate_forces, move_clipped  # noqa: E402
from troopers.params import FieldParams  # noqa: E402
from troopers.space.motion import turn_heading  # noqa: E402

from .conftest import field_force  # noqa: E402


def _forces(known, band, pos, troopers, res, p: FieldParams, frontier=None):
    return field_force(known, pos, troopers, res, p, frontier, band)


def test_force_points_away_from_a_close_robot_and_a_wall_and_towards_a_frontier():
    p = FieldParams()
    known = np.zeros((20, 20, 20), dtype=np.int8)
    f = _forces(known, (0, 19), [[10.0, 10.0, 10.0], [10.5, 10.0, 10.3]], [0], 0.1, p, np.empty(0, np.int64))
    assert f[0, 0] < 0 and f[0, 2] < 0 and abs(f[0, 1]) < 1e-12
    known[:, :, 12] = 1  # a wall 0.2 m away in +x
    f = _forces(known, (0, 19), [[10.0, 10.0, 10.0]], [0], 0.1, p, np.empty(0, np.int64))
    assert f[0, 0] < 0 and abs(f[0, 1]) < 1e-12 and abs(f[0, 2]) < 1e-12
    known[:] = 0
    lone = np.array([(3 * 20 + 10) * 20 + 10], dtype=np.int64)  # voxel (10, 10, 3), below
    f = _forces(known, (0, 19), [[10.5, 10.5, 10.5]], [0], 0.1, p, lone)
    assert f[0, 2] < 0 and abs(f[0, 0]) < 1e-12 and abs(f[0, 1]) < 1e-12


def test_floor_and_ceiling_repel():
    p = FieldParams()
    known = np.zeros((10, 10, 10), dtype=np.int8)
    f = _forces(known, (2, 7), [[5.0, 5.0, 2.1]], [0], 0.1, p, np.empty(0, np.int64))
    assert f[0, 2] > 0
    f = _forces(known, (2, 7), [[5.0, 5.0, 7.9]], [0], 0.1, p, np.empty(0, np.int64))
    assert f[0, 2] < 0


def test_no_nan_at_zero_distance():
    p = FieldParams()
    known = np.zeros((6, 6, 6), dtype=np.int8)
    known[3, 3, 4] = 1
    fr = np.array([(3 * 6 + 3) * 6 + 3], dtype=np.int64)
    f = _forces(known, (0, 5), [[3.5, 3.5, 3.5], [3.5, 3.5, 3.5], [4.0, 3.5, 3.5]], [0, 1, 2], 0.1, p, fr)
    assert np.isfinite(f).all()
    assert np.abs(f).max() <= 3 * p.f_max + p.f_att_max  # two robots and a wall, each capped


def test_a_mav_behind_a_wall_repels_only_without_sensed_robots_only():
    """With ``sight`` (what ``sensed_robots_only`` passes: TeamView.sensed_robots), a MAV the
    trooper's sensor does not see exerts no force; without it, it repels through the wall."""
    p = FieldParams(rho0_rob=0.5, k_rep_rob=1.0)
    known = np.zeros((20, 20, 20), dtype=np.int8)
    pos = [[10.0, 10.0, 10.0], [13.0, 10.0, 10.0]]  # 0.3 m apart in +x
    through = field_force(known, pos, [0], 0.1, p, np.empty(0, np.int64), (0, 19))
    unseen = field_force(known, pos, [0], 0.1, p, np.empty(0, np.int64), (0, 19), sight=np.zeros((2, 2), bool))
    assert through[0, 0] < 0 and unseen[0, 0] == 0.0


def test_sensed_robots_only_runs_in_a_city():
    from troopers.scenario import Scenario, build_simulation

    sim = build_simulation(Scenario(map="gen:city:2:nx=40:ny=40:nz=12", robots=4, strategy="field", t_max=3.0,
                                    params=(("sensed_robots_only", True),)))
    assert sim.run(seed=0).summary["steps"] > 0


def test_one_layer_of_the_plane_gives_the_planar_force():
    rng = np.random.default_rng(5)
    h, w, nz, res = 24, 30, 21, 0.05
    plane = np.where(rng.random((h, w)) < 0.15, 1, 0).astype(np.int8)
    plane[rng.random((h, w)) < 0.3] = -1
    known = np.repeat(plane[None], nz, axis=0)
    free = np.argwhere(plane == 0)
    pick = free[rng.choice(len(free), 4, replace=False)]
    xy = np.stack([pick[:, 1] + rng.random(4), pick[:, 0] + rng.random(4)], axis=1)
    p = FieldParams()
    out2 = field_force(plane, xy, np.arange(4), res, p)
    pos = np.column_stack([xy, np.full(4, nz / 2)])  # the middle layer: floor and ceiling 0.5 m away
    mid = nz // 2  # the planar frontier, in the middle layer
    fr2 = np.flatnonzero(frontier_mask(plane))
    out3 = _forces(known, (0, nz - 1), pos, np.arange(4), res, p, mid * h * w + fr2)
    np.testing.assert_allclose(out3[:, :2], out2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out3[:, 2], 0.0, atol=1e-9)


def test_closest_obstacle_point_is_on_the_voxel_cube():
    known = np.zeros((5, 5, 5), dtype=np.int8)
    known[2, 2, 3] = 1
    d2, x, y, z = closest_obstacle_point(known, 0, 4, 2.5, 2.5, 2.5, 2, 2, 1.0)
    assert math.isclose(d2, 0.25) and (x, y, z) == (3.0, 2.5, 2.5)


# ------------------------------------------------------------------------------ motion
def test_move_stops_before_the_first_occupied_voxel_and_counts_contacts():
    truth = np.zeros((4, 4, 8), dtype=np.int8)
    truth[:, :, 5] = 1
    pos = np.array([[3.5, 1.5, 1.5]])
    vel = np.array([[1.0, 0.0, 0.0]])
    force = np.array([[50.0, 0.0, 0.0]])
    contacts = np.zeros(1, np.int64)
    travelled = np.zeros(1)
    known = truth.copy()
    for _ in range(30):
        integrate_forces(truth, known, 0, 3, pos, vel, force, np.array([0]), 2.0, False, 1.0, 0.1, 0.1,
                         contacts, travelled, np.zeros(1), False, 0.0)
        assert truth[int(pos[0, 2]), int(pos[0, 1]), int(pos[0, 0])] == 0
    assert pos[0, 0] < 5.0 and contacts[0] > 0 and vel[0, 0] == 0.0


def test_guarded_move_stops_short_of_unknown():
    truth = np.zeros((4, 4, 8), dtype=np.int8)
    known = np.zeros_like(truth)
    known[:, :, 5] = -1
    pos = np.array([[3.5, 1.5, 1.5]])
    vel = np.zeros((1, 3))
    force = np.array([[50.0, 0.0, 0.0]])
    contacts = np.zeros(1, np.int64)
    for _ in range(30):
        integrate_forces(truth, known, 0, 3, pos, vel, force, np.array([0]), 2.0, True, 1.0, 0.1, 0.1,
                         contacts, np.zeros(1), np.zeros(1), False, 0.0)
    assert 4.5 < pos[0, 0] < 5.0 and contacts[0] == 0


def test_band_clips_the_motion():
    truth = np.zeros((10, 3, 3), dtype=np.int8)
    x, y, z, axes = move_clipped(truth, 2, 6, 1.5, 1.5, 6.5, 1.5, 1.5, 9.0)
    assert axes == 4 and 6.0 < z < 7.0
    x, y, z, axes = move_clipped(truth, 2, 6, 1.5, 1.5, 2.5, 1.5, 1.5, 0.5)
    assert axes == 4 and 2.0 <= z < 3.0


def test_path_follower_flies_at_v_max_and_drops_reached_way_points():
    truth = np.zeros((4, 4, 30), dtype=np.int8)
    pos = np.array([[0.5, 0.5, 0.5]])
    vel = np.zeros((1, 3))
    wp = np.array([[10.5, 0.5, 0.5], [10.5, 3.5, 3.5]])
    nxt, end = np.array([0]), np.array([2])
    travelled = np.zeros(1)
    for _ in range(5):
        follow_paths(truth, 0, 3, pos, vel, wp, nxt, end, np.array([0]), 1.0, 0.1, 0.1, np.zeros(1, np.int64),
                     travelled, np.zeros(1), False, 0.0)
    np.testing.assert_allclose(pos[0], [5.5, 0.5, 0.5])
    assert math.isclose(np.linalg.norm(vel[0]), 1.0) and math.isclose(travelled[0], 0.5)
    for _ in range(20):
        follow_paths(truth, 0, 3, pos, vel, wp, nxt, end, np.array([0]), 1.0, 0.1, 0.1, np.zeros(1, np.int64),
                     travelled, np.zeros(1), False, 0.0)
    assert nxt[0] == 2 and np.allclose(pos[0], wp[1]) and not vel.any()


def test_heading_turns_with_a_rate_limit():
    yaw, pitch = np.zeros(1), np.zeros(1)
    vel = np.array([[0.0, 1.0, 0.5]])
    nan = np.full(1, np.nan)
    rate = math.radians(90.0)
    turn_heading(yaw, pitch, vel, nan, nan, np.array([0]), rate, rate, 0.5, False, math.radians(45))
    assert math.isclose(yaw[0], math.radians(45)) and pitch[0] == 0.0
    turn_heading(yaw, pitch, vel, nan, nan, np.array([0]), rate, rate, 0.5, False, math.radians(45))
    assert math.isclose(yaw[0], math.radians(90))
    turn_heading(yaw, pitch, np.zeros((1, 3)), np.array([math.pi]), nan, np.array([0]), rate, rate, 0.5, False, 1.0)
    assert math.isclose(yaw[0], math.radians(135))
    turn_heading(yaw, pitch, vel, nan, nan, np.array([0]), rate, rate, 1.0, True, math.radians(45))
    assert math.isclose(pitch[0], math.atan2(0.5, 1.0))


def test_clipped_moves_never_enter_a_blocked_voxel():
    rng = np.random.default_rng(21)
    truth = (rng.random((7, 9, 9)) < 0.3).astype(np.int8)
    band = (1, 5)
    free = np.argwhere(truth[band[0]:band[1] + 1] == 0) + [band[0], 0, 0]
    for _ in range(400):
        z, y, x = free[rng.integers(len(free))]
        a = np.array([x, y, z]) + rng.random(3)
        b = a + rng.normal(scale=2.0, size=3)
        if rng.random() < 0.3:  # through voxel edges and corners exactly
            b = a + rng.integers(-3, 4, size=3).astype(float)
        cx, cy, cz, axes = move_clipped(truth, band[0], band[1], *a, *b)
        end = np.array([cx, cy, cz])
        for t in np.linspace(0.0, 1.0, 101):  # the stretch flown lies in free band voxels
            i, j, k = np.floor(a + t * (end - a)).astype(int)
            assert 0 <= i < 9 and 0 <= j < 9 and band[0] <= k <= band[1] and truth[k, j, i] == 0
        if axes == 0:
            np.testing.assert_array_equal(end, b)
