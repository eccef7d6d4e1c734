"""Line-of-sight sensing against brute-force per-cell oracles."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers.segment import EPS_MOVE, NO_HIT, segment_hit
from troopers.sensing import FACE_INSET, disc_cell_count, sense, visible_cells_oracle

from .conftest import random_truth


def scan(truth, positions, radius, own_bits=None):
    h, w = truth.shape
    belief = np.full((h, w), -1, np.int8)
    seen = np.zeros((h, w), np.uint8)
    reach = truth == 0
    n = len(positions)
    own = np.zeros((n, h, (w + 7) // 8), np.uint8) if own_bits is None else own_bits
    count = np.zeros(n, np.int64)
    buf = np.empty(n * disc_cell_count(radius), np.int64)
    xy = np.asarray(positions, float)
    sense(truth, belief, seen, reach, own, count, xy, np.arange(n), radius, buf)
    return belief, seen, count


def clear_by_sampling(truth, x, y, px, py, r, c, n=300):
    """True when dense samples of the segment to point ``(px, py)`` meet no occupied cell but ``[r, c]``."""
    t = np.linspace(0, 1, n)
    xs = x + t * (px - x)
    ys = y + t * (py - y)
    rows, cols = np.floor(ys).astype(int), np.floor(xs).astype(int)
    other = (rows != r) | (cols != c)
    return not truth[rows[other], cols[other]].any()


def surface_visible(truth, x, y, r, c):
    """Some point of cell ``[r, c]`` (its centre or just inside its faces) is in line of sight."""
    u = np.linspace(0.02, 0.98, 25)
    d = FACE_INSET
    pts = [(c + 0.5, r + 0.5)] + [(c + a, r + d) for a in u] + [(c + a, r + 1 - d) for a in u] \
        + [(c + d, r + a) for a in u] + [(c + 1 - d, r + a) for a in u]
    return any(clear_by_sampling(truth, x, y, px, py, r, c) for px, py in pts)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 100_000), st.floats(3.0, 12.0), st.floats(0.05, 0.35))
def test_no_hidden_cell_is_ever_marked(seed, radius, density):
    """Free cells are marked only with a clear line to their centre; occupied ones only when
    some part of them is in view (a wall surface hit by a line of sight)."""
    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 40, 40, density)
    free = np.argwhere(truth == 0)
    r0, c0 = free[rng.integers(len(free))]
    x, y = c0 + rng.random(), r0 + rng.random()
    belief, _, _ = scan(truth, [(x, y)], radius)
    for r, c in np.argwhere(belief >= 0):
        if abs(r - r0) <= 1 and abs(c - c0) <= 1:
            continue  # the 8 touching cells are always sensed
        assert (c + 0.5 - x) ** 2 + (r + 0.5 - y) ** 2 <= radius**2
        if truth[r, c] == 0:
            assert clear_by_sampling(truth, x, y, c + 0.5, r + 0.5, r, c), (r, c)
        else:
            assert surface_visible(truth, x, y, r, c), (r, c)
    assert np.array_equal(belief[belief >= 0], truth[belief >= 0])


def test_walls_are_seen_along_their_surface():
    """From 0.4 m off a straight wall the wall cells far to the side are still sensed."""
    truth = np.zeros((30, 60), np.int8)
    truth[20, :] = 1
    belief, _, _ = scan(truth, [(30.3, 12.2)], 25.0)
    cols = np.arange(60)
    inside = (cols + 0.5 - 30.3) ** 2 + (20.5 - 12.2) ** 2 <= 25.0**2
    assert (belief[20][inside] == 1).all()  # every wall cell in range, down to grazing angles
    centre_only = [c for c in range(60) if inside[c] and abs(c + 0.5 - 30.3) > 20.5 - 12.2]
    assert centre_only  # those cells' centres are hidden behind their neighbours


def test_open_space_scan_covers_the_disc():
    truth = np.zeros((101, 101), np.int8)
    for radius in (25.0, 40.0):
        x = y = 50.3
        belief, _, count = scan(truth, [(x, y)], radius)
        rr, cc = np.mgrid[0:101, 0:101]
        disc = (cc + 0.5 - x) ** 2 + (rr + 0.5 - y) ** 2 <= radius**2
        assert (belief[disc] >= 0).mean() >= 0.995
        assert count[0] == (belief >= 0).sum()


def test_touching_cells_are_always_sensed():
    truth = np.zeros((10, 10), np.int8)
    truth[4, 4] = truth[6, 6] = 1
    belief, _, _ = scan(truth, [(5.5, 5.5)], 1.0)
    assert (belief[4:7, 4:7] >= 0).all()


def test_incremental_scans_equal_full_rescans():
    rng = np.random.default_rng(7)
    truth = random_truth(rng, 50, 50, 0.12)
    free = np.argwhere(truth == 0)
    h, w = truth.shape
    own = np.zeros((1, h, (w + 7) // 8), np.uint8)
    belief = np.full((h, w), -1, np.int8)
    seen = np.zeros((h, w), np.uint8)
    count = np.zeros(1, np.int64)
    buf = np.empty(disc_cell_count(8.0), np.int64)
    expected = np.zeros((h, w), bool)
    for _ in range(15):
        r, c = free[rng.integers(len(free))]
        xy = np.array([[c + rng.random(), r + rng.random()]])
        n_new, _, _ = sense(truth, belief, seen, truth == 0, own, count, xy, np.array([0]), 8.0, buf)
        before = expected.copy()
        expected |= visible_cells_oracle(truth, xy[0, 0], xy[0, 1], 8.0)
        assert np.array_equal(belief >= 0, expected)
        assert n_new == (expected & ~before).sum()
        assert count[0] == expected.sum()


def test_a_robot_walking_in_small_steps_senses_what_full_rescans_see():
    """Scans from nearby points, each adding what the robot newly sees, sum up to full rescans."""
    rng = np.random.default_rng(11)
    truth = random_truth(rng, 60, 60, 0.15)
    truth[28:33, 5:55] = 0  # a corridor to walk along
    h, w = truth.shape
    own = np.zeros((1, h, (w + 7) // 8), np.uint8)
    belief = np.full((h, w), -1, np.int8)
    count = np.zeros(1, np.int64)
    buf = np.empty(disc_cell_count(10.0), np.int64)
    expected = np.zeros((h, w), bool)
    for x in np.arange(6.3, 54.0, 0.7):
        xy = np.array([[x, 30.4 + 0.8 * np.sin(x)]])
        sense(truth, belief, np.zeros((h, w), np.uint8), truth == 0, own, count, xy, np.array([0]), 10.0, buf)
        expected |= visible_cells_oracle(truth, xy[0, 0], xy[0, 1], 10.0)
        assert np.array_equal(belief >= 0, expected)


def traced_scan(truth, x, y, radius):
    """The sensor's rule cell by cell, every line traced with ``segment_hit`` (no shortcut): a
    free cell when its centre is in sight; an obstacle with a free side neighbour when its
    centre, or the point just inside a face with free space behind it turned to the robot, is;
    the 8 cells touching the robot's own always."""
    h, w = truth.shape
    cx, cy = int(np.floor(x)), int(np.floor(y))

    def clear(tx, ty):
        return segment_hit(truth, x, y, tx, ty, True, EPS_MOVE)[0] == NO_HIT

    out = np.zeros((h, w), bool)
    for r in range(h):
        for c in range(w):
            if abs(r - cy) <= 1 and abs(c - cx) <= 1:
                out[r, c] = True
            elif (c + 0.5 - x) ** 2 + (r + 0.5 - y) ** 2 > radius**2:
                continue
            elif truth[r, c] == 0:
                out[r, c] = clear(c + 0.5, r + 0.5)
            else:
                aims = [(c + 0.5, r + 0.5)]
                if x < c and c > 0 and truth[r, c - 1] == 0:
                    aims.append((c + FACE_INSET, r + 0.5))
                if x > c + 1 and c < w - 1 and truth[r, c + 1] == 0:
                    aims.append((c + 1 - FACE_INSET, r + 0.5))
                if y < r and r > 0 and truth[r - 1, c] == 0:
                    aims.append((c + 0.5, r + FACE_INSET))
                if y > r + 1 and r < h - 1 and truth[r + 1, c] == 0:
                    aims.append((c + 0.5, r + 1 - FACE_INSET))
                out[r, c] = len(aims) > 1 and any(clear(*a) for a in aims)
    return out


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000), st.floats(3.0, 14.0), st.floats(0.05, 0.4))
def test_scans_equal_tracing_every_line_of_sight(seed, radius, density):
    """Whatever shortcut the scan takes (walls' insides, cells skipped in obstacles' shadows, a
    face's line left untraced when the centre's blocker lies across it), it senses exactly the
    cells that tracing every line of sight senses; also when walking in small steps."""
    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 36, 44, density)
    free = np.argwhere(truth == 0)
    h, w = truth.shape
    r0, c0 = free[rng.integers(len(free))]
    x, y = c0 + rng.random(), r0 + rng.random()
    assert np.array_equal(visible_cells_oracle(truth, x, y, radius), traced_scan(truth, x, y, radius))
    own = np.zeros((1, h, (w + 7) // 8), np.uint8)
    belief = np.full((h, w), -1, np.int8)
    count = np.zeros(1, np.int64)
    buf = np.empty(disc_cell_count(radius), np.int64)
    expected = np.zeros((h, w), bool)
    for _ in range(6):  # a short walk from there, in steps of at most 0.3 cells per axis
        nx, ny = x + rng.uniform(-0.3, 0.3), y + rng.uniform(-0.3, 0.3)
        if not (0 <= nx < w and 0 <= ny < h) or truth[int(ny), int(nx)]:
            continue
        x, y = nx, ny
        sense(truth, belief, np.zeros((h, w), np.uint8), truth == 0, own, count, np.array([[x, y]]),
              np.array([0]), radius, buf)
        expected |= traced_scan(truth, x, y, radius)
        assert np.array_equal(belief >= 0, expected)
