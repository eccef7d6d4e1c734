"""The cone sensor (a heading and a field of view) against its brute-force oracle.

The oracle traces every cell of the disc and keeps those whose centre lies in the cone
(:func:`troopers.sensing.visible_cells_oracle`); the scan skips the directions out of the cone as
shadows. Every scan along random walks with random headings must sense exactly the union of the
oracle's masks, and the counts it returns must match.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers.sensing import disc_cell_count, in_cone, scan_counts, sense, visible_cells_oracle

from .conftest import random_truth


class Robot:
    """One robot's scans on ``truth``, with the state the simulator keeps."""

    def __init__(self, truth: np.ndarray, radius: float, half: float):
        h, w = truth.shape
        self.truth, self.radius, self.half = truth, radius, half
        self.belief = np.full((h, w), -1, np.int8)
        self.seen = np.zeros((h, w), np.uint8)
        self.own = np.zeros((1, h, (w + 7) // 8), np.uint8)
        self.count = np.zeros(1, np.int64)
        self.buf = np.empty(disc_cell_count(radius, truth.shape), np.int64)
        self.expected = np.zeros((h, w), bool)

    def scan(self, x: float, y: float, heading: float) -> None:
        got = scan_counts(self.truth, self.belief, self.seen, self.truth == 0, self.own, self.count,
                          np.array([[x, y]]), np.array([0]), self.radius, self.buf, np.array([heading]), self.half)
        before = self.expected.copy()
        self.expected |= visible_cells_oracle(self.truth, x, y, self.radius, heading, self.half)
        assert np.array_equal(self.belief >= 0, self.expected), (x, y, heading)
        assert got["new"] == (self.expected & ~before).sum()
        assert self.count[0] == self.expected.sum()
        new = self.buf[: got["new"]]
        assert np.all(np.diff(new) > 0)  # row-major order, as the omnidirectional scan reports them


def _walk(seed: int, fov_deg: float, radius: float, steps: int = 12) -> None:
    rng = np.random.default_rng(seed)
    truth = random_truth(rng, 40, 40, 0.12)
    free = np.argwhere(truth == 0)
    robot = Robot(truth, radius, math.radians(fov_deg) / 2)
    for _ in range(steps):
        r, c = free[rng.integers(len(free))]
        robot.scan(c + rng.random(), r + rng.random(), rng.uniform(-math.pi, math.pi))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), fov=st.sampled_from([1.0, 45.0, 90.0, 135.0, 180.0, 270.0, 359.0]),
       radius=st.floats(2.0, 9.0))
def test_cone_scans_sense_exactly_the_oracles_union(seed, fov, radius):
    _walk(seed, fov, radius)


def test_headings_on_the_axes_and_diagonals_are_exact():
    """Cone edges along the sweeps' quarter boundaries and along the axes, where rounding bites."""
    rng = np.random.default_rng(3)
    truth = random_truth(rng, 30, 30, 0.1)
    for fov in (90.0, 180.0):
        robot = Robot(truth, 7.0, math.radians(fov) / 2)
        for k in range(16):
            robot.scan(15.5 if k % 2 else 15.25, 15.5, k * math.pi / 8)


def test_a_cone_sees_ahead_and_not_behind():
    truth = np.zeros((21, 21), np.int8)
    vis = visible_cells_oracle(truth, 10.5, 10.5, 8.0, 0.0, math.radians(45))  # facing +x
    assert vis[10, 17] and not vis[10, 3]  # ahead, behind
    assert not vis[14, 11]  # 76 degrees off the heading, outside a 90 degree cone
    assert vis[10, 10]  # the robot's own cell
    full = visible_cells_oracle(truth, 10.5, 10.5, 8.0)
    assert vis.sum() < 0.3 * full.sum()


def test_a_360_degree_cone_is_the_omnidirectional_sensor():
    rng = np.random.default_rng(5)
    truth = random_truth(rng, 30, 30, 0.15)
    free = np.argwhere(truth == 0)
    for _ in range(5):
        r, c = free[rng.integers(len(free))]
        x, y = c + 0.3, r + 0.6
        assert np.array_equal(visible_cells_oracle(truth, x, y, 6.0, 1.0, math.pi),
                              visible_cells_oracle(truth, x, y, 6.0))


def test_the_cone_scan_skips_what_lies_out_of_the_cone():
    """The directions out of the cone are shadows: a 90 degree cone traces about a quarter of the disc."""
    truth = np.zeros((60, 60), np.int8)
    counts = {}
    for fov in (90.0, 360.0):
        h, w = truth.shape
        state = (np.full((h, w), -1, np.int8), np.zeros((h, w), np.uint8), truth == 0,
                 np.zeros((1, h, (w + 7) // 8), np.uint8), np.zeros(1, np.int64))
        counts[fov] = scan_counts(truth, *state, np.array([[30.5, 30.5]]), np.array([0]), 20.0,
                                  np.empty(disc_cell_count(20.0), np.int64), np.array([0.3]), math.radians(fov) / 2)
    assert counts[90.0]["traced"] < 0.3 * counts[360.0]["traced"]


def test_in_cone_is_inclusive_at_the_edge():
    assert in_cone(1.0, 1.0, 1.0, 0.0, math.pi / 4 + 1e-12)
    assert not in_cone(1.0, 1.0, 1.0, 0.0, math.pi / 4 - 1e-9)


def test_a_cone_needs_headings():
    truth = np.zeros((5, 5), np.int8)
    try:
        sense(truth, np.full((5, 5), -1, np.int8), np.zeros((5, 5), np.uint8), truth == 0,
              np.zeros((1, 5, 1), np.uint8), np.zeros(1, np.int64), np.array([[2.5, 2.5]]), np.array([0]), 2.0,
              np.empty(49, np.int64), None, 1.0)
    except ValueError as exc:
        assert "heading" in str(exc)
    else:
        raise AssertionError("a cone without headings was accepted")
