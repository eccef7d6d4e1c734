"""Rewards: newly explored area [m^2] in the step, shared or per agent, less a penalty.

``shared``
    Every agent gets the area of the cells (free or occupied) that became known to the team in
    the step: the growth of the union of all sub-team maps (the simulator's ``n_seen``), times
    the cell area.
``individual``
    Each cell that became known to a sub-team's map in the step is credited to the active
    robots of that sub-team whose sensor disc contains it (centre within the sensor range plus
    half a cell, or one of the 8 cells touching the robot's own; in a voxel scene the ball and
    the 26 voxels), in equal parts. With one
    sub-team (the default unlimited ``comm_range``) the individual rewards add up to the shared
    reward; with several, a cell new to two sub-teams' maps is credited in each.

Either way an agent loses ``collision_penalty`` in every step its move was blocked: a wall
contact (the simulator's ``contacts``), or, for velocity commands, the guard stopping it short of
a cell its map does not know free (a commanded velocity component that the move set to zero).

The individual credit takes a snapshot of each robot's sensor window before the step and
compares it after, so it costs the windows' cells per step, not the map's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["AreaCredit", "snapshot_windows", "credit_new_cells"]


@njit(cache=True, inline="always")
def _row(shape: np.ndarray, origin: np.ndarray, i: int, q: int, side: int, idx: np.ndarray) -> int:
    """The flat index of the first cell (last axis 0) of row ``q`` of robot ``i``'s window (its
    leading axes, row-major, in ``idx``), or -1 when the row lies outside the map."""
    d = shape.shape[0]
    rest = q
    for a in range(d - 2, -1, -1):
        idx[a] = origin[i, a] + rest % side
        rest //= side
        if idx[a] < 0 or idx[a] >= shape[a]:
            return -1
    base = 0
    for a in range(d - 1):
        base = base * shape[a] + idx[a]
    return base * shape[d - 1]


@njit(cache=True)
def snapshot_windows(known: np.ndarray, shape: np.ndarray, xy: np.ndarray, robots: np.ndarray, half: int,
                     before: np.ndarray, origin: np.ndarray) -> None:
    """Copy the window of side ``2 half + 1`` (a square, or a cube in a voxel scene) of the flat
    map ``known`` (of ``shape``, row-major) around each of ``robots`` into ``before[robot]``
    (flat, row-major; outside the map: 1, known) and its lowest corner into ``origin[robot]``
    (per axis of ``shape``; ``xy`` is ``x`` first, so axis ``a`` reads column ``d - 1 - a``)."""
    d = shape.shape[0]
    side = 2 * half + 1
    w = shape[d - 1]
    idx = np.empty(d, dtype=np.int64)
    for k in range(robots.shape[0]):
        i = robots[k]
        for a in range(d):
            origin[i, a] = int(math.floor(xy[i, d - 1 - a])) - half
        c0 = origin[i, d - 1]
        lo = min(max(0, -c0), side)  # the part of a row inside the map along the last axis
        hi = max(min(side, w - c0), lo)
        for q in range(before.shape[1] // side):
            base = _row(shape, origin, i, q, side, idx)
            row = before[i, q * side: (q + 1) * side]
            if base < 0:
                row[:] = 1
                continue
            row[:lo] = 1
            row[hi:] = 1
            row[lo:hi] = known[base + c0 + lo: base + c0 + hi]


@njit(cache=True)
def credit_new_cells(known: np.ndarray, shape: np.ndarray, xy: np.ndarray, robots: np.ndarray, before: np.ndarray,
                     origin: np.ndarray, half: int, radius: float, claims: np.ndarray, credit: np.ndarray) -> None:
    """Add to ``credit[robot]`` its share of the cells of the flat map ``known`` that were
    unknown in its window ``before`` and lie in its sensor disc (ball) now
    (:mod:`troopers.env.reward`); ``robots`` share the map. ``claims`` (``int32``, flat,
    map-sized) is all zero before and after."""
    d = shape.shape[0]
    side = 2 * half + 1
    w = shape[d - 1]
    r2 = (radius + 0.5) ** 2
    cells = np.empty(robots.shape[0] * before.shape[1], dtype=np.int64)
    owner = np.empty(cells.shape[0], dtype=np.int64)
    idx = np.empty(d, dtype=np.int64)
    n = 0
    for k in range(robots.shape[0]):  # the claims: each new cell in a robot's disc
        i = robots[k]
        x = xy[i, 0]
        cx = int(math.floor(x))
        c0 = origin[i, d - 1]
        lo = min(max(0, -c0), side)
        hi = max(min(side, w - c0), lo)
        for q in range(before.shape[1] // side):
            base = _row(shape, origin, i, q, side, idx)
            if base < 0:
                continue
            lead = 0.0  # the row's distance along the leading axes (y, and z in space), squared
            near = True  # the row touches the robot's own cell along them
            for a in range(d - 2, -1, -1):
                p = xy[i, d - 1 - a]
                delta = idx[a] + 0.5 - p
                lead += delta * delta
                near = near and abs(idx[a] - int(math.floor(p))) <= 1
            for b in range(lo, hi):
                c = c0 + b
                if before[i, q * side + b] >= 0 or known[base + c] < 0:
                    continue
                dx = c + 0.5 - x
                if dx * dx + lead > r2 and (not near or abs(c - cx) > 1):
                    continue
                claims[base + c] += 1
                cells[n] = base + c
                owner[n] = i
                n += 1
    for m in range(n):  # each claim's share
        credit[owner[m]] += 1.0 / claims[cells[m]]
    for m in range(n):
        claims[cells[m]] = 0


class AreaCredit:
    """The per-robot credit of newly known cells of one simulation (``individual`` rewards).

    Parameters
    ----------
    shape
        The map's ``(rows, cols)``.
    n_robots
        Team size.
    radius
        Sensor radius [cells].
    move
        The farthest a robot moves in one step [cells].
    """

    def __init__(self, shape: tuple[int, ...], n_robots: int, radius: float, move: float):
        self.half = self.window_half(shape, radius, move)
        side = 2 * self.half + 1
        self.radius = float(radius)
        self.shape = np.array(shape, dtype=np.int64)
        self.before = np.ones((n_robots, side ** len(shape)), dtype=np.int8)
        self.origin = np.zeros((n_robots, len(shape)), dtype=np.int64)
        self.claims = np.zeros(int(np.prod(shape)), dtype=np.int32)
        self._had = np.zeros(n_robots, dtype=bool)

    @staticmethod
    def window_half(shape: tuple[int, ...], radius: float, move: float) -> int:
        """Half the side of a robot's window [cells]: its sensor disc after its longest move,
        at most the map's larger side (a window that wide covers the whole map from any cell)."""
        return min(int(math.ceil(radius + 0.5 + move)) + 2, max(shape))

    def before_step(self, beliefs: list, team_of: np.ndarray, xy: np.ndarray, active: np.ndarray) -> None:
        """Take the windows of the active robots (call just before the simulator's step)."""
        self._had = active.copy()
        for team, belief in enumerate(beliefs):
            robots = np.flatnonzero(active & (team_of == team))
            if len(robots):
                snapshot_windows(belief.known.reshape(-1), self.shape, xy, robots, self.half, self.before, self.origin)

    def after_step(self, beliefs: list, team_of: np.ndarray, xy: np.ndarray, active: np.ndarray) -> np.ndarray:
        """The cells credited to each robot in the step (``float64 (n,)``)."""
        credit = np.zeros(len(active))
        live = active & self._had
        for team, belief in enumerate(beliefs):
            robots = np.flatnonzero(live & (team_of == team))
            if len(robots):
                credit_new_cells(belief.known.reshape(-1), self.shape, xy, robots, self.before, self.origin, self.half,
                                 self.radius, self.claims, credit)
        return credit
