"""Line-of-sight range sensor (DESIGN section 2; Renzaglia & Martinelli 2010, section II).

A cell is sensed by a robot when its centre lies within the sensor radius and the segment from the
robot to that centre crosses no occupied cell (the exact test of :mod:`troopers.segment`); an
occupied cell reached by a line of sight is sensed as occupied. The 8 cells touching the robot's
own are always sensed, so a frontier that a robot reaches is resolved.

The scan visits only the robot's window and skips cells the robot has already sensed itself (the
ground truth is static, so sensing them again can change nothing). Per-step cost therefore grows
with what is newly in view, never with the size of the map.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .segment import EPS_MOVE, NO_HIT, segment_hit

__all__ = ["sense", "visible_cells_oracle", "disc_cell_count"]


@njit(cache=True, inline="always")
def _own_test(own_bits: np.ndarray, i: int, r: int, c: int) -> bool:
    return (own_bits[i, r, c >> 3] >> (c & 7)) & 1 == 1


@njit(cache=True)
def sense(
    truth: np.ndarray,
    belief: np.ndarray,
    seen: np.ndarray,
    reach_free: np.ndarray,
    own_bits: np.ndarray,
    own_count: np.ndarray,
    xy: np.ndarray,
    robots: np.ndarray,
    radius: float,
    new_cells: np.ndarray,
) -> tuple[int, int, int]:
    """Scan for the robots ``robots`` of one sub-team and write what they see.

    Parameters
    ----------
    truth
        Ground truth ``int8`` (0 free, 1 occupied).
    belief
        The sub-team's belief ``int8`` (-1 unknown, 0 free, 1 occupied); updated in place.
    seen
        ``uint8`` union of everything any robot ever sensed; updated in place.
    reach_free
        ``bool`` mask of the free cells reachable from the starts (the explored-fraction base).
    own_bits
        ``uint8 [robot, row, col // 8]`` bit set of the cells each robot has sensed itself.
    own_count
        ``int64 [robot]`` number of cells each robot has sensed itself; updated in place.
    xy
        ``float64 [robot, 2]`` positions in cell coordinates.
    robots
        Indices of the robots to scan for.
    radius
        Sensor radius in cells.
    new_cells
        ``int64`` buffer for flat indices of cells that became known in ``belief``; must hold
        every cell of the robots' windows.

    Returns
    -------
    n_new, n_seen_new, n_explored_new
        Cells newly known to this belief, newly in ``seen``, and newly explored reachable free.
    """
    h, w = truth.shape
    r2 = radius * radius
    n_new = 0
    n_seen = 0
    n_expl = 0
    ir = int(np.ceil(radius)) + 1
    for k in range(robots.shape[0]):
        i = robots[k]
        x = xy[i, 0]
        y = xy[i, 1]
        cx = int(np.floor(x))
        cy = int(np.floor(y))
        r_lo = max(0, cy - ir)
        r_hi = min(h - 1, cy + ir)
        c_lo = max(0, cx - ir)
        c_hi = min(w - 1, cx + ir)
        for r in range(r_lo, r_hi + 1):
            ddy = r + 0.5 - y
            for c in range(c_lo, c_hi + 1):
                if _own_test(own_bits, i, r, c):
                    continue
                ddx = c + 0.5 - x
                touching = abs(r - cy) <= 1 and abs(c - cx) <= 1
                if not touching:
                    if ddx * ddx + ddy * ddy > r2:
                        continue
                    if segment_hit(truth, x, y, c + 0.5, r + 0.5, True, EPS_MOVE)[0] != NO_HIT:
                        continue
                own_bits[i, r, c >> 3] |= np.uint8(1 << (c & 7))
                own_count[i] += 1
                if belief[r, c] < 0:
                    belief[r, c] = truth[r, c]
                    new_cells[n_new] = r * w + c
                    n_new += 1
                if seen[r, c] == 0:
                    seen[r, c] = 1
                    n_seen += 1
                    if reach_free[r, c]:
                        n_expl += 1
    return n_new, n_seen, n_expl


def disc_cell_count(radius: float) -> int:
    """An upper bound on the cells one scan of radius ``radius`` (cells) can visit."""
    side = 2 * (int(np.ceil(radius)) + 1) + 1
    return side * side


def visible_cells_oracle(truth: np.ndarray, x: float, y: float, radius: float) -> np.ndarray:
    """Brute-force reference: the boolean mask of cells one scan from ``(x, y)`` senses.

    Tests every cell of the map with its own line of sight; for tests only.
    """
    h, w = truth.shape
    out = np.zeros((h, w), dtype=bool)
    cx, cy = int(np.floor(x)), int(np.floor(y))
    for r in range(h):
        for c in range(w):
            if abs(r - cy) <= 1 and abs(c - cx) <= 1:
                out[r, c] = True
                continue
            if (c + 0.5 - x) ** 2 + (r + 0.5 - y) ** 2 > radius * radius:
                continue
            out[r, c] = segment_hit(truth, x, y, c + 0.5, r + 0.5, True, EPS_MOVE)[0] == NO_HIT
    return out
