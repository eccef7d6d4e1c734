"""Motion never enters or crosses an occupied cell, and respects the speed cap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from troopers.motion import follow_paths, integrate_forces, move_clipped

from .conftest import random_truth


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000), st.booleans())
def test_random_forces_never_enter_walls(seed, walls_known):
    """Strong random forces: no robot ever enters or crosses a wall. With the walls known, the
    guarded move keeps robots off them (no contact); unknown walls are hit, clipped and counted."""
    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 30, 30, 0.2)
    known = truth if walls_known else np.zeros_like(truth)
    free = np.argwhere(truth == 0)
    n = 6
    pick = free[rng.choice(len(free), n, replace=False)]
    xy = np.stack([pick[:, 1] + 0.5, pick[:, 0] + 0.5], axis=1)
    vel = np.zeros((n, 2))
    contacts = np.zeros(n, np.int64)
    travelled = np.zeros(n)
    for _ in range(60):
        force = rng.normal(0, 20, (n, 2))
        before = xy.copy()
        integrate_forces(truth, known, xy, vel, force, np.arange(n), 2.0, True, 1.0, 0.1, 0.05, contacts, travelled)
        assert (np.hypot(vel[:, 0], vel[:, 1]) <= 1.0 + 1e-9).all()
        cells = np.floor(xy).astype(int)
        assert (truth[cells[:, 1], cells[:, 0]] == 0).all()
        for (ax, ay), (bx, by) in zip(before, xy):  # the straight move itself crossed no wall
            assert move_clipped(truth, ax, ay, bx, by)[2] == -1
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
    integrate_forces(truth, np.zeros_like(truth), xy, vel, np.zeros((1, 2)), np.array([0]), 0.0, True, 10.0, 1.0, 0.05, contacts, np.zeros(1))
    assert xy[0, 0] < 6.0 and contacts[0] == 1
    assert vel[0, 0] == 0.0 and vel[0, 1] == 0.5


def test_guarded_move_stops_short_of_unknown_cells_unless_turned_off():
    truth = np.zeros((5, 40), np.int8)
    known = np.zeros_like(truth)
    known[:, 6:] = -1  # unknown beyond x = 6 (cells)
    for guarded, reach in [(True, 6.0 - 0.02 / 0.05), (False, 5.5 + 1.0 * 1.0 / 0.05)]:
        xy, vel = np.array([[5.5, 2.5]]), np.array([[1.0, 0.0]])
        contacts = np.zeros(1, np.int64)
        integrate_forces(truth, known, xy, vel, np.zeros((1, 2)), np.array([0]), 0.0, guarded, 1.0, 1.0, 0.05,
                         contacts, np.zeros(1))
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
        follow_paths(truth, xy, vel, wp, nxt, end, np.array([0]), 1.0, 0.1, 0.05, contacts, travelled)
        steps += 1
        assert truth[int(xy[0, 1]), int(xy[0, 0])] == 0
    assert contacts[0] == 0
    assert math.isclose(travelled[0], total * 0.05, rel_tol=1e-9)
    assert steps == math.ceil(total / 2.0)  # 1 m/s for 0.1 s = 2 cells of 0.05 m per step
    assert tuple(xy[0]) == (8.5, 2.5)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 1_000_000))
def test_following_a_planned_path_never_touches_a_wall(seed):
    """Path validation is at least as strict as motion, even for segments through exact corners."""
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
    nxt, end = np.array([0]), np.array([len(wps)])
    for _ in range(10_000):
        if nxt[0] >= end[0]:
            break
        follow_paths(truth, xy, np.zeros((1, 2)), wps, nxt, end, np.array([0]), 1.0, 0.1, 0.05, contacts, np.zeros(1))
    assert contacts[0] == 0 and nxt[0] == end[0]
