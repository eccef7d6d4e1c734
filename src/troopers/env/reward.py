"""Rewards: newly explored area [m^2] in the step, shared or per agent, less a penalty.

``shared``
    Every agent gets the area of the cells (free or occupied) that became known to the team in
    the step: the growth of the union of all sub-team maps (the simulator's ``n_seen``), times
    the cell area.
``individual``
    Each cell that became known to a sub-team's map in the step is credited to the active
    robots of that sub-team whose sensor disc contains it (centre within the sensor range plus
    half a cell, or one of the 8 cells touching the robot's own), in equal parts. With one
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


@njit(cache=True)
def snapshot_windows(known: np.ndarray, xy: np.ndarray, robots: np.ndarray, half: int, before: np.ndarray,
                     origin: np.ndarray) -> None:
    """Copy the ``(2 half + 1)^2`` window of ``known`` around each of ``robots`` into
    ``before[robot]`` (outside the map: 1, known) and its lower-left cell into ``origin[robot]``."""
    h, w = known.shape
    side = 2 * half + 1
    for k in range(robots.shape[0]):
        i = robots[k]
        r0 = int(math.floor(xy[i, 1])) - half
        c0 = int(math.floor(xy[i, 0])) - half
        origin[i, 0] = r0
        origin[i, 1] = c0
        for a in range(side):
            r = r0 + a
            for b in range(side):
                c = c0 + b
                before[i, a, b] = known[r, c] if 0 <= r < h and 0 <= c < w else 1


@njit(cache=True)
def credit_new_cells(known: np.ndarray, xy: np.ndarray, robots: np.ndarray, before: np.ndarray,
                     origin: np.ndarray, radius: float, claims: np.ndarray, credit: np.ndarray) -> None:
    """Add to ``credit[robot]`` its share of the cells of ``known`` that were unknown in its
    window ``before`` and lie in its sensor disc now (:mod:`troopers.env.reward`); ``robots``
    share the map ``known``. ``claims`` (``int32``, map-sized) is all zero before and after."""
    h, w = known.shape
    side = before.shape[1]
    r2 = (radius + 0.5) ** 2
    cells = np.empty(robots.shape[0] * side * side, dtype=np.int64)
    owner = np.empty(cells.shape[0], dtype=np.int64)
    n = 0
    for k in range(robots.shape[0]):  # the claims: each new cell in a robot's disc
        i = robots[k]
        x = xy[i, 0]
        y = xy[i, 1]
        cx = int(math.floor(x))
        cy = int(math.floor(y))
        for a in range(side):
            r = origin[i, 0] + a
            if r < 0 or r >= h:
                continue
            dy = r + 0.5 - y
            for b in range(side):
                c = origin[i, 1] + b
                if c < 0 or c >= w or before[i, a, b] >= 0 or known[r, c] < 0:
                    continue
                dx = c + 0.5 - x
                if dx * dx + dy * dy > r2 and (abs(r - cy) > 1 or abs(c - cx) > 1):
                    continue
                claims[r, c] += 1
                cells[n] = r * w + c
                owner[n] = i
                n += 1
    for m in range(n):  # each claim's share
        credit[owner[m]] += 1.0 / claims[cells[m] // w, cells[m] % w]
    for m in range(n):
        claims[cells[m] // w, cells[m] % w] = 0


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

    def __init__(self, shape: tuple[int, int], n_robots: int, radius: float, move: float):
        self.half = self.window_half(shape, radius, move)
        side = 2 * self.half + 1
        self.radius = float(radius)
        self.before = np.ones((n_robots, side, side), dtype=np.int8)
        self.origin = np.zeros((n_robots, 2), dtype=np.int64)
        self.claims = np.zeros(shape, dtype=np.int32)
        self._had = np.zeros(n_robots, dtype=bool)

    @staticmethod
    def window_half(shape: tuple[int, int], radius: float, move: float) -> int:
        """Half the side of a robot's window [cells]: its sensor disc after its longest move,
        at most the map's larger side (a window that wide covers the whole map from any cell)."""
        return min(int(math.ceil(radius + 0.5 + move)) + 2, max(shape))

    def before_step(self, beliefs: list, team_of: np.ndarray, xy: np.ndarray, active: np.ndarray) -> None:
        """Take the windows of the active robots (call just before the simulator's step)."""
        self._had = active.copy()
        for team, belief in enumerate(beliefs):
            robots = np.flatnonzero(active & (team_of == team))
            if len(robots):
                snapshot_windows(belief.known, xy, robots, self.half, self.before, self.origin)

    def after_step(self, beliefs: list, team_of: np.ndarray, xy: np.ndarray, active: np.ndarray) -> np.ndarray:
        """The cells credited to each robot in the step (``float64 (n,)``)."""
        credit = np.zeros(len(active))
        live = active & self._had
        for team, belief in enumerate(beliefs):
            robots = np.flatnonzero(live & (team_of == team))
            if len(robots):
                credit_new_cells(belief.known, xy, robots, self.before, self.origin, self.radius, self.claims, credit)
        return credit
