"""Motion never enters or crosses an occupied cell, and respects the speed cap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers.motion import follow_paths, integrate_forces, move_clipped, turn_headings

from .conftest import random_truth


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000), st.booleans(), st.booleans())
def test_random_forces_never_enter_walls(seed, walls_known, unicycle):
    """Strong random forces: no robot ever enters or crosses a wall. With the walls known, the
    guarded move keeps robots off them (no contact); unknown walls are hit, clipped and counted.
    The same for unicycles, which also keep their speed in [0, v_max] along their heading."""
    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 30, 30, 0.2)
    known = truth if walls_known else np.zeros_like(truth)
    free = np.argwhere(truth == 0)
    n = 6
    pick = free[rng.choice(len(free), n, replace=False)]
    xy = np.stack([pick[:, 1] + 0.5, pick[:, 0] + 0.5], axis=1)
    vel = np.zeros((n, 2))
    heading = rng.uniform(-math.pi, math.pi, n)
    contacts = np.zeros(n, np.int64)
    travelled = np.zeros(n)
    for _ in range(60):
        force = rng.normal(0, 20, (n, 2))
        before = xy.copy()
        integrate_forces(truth[None], known[None], 0, 0, xy, vel, force, np.arange(n), 2.0, True, 1.0, 0.1, 0.05, contacts, travelled,
                         heading, unicycle, 0.3)
        assert (np.hypot(vel[:, 0], vel[:, 1]) <= 1.0 + 1e-9).all()
        if unicycle:  # along the heading, forwards (a contact may zero one component)
            assert (vel[:, 0] * np.cos(heading) + vel[:, 1] * np.sin(heading) >= -1e-12).all()
        cells = np.floor(xy).astype(int)
        assert (truth[cells[:, 1], cells[:, 0]] == 0).all()
        for (ax, ay), (bx, by) in zip(before, xy):  # the straight move itself crossed no wall
            assert move_clipped(truth[None], 0, 0, ax, ay, 0.5, bx, by, 0.5)[3] == 0
    if walls_known:
        assert contacts.sum() == 0 and travelled.sum() > 0
    else:
        assert contacts.sum() > 0


def test_clipped_move_stops_before_the_wall_and_zeroes_normal_velocity():
    truth = np.zeros((5, 10), np.int8)
    truth[:, 6] = 1
    xy = np.array([[5.5, 2.5]])
    vel = np.array([[1.0, 0.5]])
    contacts = np.zeros(1, np.int64)
    integrate_forces(truth[None], np.zeros_like(truth)[None], 0, 0, xy, vel, np.zeros((1, 2)), np.array([0]), 0.0, True, 10.0, 1.0, 0.05, contacts,
                     np.zeros(1), np.zeros(1), False, 0.0)
    assert xy[0, 0] < 6.0 and contacts[0] == 1
    assert vel[0, 0] == 0.0 and vel[0, 1] == 0.5


def test_guarded_move_stops_short_of_unknown_cells_unless_turned_off():
    truth = np.zeros((5, 40), np.int8)
    known = np.zeros_like(truth)
    known[:, 6:] = -1  # unknown beyond x = 6 (cells)
    for guarded, reach in [(True, 6.0 - 0.02 / 0.05), (False, 5.5 + 1.0 * 1.0 / 0.05)]:
        xy, vel = np.array([[5.5, 2.5]]), np.array([[1.0, 0.0]])
        contacts = np.zeros(1, np.int64)
        integrate_forces(truth[None], known[None], 0, 0, xy, vel, np.zeros((1, 2)), np.array([0]), 0.0, guarded, 1.0, 1.0, 0.05,
                         contacts, np.zeros(1), np.zeros(1), False, 0.0)
        assert xy[0, 0] == pytest.approx(reach) and contacts[0] == 0
        assert vel[0, 0] == (0.0 if guarded else 1.0)


def test_path_follower_moves_along_polyline_at_v_max():
    truth = np.zeros((20, 20), np.int8)
    truth[0:10, 5] = 1
    wp = np.array([[4.5, 10.5], [6.5, 10.5], [8.5, 2.5]])
    xy = np.array([[2.5, 2.5]])
    vel = np.zeros((1, 2))
    nxt, end = np.array([0]), np.array([3])
    travelled = np.zeros(1)
    contacts = np.zeros(1, np.int64)
    total = math.dist((2.5, 2.5), (4.5, 10.5)) + 2.0 + math.dist((6.5, 10.5), (8.5, 2.5))
    steps = 0
    while nxt[0] < end[0]:
        follow_paths(truth[None], 0, 0, xy, vel, wp, nxt, end, np.array([0]), 1.0, 0.1, 0.05, contacts, travelled, np.zeros(1), False, 0.0)
        steps += 1
        assert truth[int(xy[0, 1]), int(xy[0, 0])] == 0
    assert contacts[0] == 0
    assert math.isclose(travelled[0], total * 0.05, rel_tol=1e-9)
    assert steps == math.ceil(total / 2.0)  # 1 m/s for 0.1 s = 2 cells of 0.05 m per step
    assert tuple(xy[0]) == (8.5, 2.5)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 1_000_000), st.booleans())
def test_following_a_planned_path_never_touches_a_wall(seed, unicycle):
    """Path validation is at least as strict as motion, even for segments through exact corners
    (and a unicycle, turning in place at the way points, stays on the same polyline)."""
    from troopers.belief import BeliefMap
    from troopers.planning import Planner

    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 40, 40, 0.25)
    b = BeliefMap(truth.shape)
    b.known[:] = truth
    b.known[rng.random(truth.shape) < 0.05] = -1
    b.known[truth == 1] = 1
    b.mark_changed(np.arange(truth.size))
    free = np.argwhere(b.known == 0)
    r, c = free[rng.integers(len(free))]
    xy = np.array([[c + rng.random(), r + rng.random()]])
    target, wps = Planner(truth.shape).plan(b.known, b.frontier_bits, (xy[0, 0], xy[0, 1]))
    if target < 0:
        return
    contacts = np.zeros(1, np.int64)
    heading = np.array([rng.uniform(-math.pi, math.pi)])
    nxt, end = np.array([0]), np.array([len(wps)])
    for _ in range(10_000):
        if nxt[0] >= end[0]:
            break
        follow_paths(truth[None], 0, 0, xy, np.zeros((1, 2)), wps, nxt, end, np.array([0]), 1.0, 0.1, 0.05, contacts, np.zeros(1),
                     heading, unicycle, math.pi)
    assert contacts[0] == 0 and nxt[0] == end[0]


def test_a_unicycle_turns_in_place_then_drives_along_its_path():
    truth = np.zeros((20, 20), np.int8)
    wp = np.array([[10.5, 2.5], [10.5, 12.5]])  # east 8 cells, then north 10
    xy, vel = np.array([[2.5, 2.5]]), np.zeros((1, 2))
    heading = np.array([math.pi])  # facing west: half a turn first
    nxt, end = np.array([0]), np.array([2])
    travelled, contacts = np.zeros(1), np.zeros(1, np.int64)
    rate = math.radians(90.0)
    steps = 0
    while nxt[0] < end[0]:
        follow_paths(truth[None], 0, 0, xy, vel, wp, nxt, end, np.array([0]), 1.0, 0.1, 0.05, contacts, travelled, heading, True, rate)
        steps += 1
        assert abs(xy[0, 1] - 2.5) < 1e-9 or abs(xy[0, 0] - 10.5) < 1e-9  # on the polyline
        if steps <= 20:  # 180 degrees at 90 degrees/s: 2 s of turning without moving
            assert xy[0].tolist() == pytest.approx([2.5, 2.5], abs=1e-9)
    # 2 s + 0.4 m + 1 s (the corner) + 0.5 m at 1 m/s = 3.9 s
    assert steps == 39 and math.isclose(travelled[0], 0.9, rel_tol=1e-9)
    assert math.isclose(heading[0], math.pi / 2)


def test_a_unicycle_turns_towards_its_force_at_the_turn_rate_and_does_not_reverse():
    truth = np.zeros((40, 40), np.int8)
    xy, vel, heading = np.array([[20.5, 20.5]]), np.zeros((1, 2)), np.array([0.0])
    force = np.array([[-5.0, 0.0]])  # straight behind it
    for k in range(10):
        integrate_forces(truth[None], truth[None], 0, 0, xy, vel, force, np.array([0]), 2.0, True, 1.0, 0.1, 0.05, np.zeros(1, np.int64),
                         np.zeros(1), heading, True, math.radians(9.0))
        assert math.isclose(abs(heading[0]), math.radians(9.0 * (k + 1)))
        assert vel[0] @ (math.cos(heading[0]), math.sin(heading[0])) >= 0.0
    assert xy[0, 0] == 20.5  # facing away from the force: it does not move backwards


def test_turn_headings_aims_at_the_motion_or_looks_at_the_closest_unknown_touching_cell():
    known = np.zeros((5, 5), np.int8)
    known[3, 2] = -1  # the cell above the robot's
    xy = np.full((4, 2), 2.5)
    xy[3] = 1.5
    vel = np.array([[0.0, -1.0], [0.0, -1.0], [0.0, 0.0], [0.0, 0.0]])
    follow = np.array([True, False, False, False])
    force = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    nxt, end = np.zeros(4, np.int64), np.array([1, 0, 0, 0])  # robot 0 has a way point left
    heading = np.zeros(4)
    turn_headings(known, xy, vel, heading, follow, force, nxt, end, np.arange(4), False, math.pi)
    # along its path; towards its force; slow: looks at the unknown cell; slow, none to see: its force
    assert heading.tolist() == pytest.approx([-math.pi / 2, 0.0, math.pi / 2, math.pi / 2])
    heading[:] = 0.0
    turn_headings(known, xy, vel, heading, follow, force, nxt, end, np.arange(4), False, 0.1)
    assert heading.tolist() == pytest.approx([-0.1, 0.0, 0.1, 0.1])
    heading[:] = 0.0  # unicycles: motion turned them; only one standing still looks around
    turn_headings(known, xy, vel, heading, follow, np.zeros((0, 2)), nxt, end, np.arange(4), True, math.pi)
    assert heading.tolist() == pytest.approx([0.0, math.pi / 2, math.pi / 2, 0.0])
