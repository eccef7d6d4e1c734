"""The shadow-filtered scan against the previous kernel (tests/_sensing_before.py), bit for bit.

Both kernels are run side by side from the same state along the same positions; after every call
the beliefs, the seen sets, the robots' own-sensed bits and counts, the returned counts and the
new cells (in order) must be equal.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers.sensing import disc_cell_count, scan_counts, sense

from ._sensing_before import blocker_cache_before, sense_before
from .conftest import SHARED_MAPS, random_truth, shared_maps_missing


class Pair:
    """The state of a sub-team's scans, twice: one for each kernel."""

    def __init__(self, truth: np.ndarray, n: int, radius: float):
        h, w = truth.shape
        self.truth, self.radius, self.n = truth, radius, n
        self.reach = truth == 0
        self.cache = blocker_cache_before(n, radius, truth.shape)
        self.new = self._state()
        self.old = self._state()

    def _state(self) -> dict:
        h, w = self.truth.shape
        return dict(belief=np.full((h, w), -1, np.int8), seen=np.zeros((h, w), np.uint8),
                    own=np.zeros((self.n, h, (w + 7) // 8), np.uint8), count=np.zeros(self.n, np.int64),
                    buf=np.full(self.n * disc_cell_count(self.radius, self.truth.shape), -7, np.int64))

    def scan(self, xy: np.ndarray, robots: np.ndarray) -> None:
        xy = np.asarray(xy, np.float64)
        robots = np.asarray(robots, np.int64)
        o, s = self.old, self.new
        got_old = sense_before(self.truth, o["belief"], o["seen"], self.reach, o["own"], o["count"], self.cache, xy,
                               robots, self.radius, o["buf"])
        got_new = sense(self.truth, s["belief"], s["seen"], self.reach, s["own"], s["count"], xy, robots, self.radius,
                        s["buf"])
        assert tuple(got_new) == tuple(got_old)
        n_new = got_old[0]
        assert np.array_equal(s["buf"][:n_new], o["buf"][:n_new])  # the same cells in the same order
        for key in ("belief", "seen", "own", "count"):
            assert np.array_equal(s[key], o[key]), key


def free_point(rng, truth):
    free = np.argwhere(truth == 0)
    r, c = free[rng.integers(len(free))]
    return c + rng.random(), r + rng.random()


def walk(rng, truth, pair: Pair, steps: int, step: float, robots=None) -> None:
    """Robots wandering in free space in steps of up to ``step`` cells, all scanned at each step."""
    h, w = truth.shape
    xy = np.array([free_point(rng, truth) for _ in range(pair.n)])
    robots = np.arange(pair.n) if robots is None else robots
    for _ in range(steps):
        pair.scan(xy, robots)
        for i in range(pair.n):
            nx, ny = xy[i] + rng.uniform(-step, step, 2)
            if 0 <= nx < w and 0 <= ny < h and truth[int(ny), int(nx)] == 0:
                xy[i] = nx, ny


def rooms_truth(rng, h: int, w: int) -> np.ndarray:
    """Walls on a coarse lattice with doors, some pillars and diagonal bits: long straight walls
    seen at every angle, corners and gaps."""
    t = np.zeros((h, w), np.int8)
    step = int(rng.integers(6, 14))
    for r in range(0, h, step):
        t[r, :] = 1
        for _ in range(max(1, w // step)):
            c = rng.integers(0, w)
            t[r, c:c + rng.integers(1, 4)] = 0
    for c in range(0, w, step):
        t[:, c] = 1
        for _ in range(max(1, h // step)):
            r = rng.integers(0, h)
            t[r:r + rng.integers(1, 4), c] = 0
    for _ in range(h * w // 80):
        t[rng.integers(0, h), rng.integers(0, w)] = 1
    for _ in range(3):  # diagonal walls (cells touching at corners)
        r0, c0 = rng.integers(0, h), rng.integers(0, w)
        for k in range(int(rng.integers(3, 12))):
            if 0 <= r0 + k < h and 0 <= c0 + k < w:
                t[r0 + k, c0 + k] = 1
    t[0, :] = t[-1, :] = t[:, 0] = t[:, -1] = 1
    return t


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(6, 70), st.integers(6, 70), st.floats(0.0, 0.45), st.floats(0.5, 30.0),
       st.integers(1, 4), st.sampled_from([0.3, 1.0, 6.0]))
def test_random_maps_scan_as_before(seed, h, w, density, radius, n, step):
    rng = np.random.default_rng(seed)
    truth = random_truth(rng, h, w, density)
    if not (truth == 0).any():
        return
    walk(rng, truth, Pair(truth, n, radius), 8, step)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.floats(2.0, 40.0), st.integers(1, 3))
def test_walled_maps_scan_as_before(seed, radius, n):
    rng = np.random.default_rng(seed)
    truth = rooms_truth(rng, int(rng.integers(20, 90)), int(rng.integers(20, 90)))
    walk(rng, truth, Pair(truth, n, radius), 12, 0.5)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from([0.5, 1.0, 1.5, 2.0, 3.0, 7.5, 12.0]),
       st.lists(st.sampled_from([0.0, 0.5, 1e-9, 1 - 1e-9, 0.25]), min_size=4, max_size=4))
def test_positions_on_cell_boundaries_scan_as_before(seed, radius, fractions):
    """Robots exactly on cell edges and corners, where lines of sight graze obstacles' sides."""
    rng = np.random.default_rng(seed)
    truth = rooms_truth(rng, 40, 50) if seed % 2 else random_truth(rng, 40, 50, 0.25)
    pair = Pair(truth, 2, radius)
    for _ in range(6):
        xy = []
        for i in range(2):
            r, c = np.argwhere(truth == 0)[rng.integers((truth == 0).sum())]
            xy.append((c + fractions[2 * i], r + fractions[2 * i + 1]))
        pair.scan(xy, [0, 1])


def test_odd_positions_scan_as_before():
    """A robot in an obstacle, outside the map, by the map's edges, with a sensor larger than the map."""
    rng = np.random.default_rng(3)
    truth = random_truth(rng, 30, 45, 0.2)
    occ = np.argwhere(truth != 0)[5]
    for radius in (0.4, 1.0, 6.0, 80.0):
        pair = Pair(truth, 6, radius)
        xy = [(occ[1] + 0.5, occ[0] + 0.5), (-3.2, 10.5), (46.7, -2.0), (0.5, 0.5), (44.99, 29.99), (20.2, 15.9)]
        pair.scan(xy, np.arange(6))
        pair.scan(np.array(xy) + 0.3, np.arange(6))


def test_sub_teams_and_robot_order_scan_as_before():
    """Robots scanned as sub-teams in any order: each robot's cells come after the previous robot's."""
    rng = np.random.default_rng(8)
    truth = rooms_truth(rng, 80, 80)
    pair = Pair(truth, 5, 15.0)
    xy = np.array([free_point(rng, truth) for _ in range(5)])
    for robots in ([3, 1], [0, 4, 2], [4, 3, 2, 1, 0], [2]):
        pair.scan(xy, robots)
        xy += rng.uniform(-0.5, 0.5, xy.shape) * (truth[xy[:, 1].astype(int), xy[:, 0].astype(int)] == 0)[:, None]


def dungeon_maps():
    if not SHARED_MAPS.is_dir():
        return [pytest.param(None, id="maps-missing")]
    return sorted(SHARED_MAPS.glob("dungeon-*.yaml"))


@pytest.mark.parametrize("path", dungeon_maps(), ids=lambda p: getattr(p, "stem", "missing"))
def test_dungeon_maps_scan_as_before(path):
    """Robots walking in the DungeonMaps (0.05 m cells, a 2.5 m sensor: 50 cells)."""
    if path is None:
        shared_maps_missing(SHARED_MAPS)
    from troopers.maps import load_map

    truth = load_map(str(path)).occupied.astype(np.int8)
    rng = np.random.default_rng(len(path.stem))
    walk(rng, truth, Pair(truth, 3, 50.0), 25, 1.0)


def counts(truth, x, y, radius):
    h, w = truth.shape
    return scan_counts(truth, np.full((h, w), -1, np.int8), np.zeros((h, w), np.uint8), truth == 0,
                       np.zeros((1, h, (w + 7) // 8), np.uint8), np.zeros(1, np.int64), np.array([[x, y]]),
                       np.array([0]), radius, np.empty(disc_cell_count(radius), np.int64))


def test_a_closed_room_costs_its_area_not_the_disc():
    """In a 10 x 10 room with a sensor of 60 cells the scan looks at the room and its walls, not at
    the 11,000 cells of the disc, and traces only the cells it senses."""
    truth = np.ones((400, 400), np.int8)
    truth[200:210, 200:210] = 0
    c = counts(truth, 204.3, 206.8, 60.0)
    assert c["new"] == 12 * 12 - 4  # the room and its walls, less the 4 corners no line reaches
    assert c["visited"] < 400
    assert c["traced_hidden"] == 0


def test_the_cost_does_not_grow_with_the_map():
    """The same scene embedded in a map 16 times larger: the same cells visited and traced (from
    points whose scan window lies inside the scene)."""
    rng = np.random.default_rng(2)
    small = rooms_truth(rng, 100, 100)
    big = np.ones((400, 400), np.int8)
    big[150:250, 120:220] = small
    tried = 0
    while tried < 10:
        x, y = free_point(rng, small)
        if not (34 <= x < 66 and 34 <= y < 66):
            continue
        tried += 1
        a = counts(small, x, y, 30.0)
        b = counts(big, x + 120, y + 150, 30.0)
        assert a == b


def test_a_second_scan_from_the_same_place_traces_nothing():
    """Cells sensed before are not traced again, and hidden ones are skipped in the shadows: from
    the same position a second scan traces (almost) no line of sight."""
    rng = np.random.default_rng(4)
    truth = rooms_truth(rng, 120, 120)
    h, w = truth.shape
    x, y = free_point(rng, truth)
    state = (np.full((h, w), -1, np.int8), np.zeros((h, w), np.uint8), truth == 0,
             np.zeros((1, h, (w + 7) // 8), np.uint8), np.zeros(1, np.int64), np.array([[x, y]]), np.array([0]),
             35.0, np.empty(disc_cell_count(35.0), np.int64))
    first = scan_counts(truth, *state)
    second = scan_counts(truth, *state)
    assert second["new"] == 0 and second["traced"] == second["traced_hidden"]
    assert second["traced_hidden"] <= max(10, first["traced"] // 20)


def test_the_bitmap_transpose_is_a_transpose():
    from troopers.sensing import _transpose

    rng = np.random.default_rng(1)
    for n in (1, 2, 3):
        a = rng.integers(0, 256, (64 * n, 8 * n), dtype=np.uint8).view(np.uint64)
        t = np.zeros_like(a)
        _transpose(a, t)
        bits = np.unpackbits(a.view(np.uint8), bitorder="little").reshape(64 * n, 64 * n)
        assert np.array_equal(np.unpackbits(t.view(np.uint8), bitorder="little").reshape(64 * n, 64 * n), bits.T)
