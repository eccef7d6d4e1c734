"""The 3-D cone sensor against its brute-force oracle, and known answers on tiny scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers.belief import BeliefMap
from troopers.space import city, deploy3d, reachable_flyable
from troopers.space.sensing import FACE_INSET, cone_box, own_bits3d, scan_capacity, scan_counts3d, sense3d, sight3, traced_voxels3d, visible_voxels_oracle


def readonly(a):
    """A read-only copy of ``a`` (or ``a`` itself when it is read-only already)."""
    if not a.flags.writeable:
        return a
    a = a.copy()
    a.flags.writeable = False
    return a


class Team:
    """A sub-team's scans on ``truth``, with the state the simulator keeps, checked against the
    union of the oracle's masks after every scan."""

    def __init__(self, truth, n, radius, h_half, v_half, reach=None, touching=False):
        truth = readonly(truth)  # as VoxelWorld.truth is: the kernels compile once for both
        self.truth, self.n, self.radius, self.h, self.v = truth, n, radius, h_half, v_half
        self.touching = touching
        self.belief = np.full(truth.shape, -1, np.int8)
        self.seen = np.zeros(truth.shape, np.uint8)
        self.reach = truth == 0 if reach is None else reach
        self.own = own_bits3d(n, truth.shape)
        self.count = np.zeros(n, np.int64)
        self.cap = scan_capacity(radius, truth.shape)
        self.buf = np.empty(n * self.cap, np.int64)
        self.expected = np.zeros((n,) + truth.shape, bool)

    def own_mask(self, r):
        return np.unpackbits(self.own[r], count=self.truth.size, bitorder="little").astype(bool).reshape(
            self.truth.shape)

    def scan(self, pos, yaw, pitch, robots=None):
        robots = np.arange(self.n) if robots is None else np.asarray(robots, np.int64)
        before_known = self.belief.copy()
        before_seen = self.seen.copy()
        got = scan_counts3d(self.truth, self.belief, self.seen, self.reach, self.own, self.count, pos, yaw, pitch,
                            robots, self.radius, self.h, self.v, self.buf, touching=self.touching)
        for r in robots:
            self.expected[r] |= visible_voxels_oracle(self.truth, pos[r], yaw[r], pitch[r], self.radius, self.h, self.v,
                                                      touching=self.touching)
            assert np.array_equal(self.own_mask(r), self.expected[r]), (pos[r], yaw[r], pitch[r])
            assert self.count[r] == self.expected[r].sum()
        union = self.expected.any(axis=0)
        assert np.array_equal(self.belief >= 0, union)
        assert np.array_equal(self.belief[union], self.truth[union])
        assert (before_known[before_known >= 0] == self.belief[before_known >= 0]).all()  # monotone
        new = (before_known < 0) & (self.belief >= 0)
        assert got["new"] == new.sum() and got["new"] <= len(robots) * self.cap
        assert np.array_equal(np.sort(self.buf[: got["new"]]), np.flatnonzero(new))
        fresh = (before_seen == 0) & (self.seen == 1)
        assert got["seen"] == fresh.sum() and got["explored"] == (fresh & self.reach).sum()
        return got


def _random_scene(rng, nz, ny, nx, density):
    truth = (rng.random((nz, ny, nx)) < density).astype(np.int8)
    truth.reshape(-1)[rng.integers(truth.size)] = 0  # at least one free voxel
    return truth


def _random_pose(rng, free):
    k, j, i = free[rng.integers(len(free))]
    p = np.array([i + rng.random(), j + rng.random(), k + rng.random()])
    if rng.random() < 0.3:  # on voxel boundaries and centres: the edge and corner cases
        p = np.floor(p) + rng.choice([0.0, 0.5], 3)
    return p


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 1_000_000), st.integers(2, 10), st.integers(2, 10), st.integers(2, 10),
       st.floats(0.0, 0.35), st.floats(0.5, 9.0), st.sampled_from([0.0, 0.3, 0.8, 1.6, 3.0, math.pi, 4.0]),
       st.sampled_from([0.0, 0.2, 0.6, 1.2, math.pi / 2, 3.0]), st.booleans())
def test_scans_sense_exactly_the_union_of_the_oracle(seed, nz, ny, nx, density, radius, h_half, v_half, touching):
    """Along random walks of poses of three MAVs, every robot's own set is the union of the
    oracle's masks of its poses, and the sub-team's belief the union of those."""
    rng = np.random.default_rng(seed)
    truth = _random_scene(rng, nz, ny, nx, density)
    free = np.argwhere(truth == 0)
    team = Team(truth, 3, radius, h_half, v_half, touching=touching)
    for _ in range(5):
        pos = np.array([_random_pose(rng, free) for _ in range(3)])
        yaw = rng.uniform(-7, 7, 3)
        yaw[rng.random(3) < 0.3] = rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 4])
        pitch = rng.uniform(-1.7, 1.7, 3)
        pitch[rng.random(3) < 0.3] = 0.0
        team.scan(pos, yaw, pitch, robots=rng.permutation(3)[: rng.integers(1, 4)])


def test_a_walk_over_a_small_city():
    w = city(7, nx=48, ny=40, nz=14, street_m=(4, 6), block_m=(6, 9), height_m=(2, 5), tall_m=(6, 7))
    rng = np.random.default_rng(3)
    start = w.to_cell_coords(deploy3d(w, 2, rng))
    reach = reachable_flyable(w, start)
    team = Team(w.truth, 2, 9.0, math.radians(50), math.radians(35), reach)
    pos = start.copy()
    yaw = np.array([0.3, 1.2])
    for _ in range(10):
        team.scan(pos, yaw, np.array([0.2, -0.4]))
        step = 1.3 * np.stack([np.cos(yaw), np.sin(yaw), np.zeros(2)], axis=1)
        for r in range(2):
            i, j, k = np.floor(pos[r] + step[r]).astype(int)
            if w.inside(i, j, k) and w.flyable[k, j, i]:
                pos[r] += step[r]
            else:
                yaw[r] += 2.0
    assert team.seen.sum() > 500 and (team.reach & (team.seen == 1)).sum() > 0
    # the full-rescan reference of one pose senses what the oracle does
    out = np.empty(scan_capacity(9.0, w.shape), np.int64)
    n = traced_voxels3d(w.truth, *pos[0], yaw[0], 0.2, 9.0, math.radians(50), math.radians(35), out, False)
    mask = np.zeros(w.truth.size, bool)
    mask[out[:n]] = True
    oracle = visible_voxels_oracle(w.truth, pos[0], yaw[0], 0.2, 9.0, math.radians(50), math.radians(35))
    assert np.array_equal(mask.reshape(w.shape), oracle) and np.all(np.diff(out[:n]) > 0)


# --------------------------------------------------------------------------- known answers


def scan_once(truth, p, yaw=0.0, pitch=0.0, radius=20.0, h_half=math.pi, v_half=math.pi / 2):
    team = Team(truth, 1, radius, h_half, v_half)
    team.scan(np.array([p], float), np.array([yaw]), np.array([pitch]))
    return team.belief >= 0


def test_a_wall_hides_what_is_behind_it():
    truth = np.zeros((5, 7, 12), np.int8)
    truth[:, :, 6] = 1
    got = scan_once(truth, (2.5, 3.5, 2.5))
    assert got[:, :, :6].all()  # the room in front, to its corners
    assert got[:, :, 6].all()  # the wall's face
    assert not got[:, :, 7:].any()  # nothing behind


def test_the_cone_edges():
    truth = np.zeros((1, 21, 21), np.int8)
    p = (10.5, 10.5, 0.5)
    h = math.radians(30)
    got = scan_once(truth, p, yaw=0.0, radius=15.0, h_half=h, v_half=0.0)
    for i in range(21):
        for j in range(21):
            dx, dy = i - 10, j - 10
            inside = (dx, dy) == (0, 0) or (dx > 0 and abs(math.atan2(dy, dx)) <= h and dx * dx + dy * dy <= 225)
            assert got[0, j, i] == inside, (i, j)
    assert got[0, 10 + 5, 10 + 9] and not got[0, 10 + 6, 10 + 9]  # 29.1 deg in, 33.7 deg out
    assert not got[0, 10, :10].any()  # behind


def test_the_vertical_half_width_and_the_pitch():
    truth = np.zeros((21, 3, 21), np.int8)
    p = (0.5, 1.5, 10.5)
    got = scan_once(truth, p, yaw=0.0, pitch=0.0, radius=30.0, h_half=0.0, v_half=math.radians(20))
    # along y = 1 in the x-z plane: elevation atan2(dz, dx) within 20 degrees
    assert got[10 + 3, 1, 9] and not got[10 + 4, 1, 9]  # 18.4 deg in, 24 deg out
    up = scan_once(truth, p, yaw=0.0, pitch=math.radians(45), radius=30.0, h_half=0.0, v_half=math.radians(10))
    assert up[10 + 9, 1, 9] and not up[10, 1, 9] and not up[10 + 9, 1, 2]  # 45 deg in; 0 and 74 deg out
    straight_up = scan_once(truth, p, pitch=math.pi / 2, radius=8.0, h_half=0.0, v_half=0.01)
    assert straight_up[11:19, 1, 0].all() and straight_up.sum() == 9  # the column above, and the own voxel


def test_omnidirectional_senses_the_whole_ball_in_the_open():
    truth = np.zeros((11, 11, 11), np.int8)
    got = scan_once(truth, (5.5, 5.5, 5.5), yaw=2.0, radius=4.0, h_half=math.pi, v_half=math.pi / 2)
    k, j, i = np.indices(truth.shape)
    ball = (i - 5) ** 2 + (j - 5) ** 2 + (k - 5) ** 2 <= 16
    assert np.array_equal(got, ball)
    narrow = scan_once(truth, (5.5, 5.5, 5.5), yaw=2.0, radius=4.0, h_half=4.0, v_half=0.0)
    assert np.array_equal(narrow[5], ball[5]) and narrow.sum() == ball[5].sum()  # h_half >= pi: all around


def test_a_ceiling_or_an_overhang_hides_the_sky():
    truth = np.zeros((12, 9, 9), np.int8)
    truth[6, :, :] = 1  # a slab (a skywalk or a roof) above the MAV
    got = scan_once(truth, (4.5, 4.5, 2.5), radius=30.0)
    assert got[:6].all() and got[6].all() and not got[7:].any()
    truth[6, 4, 4] = 0  # a hole: the sky straight above comes into view through it
    got = scan_once(truth, (4.5, 4.5, 2.5), radius=30.0)
    assert got[7:, 4, 4].all() and not got[7:, 0, 0].any()


def test_lines_through_an_edge_or_a_corner_are_blocked_by_any_voxel_beside_it():
    for blocker in [(0, 1, 0), (0, 0, 1)]:  # [k, j, i]
        truth = np.zeros((1, 2, 2), np.int8)
        truth[blocker] = 1
        assert not sight3(truth, 0.5, 0.5, 0.5, 1.5, 1.5, 0.5)  # through the edge at x = y = 1
    assert sight3(np.zeros((1, 2, 2), np.int8), 0.5, 0.5, 0.5, 1.5, 1.5, 0.5)
    for blocker in [(0, 0, 1), (0, 1, 0), (1, 0, 0), (0, 1, 1), (1, 0, 1), (1, 1, 0)]:
        truth = np.zeros((2, 2, 2), np.int8)
        truth[blocker] = 1
        assert not sight3(truth, 0.5, 0.5, 0.5, 1.5, 1.5, 1.5), blocker  # through the corner (1, 1, 1)
        assert not scan_once(truth, (0.5, 0.5, 0.5))[1, 1, 1]
    assert sight3(np.zeros((2, 2, 2), np.int8), 0.5, 0.5, 0.5, 1.5, 1.5, 1.5)
    truth = np.zeros((2, 2, 2), np.int8)
    truth[0, 0, 1] = 1
    assert not sight3(truth, 0.5, 0.5, 0.5 + 1e-12, 1.5, 1.5, 1.5 + 1e-12)  # within the tolerance: still the corner


def test_an_occupied_voxel_is_seen_by_its_exposed_face():
    truth = np.zeros((1, 8, 12), np.int8)
    truth[0, 6, :] = 1  # a wall along x, seen at a grazing angle from y = 2.5
    got = scan_once(truth, (1.5, 2.5, 0.5), radius=12.0, v_half=math.pi / 2)
    assert got[0, 6, :].all()  # every wall voxel in range, by its lower face
    assert not sight3(truth, 1.5, 2.5, 0.5, 10.5, 6.5, 0.5)  # although the far centres are hidden
    assert sight3(truth, 1.5, 2.5, 0.5, 10.5, 6 + FACE_INSET, 0.5)
    assert not got[0, 7, :].any()


def test_touching_voxels_are_sensed_on_request():
    truth = np.zeros((4, 4, 4), np.int8)
    truth[2, 2, 2] = 1  # a voxel diagonal to the MAV
    got = scan_once(truth, (1.5, 1.5, 1.5), yaw=math.pi, radius=0.5, h_half=0.1, v_half=0.1)
    assert got.sum() == 1
    team = Team(truth, 1, 0.5, 0.1, 0.1, touching=True)
    team.scan(np.array([[1.5, 1.5, 1.5]]), np.array([math.pi]), np.array([0.0]))
    assert (team.belief[:3, :3, :3] >= 0).all() and (team.belief >= 0).sum() == 27 and team.belief[2, 2, 2] == 1
    team = Team(truth, 1, 5.0, math.pi, math.pi / 2, touching=True)  # inside a wall: the touching ones only
    team.scan(np.array([[2.5, 2.5, 2.5]]), np.zeros(1), np.zeros(1))
    assert (team.belief >= 0).sum() == 27
    out = np.empty(scan_capacity(0.5, truth.shape), np.int64)
    assert traced_voxels3d(readonly(truth), 0.5, 0.5, 0.5, 0.0, 0.0, 0.5, 0.1, 0.1, out, True) == 8  # a corner of the scene


def test_the_own_voxel_is_always_sensed():
    truth = np.zeros((3, 3, 3), np.int8)
    got = scan_once(truth, (1.5, 1.5, 1.5), radius=0.0, h_half=0.0, v_half=0.0)
    assert got.sum() == 1 and got[1, 1, 1]
    truth[1, 1, 1] = 1  # inside a wall (never in a simulation): only its own voxel
    got = scan_once(truth, (1.2, 1.7, 1.1), radius=5.0)
    assert got.sum() == 1 and got[1, 1, 1]


def test_sight_never_sees_through_occupied_voxels():
    rng = np.random.default_rng(5)
    for _ in range(300):
        truth = (rng.random((6, 6, 6)) < 0.3).astype(np.int8)
        a, b = rng.uniform(0, 6, 3), rng.uniform(0, 6, 3)
        t = np.linspace(0, 1, 2000)[:, None]
        pts = np.floor(a + t * (b - a)).astype(int)
        end = np.floor(b).astype(int)
        others = pts[(pts != end).any(axis=1)]
        if truth[others[:, 2], others[:, 1], others[:, 0]].any():
            assert not sight3(truth, *a, *b)


def test_sight_agrees_with_the_motion_traversal():
    from troopers import segment

    rng = np.random.default_rng(9)
    for _ in range(400):
        truth = (rng.random((5, 6, 7)) < 0.25).astype(np.int8)
        a = np.floor(rng.uniform(0, [7, 6, 5])) + rng.choice([0.0, 0.5, rng.random()], 3)
        b = np.floor(rng.uniform(0, [7, 6, 5])) + rng.choice([0.0, 0.5, rng.random()], 3)
        end = tuple(np.floor(b).astype(int)[::-1])
        truth[end] = 0  # a free end voxel: then sight is the motion's "segment free"
        free = segment.segment_free3(truth, 0, 4, *a, *b, segment.EPS_MOVE)
        assert sight3(truth, *a, *b) == free, (a, b)


def test_the_box_holds_the_cone_and_the_capacity_the_scan():
    rng = np.random.default_rng(2)
    for _ in range(200):
        p = rng.uniform(0, 30, 3)
        yaw, pitch = rng.uniform(-4, 4), rng.uniform(-1.6, 1.6)
        radius, h, v = rng.uniform(0, 12), rng.uniform(0, 3.5), rng.uniform(0, 1.7)
        i0, i1, j0, j1, k0, k1 = cone_box(*p, radius, yaw, pitch, h, v, 30, 30, 30)
        empty = np.zeros((30, 30, 30), np.int8)
        m = visible_voxels_oracle(readonly(empty), p, yaw, pitch, radius, h, v)
        m[int(p[2]), int(p[1]), int(p[0])] = False
        kk, jj, ii = np.nonzero(m)
        assert ((ii >= i0) & (ii <= i1) & (jj >= j0) & (jj <= j1) & (kk >= k0) & (kk <= k1)).all()
        if i1 >= i0:
            assert (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1) < scan_capacity(radius, (30, 30, 30))


def test_bad_half_angles_are_refused():
    truth = np.zeros((2, 2, 2), np.int8)
    with pytest.raises(ValueError, match="half-angles"):
        visible_voxels_oracle(truth, np.array([0.5, 0.5, 0.5]), 0.0, 0.0, 2.0, -0.1, 0.2)
    with pytest.raises(ValueError, match="half-angles"):
        Team(truth, 1, 2.0, 0.5, float("nan")).scan(np.array([[0.5, 0.5, 0.5]]), np.zeros(1), np.zeros(1))


def test_arrays_the_kernel_would_overrun_are_refused():
    truth = readonly(np.zeros((3, 4, 5), np.int8))
    args = dict(truth=truth, belief=np.full(truth.shape, -1, np.int8), seen=np.zeros(truth.shape, np.uint8),
                reach=truth == 0, own_bits=own_bits3d(2, truth.shape), own_count=np.zeros(2, np.int64),
                pos=np.full((2, 3), 1.5), yaw=np.zeros(2), pitch=np.zeros(2), robots=np.arange(2), radius=2.0,
                h_half=1.0, v_half=1.0, new_cells=np.empty(2 * scan_capacity(2.0, truth.shape), np.int64))
    assert sense3d(**args)[0] > 0
    for key, value, match in [("new_cells", np.empty(5, np.int64), "new_cells holds 5"),
                              ("robots", np.array([0, 2]), "robot indices"),
                              ("own_bits", np.zeros((2, 3), np.uint8), "own_bits must be"),
                              ("seen", np.zeros((3, 4, 4), np.uint8), "seen has shape"),
                              ("pos", np.full((2, 2), 1.5), "pos must be"),
                              ("pos", np.array([[1.5, 1.5, np.nan], [1.5, 1.5, 1.5]]), "must be finite"),
                              ("yaw", np.array([0.0, np.inf]), "must be finite")]:
        with pytest.raises(ValueError, match=match):
            sense3d(**{**args, key: value})


def test_sub_teams_share_seen_and_keep_their_beliefs():
    w = city(4, nx=40, ny=40, nz=12, street_m=(4, 6), block_m=(6, 9), height_m=(2, 5), tall=0.0)
    truth = w.truth
    pos = w.to_cell_coords(deploy3d(w, 2, np.random.default_rng(0)))
    seen = np.zeros(w.shape, np.uint8)
    reach = reachable_flyable(w, pos)
    own = own_bits3d(2, w.shape)
    count = np.zeros(2, np.int64)
    buf = np.empty(scan_capacity(8.0, w.shape), np.int64)
    beliefs = [BeliefMap.for_world(w), BeliefMap.for_world(w)]
    n_seen = 0
    for r in (0, 1):  # robot r alone in sub-team r, same pose: the second sees nothing new to `seen`
        n, s, e = sense3d(truth, beliefs[r].known, seen, reach, own, count, pos[[0, 0]], np.zeros(2), np.zeros(2),
                          np.array([r]), 8.0, 1.0, 0.5, buf)
        beliefs[r].mark_changed(buf, n)
        n_seen += s
        assert n == count[r] and (s == n if r == 0 else s == 0)
    assert np.array_equal(beliefs[0].known, beliefs[1].known) and n_seen == (seen == 1).sum()
    assert beliefs[0].n_frontier > 0
