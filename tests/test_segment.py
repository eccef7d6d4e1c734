"""The exact segment test against dense sampling along the segment."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from troopers.segment import EPS_MOVE, EPS_PLAN, NO_HIT, segment_free, segment_hit, segment_hit3

from .conftest import random_truth


def sampled_cells(x0, y0, x1, y1, n=4001):
    t = np.linspace(0.0, 1.0, n)
    xs = x0 + t * (x1 - x0)
    ys = y0 + t * (y1 - y0)
    return np.floor(ys).astype(int), np.floor(xs).astype(int)


coord = st.floats(min_value=0.0, max_value=19.999, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 10_000), coord, coord, coord, coord)
# the flaky failure: the end point lies on the boundary x = 9 and the crossing parameter
# accumulated as 9 * (1 / 9) = 1.0000000000000002 stopped the traversal in (8, 2)
@example(seed=4, x0=0.0, y0=2.0, x1=9.0, y1=2.0)  # end cell free: NO_HIT was answered with (8, 2)
@example(seed=21, x0=0.0, y0=2.0, x1=9.0, y1=2.0)  # end cell (9, 2) blocked: the hit was missed
def test_no_blocked_cell_is_missed(seed, x0, y0, x1, y1):
    grid = random_truth(np.random.default_rng(seed), 20, 20, 0.15)
    grid[int(y0), int(x0)] = 0
    rows, cols = sampled_cells(x0, y0, x1, y1)
    sampled_blocked = bool(grid[rows, cols].any())
    t, axis, cx, cy = segment_hit(grid, x0, y0, x1, y1, False, EPS_MOVE)
    if sampled_blocked:
        assert t != NO_HIT
    if t == NO_HIT:
        assert not sampled_blocked
        assert (cx, cy) == (int(np.floor(x1)), int(np.floor(y1)))
    else:
        # the reported last free cell is free and the hit point lies on its boundary
        assert grid[cy, cx] == 0
        px, py = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        assert cx - 1e-9 <= px <= cx + 1 + 1e-9 and cy - 1e-9 <= py <= cy + 1 + 1e-9


def test_corner_between_diagonal_obstacles_blocks():
    grid = np.zeros((4, 4), np.int8)
    grid[1, 2] = grid[2, 1] = 1  # touch only at the corner (2, 2)
    assert not segment_free(grid, 1.5, 1.5, 2.5, 2.5, EPS_MOVE)
    assert not segment_free(grid, 2.5, 2.5, 1.5, 1.5, EPS_MOVE)
    grid[2, 1] = 0
    assert not segment_free(grid, 1.5, 1.5, 2.5, 2.5, EPS_MOVE)  # one side cell is enough to block
    grid[1, 2] = 0
    assert segment_free(grid, 1.5, 1.5, 2.5, 2.5, EPS_MOVE)


def test_segment_on_integer_boundaries_is_exact():
    # 2.4 m / 0.05 m is 47.999... in floating point; in cell coordinates boundaries are integers
    grid = np.zeros((3, 60), np.int8)
    grid[1, 48] = 1
    assert segment_free(grid, 40.5, 1.5, 47.999, 1.5, EPS_MOVE)
    assert not segment_free(grid, 40.5, 1.5, 48.0, 1.5, EPS_MOVE)
    t, axis, cx, cy = segment_hit(grid, 40.5, 1.5, 50.5, 1.5, False, EPS_MOVE)
    assert axis == 0 and (cx, cy) == (47, 1)
    assert abs((40.5 + t * 10.0) - 48.0) < 1e-12


def test_segment_on_a_cell_boundary_runs_in_the_higher_row_and_reaches_its_end_cell():
    """(0, 2) -> (9, 2) lies on the boundary y = 2: it runs in row 2 (floor) and ends in (9, 2)."""
    grid = np.zeros((4, 12), np.int8)
    grid[1, :] = 1  # the row below the boundary does not count
    assert segment_hit(grid, 0.0, 2.0, 9.0, 2.0, False, EPS_MOVE) == (NO_HIT, -1, 9, 2)
    grid[2, 9] = 1  # the end cell, touched only at the end point (9, 2), blocks
    t, axis, cx, cy = segment_hit(grid, 0.0, 2.0, 9.0, 2.0, False, EPS_MOVE)
    assert (t, axis, cx, cy) == (1.0, 0, 8, 2)
    assert not segment_free(grid, 0.0, 2.0, 9.0, 2.0, EPS_MOVE)
    assert segment_hit(grid, 0.0, 2.0, 9.0, 2.0, True, EPS_MOVE) == (NO_HIT, -1, 9, 2)


@pytest.mark.parametrize("n", range(1, 64))
def test_segment_ending_on_a_boundary_ends_in_the_cell_that_holds_its_end_point(n):
    """The crossing parameters are accumulated (k / n for the k-th boundary) and the last one can
    round past 1 (n = 9: 9 * (1 / 9) = 1.0000000000000002): the traversal still ends in the end cell, on both axes
    and in both directions."""
    size = n + 3
    grid = np.zeros((size, size), np.int8)
    for x0, y0, x1, y1, end in [
        (0.0, 1.5, float(n), 1.5, (n, 1)),
        (1.5, 0.0, 1.5, float(n), (1, n)),
        (0.0, 0.0, float(n), float(n), (n, n)),  # through lattice corners
        (float(n) + 0.5, 1.5, 0.0, 1.5, (0, 1)),
    ]:
        assert segment_hit(grid, x0, y0, x1, y1, False, EPS_MOVE) == (NO_HIT, -1, *end)
        blocked = grid.copy()
        blocked[end[1], end[0]] = 1
        assert not segment_free(blocked, x0, y0, x1, y1, EPS_MOVE)
        assert not segment_free(blocked, x0, y0, x1, y1, EPS_PLAN)


def test_segment_ending_on_a_corner_tests_only_the_cell_that_holds_its_end_point():
    """A segment that ends on a lattice corner ends in the cell that holds its end point and
    enters no cell past the corner."""
    # right and down to the corner (3, 1): the end point lies in (3, 1); (2, 0) and (3, 0) lie past it
    grid = np.zeros((4, 5), np.int8)
    grid[0, 2] = grid[0, 3] = 1
    assert segment_hit(grid, 1.5, 2.5, 3.0, 1.0, False, EPS_MOVE) == (NO_HIT, -1, 3, 1)
    assert segment_hit(grid, 1.5, 2.5, 3.0, 1.0, False, EPS_PLAN) == (NO_HIT, -1, 3, 1)
    grid[1, 3] = 1
    assert segment_hit(grid, 1.5, 2.5, 3.0, 1.0, False, EPS_MOVE) == (1.0, 0, 2, 1)
    assert segment_hit(grid, 1.5, 2.5, 3.0, 1.0, True, EPS_MOVE)[0] == NO_HIT  # the end cell is skipped
    # left and down to the corner (2, 2): the end point lies in (2, 2)
    grid = np.ones((5, 5), np.int8)
    grid[2, 2] = grid[2, 3] = grid[3, 3] = 0
    assert segment_hit(grid, 3.5, 3.5, 2.0, 2.0, False, EPS_MOVE) != (NO_HIT, -1, 2, 2)  # corner (3, 3): (2, 3) blocks
    grid[3, 2] = 0
    assert segment_hit(grid, 3.5, 3.5, 2.0, 2.0, False, EPS_MOVE) == (NO_HIT, -1, 2, 2)
    assert segment_hit(grid, 3.5, 2.5, 2.0, 2.0, False, EPS_MOVE) == (NO_HIT, -1, 2, 2)


def test_outside_the_grid_blocks():
    grid = np.zeros((5, 5), np.int8)
    assert not segment_free(grid, 2.5, 2.5, 6.0, 2.5, EPS_MOVE)
    assert not segment_free(grid, 2.5, 2.5, 2.5, -0.5, EPS_MOVE)


def test_skip_last_ignores_target_cell_only():
    grid = np.zeros((3, 6), np.int8)
    grid[1, 4] = 1
    assert segment_hit(grid, 0.5, 1.5, 4.5, 1.5, True, EPS_MOVE)[0] == NO_HIT
    assert segment_hit(grid, 0.5, 1.5, 5.5, 1.5, True, EPS_MOVE)[0] != NO_HIT


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 12), st.integers(2, 12), st.integers(-4, 4), st.integers(-4, 4),
       st.floats(0.0, 1.0))
def test_motion_along_a_validated_segment_is_never_blocked(seed, ax, ay, kx, ky, s):
    """Segments between cell centres with odd direction ratios cross exact lattice corners; a
    move from any (rounded) point of a segment that planning validated must pass too."""
    grid = random_truth(np.random.default_rng(seed), 16, 16, 0.3)
    x0, y0 = ax + 0.5, ay + 0.5
    x1, y1 = min(max(x0 + 2 * kx + 1, 0.5), 15.5), min(max(y0 + 2 * ky + 1, 0.5), 15.5)
    if not segment_free(grid, x0, y0, x1, y1, EPS_PLAN):
        return
    px, py = x0 + s * (x1 - x0), y0 + s * (y1 - y0)
    assert segment_hit(grid, px, py, x1, y1, False, EPS_MOVE)[0] == NO_HIT


@settings(max_examples=1500, deadline=None)
@given(st.integers(0, 10_000), coord, coord, st.integers(0, 19), st.integers(0, 19), st.booleans())
def test_specialised_line_of_sight_agrees_with_the_one_exact_test(seed, x0, y0, tc, tr, centre_start):
    """The sensor's fast traversal decides exactly as segment_hit, corners and tolerances included."""
    from troopers.segment import segment_sight

    grid = random_truth(np.random.default_rng(seed), 20, 20, 0.2)
    if centre_start:  # cell centres to cell centres: exact lattice-corner crossings are common
        x0, y0 = np.floor(x0) + 0.5, np.floor(y0) + 0.5
    x1, y1 = tc + 0.5, tr + 0.5
    assert segment_sight(grid, x0, y0, x1, y1, EPS_MOVE) == (segment_hit(grid, x0, y0, x1, y1, True, EPS_MOVE)[0] == NO_HIT)


_AXES = {0: 1, 1: 2, 2: 3}  # the planar blocked axis as the bits of the general traversal


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans(), st.booleans())
def test_the_general_traversal_on_one_layer_takes_the_planar_decisions(seed, on_grid, skip_last):
    """segment_hit3 (voxels, any band) on a planar map as one layer: the same hit parameter, last
    free cell and blocked axes as segment_hit, so the motion of both worlds is clipped by one kernel."""
    rng = np.random.default_rng(seed)
    h, w = (int(v) for v in rng.integers(2, 12, 2))
    grid = (rng.random((h, w)) < 0.3).astype(np.int8)
    p = rng.integers(0, [w + 1, h + 1, w + 1, h + 1]) + rng.choice([0.0, 0.5], 4) if on_grid \
        else rng.random(4) * [w, h, w, h]  # (grid-aligned points: corners and boundaries exactly)
    for eps in (EPS_MOVE, EPS_PLAN):
        t, axis, cx, cy = segment_hit(grid, *p, skip_last, eps)
        t3, axes, cx3, cy3, cz3 = segment_hit3(grid[None], 0, 0, p[0], p[1], 0.5, p[2], p[3], 0.5, eps, not skip_last)
        assert (t3, cx3, cy3, cz3) == (t, cx, cy, 0)
        assert axes == (_AXES[axis] if axis >= 0 else (7 if t == 0.0 else 0))
