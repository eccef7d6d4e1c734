"""The scan of :mod:`troopers.sensing` as it was before the shadow filter (a test oracle only).

A verbatim copy of the previous scan (row by row over the disc, cells sensed before skipped, hidden
cells rejected through a per-robot blocker cache), kept so that tests can check that the new kernel
gives bit-identical results: the same beliefs, sets, counts and the same order of new cells. The
exact tests of one cell (:func:`~troopers.sensing._wall_in_sight` and its helpers) are the
module's own: both scans call them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from troopers.segment import EPS_MOVE, crosses_inside, sight_blocker
from troopers.sensing import FACE_INSET, _exposed_faces, _line_hidden, _wall_in_sight


@njit(cache=True)
def _wall_hidden_by(truth: np.ndarray, x: float, y: float, r: int, c: int, b0: int, b1: int, b2: int) -> bool:
    """Every line of sight :func:`_wall_in_sight` would trace to the obstacle ``[r, c]`` is
    blocked by one of the obstacles ``b0``, ``b1``, ``b2`` (a sufficient test, by
    :func:`crosses_inside`; -1: no candidate)."""
    if b0 < 0 and b1 < 0 and b2 < 0:
        return False
    w = truth.shape[1]
    left, right, below, above = _exposed_faces(truth, x, y, r, c)
    return (_line_hidden(x, y, c + 0.5, r + 0.5, w, b0, b1, b2)
            and (not left or _line_hidden(x, y, c + FACE_INSET, r + 0.5, w, b0, b1, b2))
            and (not right or _line_hidden(x, y, c + 1 - FACE_INSET, r + 0.5, w, b0, b1, b2))
            and (not below or _line_hidden(x, y, c + 0.5, r + FACE_INSET, w, b0, b1, b2))
            and (not above or _line_hidden(x, y, c + 0.5, r + 1 - FACE_INSET, w, b0, b1, b2)))


@njit(cache=True)
def sense_before(
    truth: np.ndarray,
    belief: np.ndarray,
    seen: np.ndarray,
    reach_free: np.ndarray,
    own_bits: np.ndarray,
    own_count: np.ndarray,
    blockers: np.ndarray,
    xy: np.ndarray,
    robots: np.ndarray,
    radius: float,
    new_cells: np.ndarray,
) -> tuple[int, int, int]:
    """The previous :func:`troopers.sensing.sense`, with its per-robot blocker cache ``blockers``
    (``int32 [robot, P, P]``, :func:`blocker_cache_before`: the obstacle that last hid each cell,
    a hint only); every other argument and the result as there."""
    h, w = truth.shape
    r2 = radius * radius
    n_new = 0
    n_seen = 0
    n_expl = 0
    ir = int(math.ceil(radius)) + 1
    pm = blockers.shape[1] - 1
    col_blocker = np.empty(2 * ir + 1, dtype=np.int64)
    for k in range(robots.shape[0]):
        i = robots[k]
        x = xy[i, 0]
        y = xy[i, 1]
        cx = int(math.floor(x))
        cy = int(math.floor(y))
        # a robot in a blocking cell (never the case in a simulation) sees only the 8 touching ones
        start_free = 0 <= cx < w and 0 <= cy < h and truth[cy, cx] == 0
        # obstacle cells that blocked recent lines of sight to free cells: the last one, and per
        # column the last one of an earlier row; a line passing well inside one is blocked
        # (crosses_inside), with no traversal needed
        last_blocker = np.int64(-1)  # (typed: a literal would compile _wall_hidden_by twice)
        col_blocker[:] = -1
        for r in range(max(0, cy - ir), min(h - 1, cy + ir) + 1):
            ddy = r + 0.5 - y
            ddy2 = ddy * ddy
            rest = r2 - ddy2
            c_lo, c_hi = 1, 0
            if rest >= 0.0:  # the disc's span of cell centres on this row
                half = math.sqrt(rest)
                c_lo = max(0, int(math.ceil(x - 0.5 - half)))
                c_hi = min(w - 1, int(math.floor(x - 0.5 + half)))
            near_row = abs(r - cy) <= 1
            if near_row:  # the cells touching the robot's own are always in
                c_lo = min(c_lo, max(0, cx - 1))
                c_hi = max(c_hi, min(w - 1, cx + 1))
            bits = own_bits[i, r]
            c = c_lo
            while c <= c_hi:
                byte = bits[c >> 3]
                if byte == 0xFF:  # the rest of these 8 cells were all sensed already
                    c = (c | 7) + 1
                    continue
                if (byte >> (c & 7)) & 1:
                    c += 1
                    continue
                if not near_row or abs(c - cx) > 1:
                    if (c + 0.5 - x) ** 2 + ddy2 > r2 or not start_free:
                        c += 1
                        continue
                    cached = blockers[i, r & pm, c & pm]
                    if truth[r, c] != 0:
                        # inside a wall when all four side neighbours are occupied (an index
                        # clamped at the map's edge reads [r, c] itself: no free cell there)
                        if (truth[r, max(c - 1, 0)] != 0 and truth[r, min(c + 1, w - 1)] != 0
                                and truth[max(r - 1, 0), c] != 0 and truth[min(r + 1, h - 1), c] != 0):
                            visible = False
                        elif _wall_hidden_by(truth, x, y, r, c, np.int64(cached), last_blocker, col_blocker[c - cx + ir]):
                            visible = False
                        else:
                            b = _wall_in_sight(truth, x, y, cx, cy, r, c)
                            visible = b == -1
                            if b >= 0:
                                blockers[i, r & pm, c & pm] = b
                    else:
                        tx = c + 0.5
                        ty = r + 0.5
                        j = c - cx + ir
                        b = col_blocker[j]
                        if cached >= 0 and crosses_inside(x, y, tx, ty, cached % w, cached // w):
                            visible = False  # what hid the cell at the last scan still does
                            last_blocker = cached
                            col_blocker[j] = cached
                        elif last_blocker >= 0 and crosses_inside(x, y, tx, ty, last_blocker % w, last_blocker // w):
                            visible = False
                            col_blocker[j] = last_blocker
                            blockers[i, r & pm, c & pm] = last_blocker
                        elif b >= 0 and crosses_inside(x, y, tx, ty, b % w, b // w):
                            visible = False
                            last_blocker = b
                            blockers[i, r & pm, c & pm] = b
                        else:
                            b = sight_blocker(truth, x, y, cx, cy, tx, ty, c, r, EPS_MOVE)
                            visible = b == -1
                            if b >= 0:
                                last_blocker = b
                                col_blocker[j] = b
                                blockers[i, r & pm, c & pm] = b
                    if not visible:
                        c += 1
                        continue
                bits[c >> 3] |= np.uint8(1 << (c & 7))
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
                c += 1
    return n_new, n_seen, n_expl


def blocker_cache_before(n_robots, radius, shape=None):
    side = 2 * (int(np.ceil(radius)) + 1) + 1
    if shape is not None:
        side = min(side, max(shape))
    p = 1 << (side - 1).bit_length()
    return np.full((n_robots, p, p), -1, dtype=np.int32)
