"""Shared machinery of planned robots: frontier targets, shortest paths to them, when to replan.

A planned robot travels along a shortest path to a frontier target and replans only when it has
no target, its target stops being a frontier, or it has reached the end of its path; so it never
waits on a frontier (DESIGN section 2). The paper's leaders (Renzaglia & Martinelli 2010, section
III-A) and the ``nearest`` baseline take the closest frontier cell; ``random`` and ``utility``
choose among frontier *targets*, one representative cell per piece of frontier
(:func:`frontier_targets`), by overriding :meth:`FrontierChaser.choose`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from ..belief import BeliefMap
from ..view import BeliefView
from .base import Action

if TYPE_CHECKING:
    from ..view import Route, TeamView

__all__ = ["FrontierChaser", "PlannedTeam", "frontier_targets", "nearest_plan"]

Choice = tuple[int, "Route | None"]


@njit(cache=True)
def _find(parent: np.ndarray, k: int) -> int:
    while parent[k] != k:
        parent[k] = parent[parent[k]]  # path halving
        k = parent[k]
    return k


@njit(cache=True)
def _union_roots(parent: np.ndarray, a: int, b: int) -> None:
    a = _find(parent, a)
    b = _find(parent, b)
    if a != b:
        parent[max(a, b)] = min(a, b)


@njit(cache=True)
def _frontier_targets(cells: np.ndarray, h: int, w: int, spacing: int) -> np.ndarray:
    n = cells.shape[0]
    fr_list = np.sort(cells)
    parent = np.arange(n)
    up = 0  # position of the first cell at or after the row above's left neighbour (moves forward only)
    for k in range(n):  # union with the frontier neighbours ahead: right, and the row above
        u = fr_list[k]
        c = u % w
        if k + 1 < n and c + 1 < w and fr_list[k + 1] == u + 1:
            _union_roots(parent, k, k + 1)
        while up < n and fr_list[up] < u + w - 1:
            up += 1
        for j in range(up, min(up + 3, n)):
            dc = fr_list[j] - (u + w)
            if dc > 1:
                break
            if 0 <= c + dc < w:
                _union_roots(parent, k, j)
    bw = (w + spacing - 1) // spacing
    bh = (h + spacing - 1) // spacing
    key = np.empty(n, dtype=np.int64)
    for k in range(n):
        r = fr_list[k] // w
        c = fr_list[k] % w
        key[k] = _find(parent, k) * (bw * bh) + (r // spacing) * bw + c // spacing
    order = np.argsort(key, kind="mergesort")
    out = np.empty(n, dtype=np.int64)
    m = 0
    lo = 0
    while lo < n:
        hi = lo
        sr = 0.0
        sc = 0.0
        while hi < n and key[order[hi]] == key[order[lo]]:
            sr += fr_list[order[hi]] // w
            sc += fr_list[order[hi]] % w
            hi += 1
        sr /= hi - lo
        sc /= hi - lo
        best = -1
        best_d = np.inf
        for j in range(lo, hi):  # the member closest to the piece's centroid (ties: lowest cell)
            v = fr_list[order[j]]
            d = (v // w - sr) ** 2 + (v % w - sc) ** 2
            if d < best_d or (d == best_d and v < best):
                best = v
                best_d = d
        out[m] = best
        m += 1
        lo = hi
    return np.sort(out[:m])


def frontier_targets(belief: "BeliefView | BeliefMap", spacing: int) -> np.ndarray:
    """Frontier targets: one representative cell per piece of frontier (flat indices, sorted).

    The frontier cells are split into their 8-connected components, and each component into the
    squares of a fixed grid of ``spacing`` cells; a piece's representative is its cell closest
    to the piece's centroid. The cost is that of sorting the frontier list, whatever the map's
    size, and the targets do not depend on the order of that list.

    Examples
    --------
    >>> b = BeliefMap((3, 8))
    >>> b.known[1, :] = 0
    >>> b.mark_changed(np.arange(8, 16))
    >>> (frontier_targets(b, 4) - 8).tolist()  # one row of frontier, two squares of 4 cells
    [1, 5]
    """
    h, w = belief.shape
    return _frontier_targets(np.asarray(belief.frontier_cells() if isinstance(belief, BeliefView)
                                        else belief.frontier_flat()), h, w, max(1, int(spacing)))


def nearest_plan(view: "TeamView", robot: int) -> Choice:
    """The closest frontier cell of ``robot`` by path length and the route to it (Yamauchi
    1998; the paper's leader): ``(-1, None)`` when its map has no reachable frontier."""
    route = view.planning.closest_frontier(robot)
    return (-1, None) if route is None else (route.target, route)


class FrontierChaser:
    """Per-robot frontier targets and the decision of when to replan.

    :meth:`choose` picks the new targets; here every robot takes its nearest frontier cell.
    """

    def __init__(self, n_robots: int):
        self.target = np.full(n_robots, -1, dtype=np.int64)

    def forget(self, robots: np.ndarray) -> None:
        """Drop the targets of ``robots`` (their next update replans)."""
        self.target[robots] = -1

    def update(self, view: "TeamView", robots: np.ndarray) -> tuple[dict[int, "Route | np.ndarray"], np.ndarray]:
        """Replan where needed for ``robots``; return new routes and the idle mask."""
        idle = np.zeros(view.n_robots, dtype=bool)
        paths: dict[int, "Route | np.ndarray"] = {}
        need = robots[self._needs_plan(view, robots)]
        self.target[need] = -1
        for i, (target, route) in self.choose(view, need).items():
            self.target[i] = target
            if target < 0 or route is None:
                idle[i] = True
                paths[i] = np.empty((0, 2))
            else:
                paths[i] = route
        return paths, idle

    def choose(self, view: "TeamView", robots: np.ndarray) -> dict[int, Choice]:
        """New ``(target, route)`` for each of ``robots`` (which have no target now); target -1
        means: no reachable frontier. Other robots keep ``self.target``."""
        routes = view.planning.closest_frontiers(robots)
        return {i: (-1, None) if r is None else (r.target, r) for i, r in routes.items()}

    def _needs_plan(self, view: "TeamView", robots: np.ndarray) -> np.ndarray:
        tgt = self.target[robots]
        w = view.shape[1]
        still = np.zeros(len(robots), dtype=bool)
        has = tgt >= 0
        team = view.team
        for t in np.unique(team[robots[has]]):
            sel = has & (team[robots] == t)
            still[sel] = view.belief(int(t)).is_frontier(tgt[sel] // w, tgt[sel] % w)
        return ~still | (view.path_remaining[robots] == 0)


class PlannedTeam:
    """A strategy in which every active robot travels to the targets of one chaser."""

    name = "planned"

    def chaser(self, view: "TeamView", rng: np.random.Generator) -> FrontierChaser:
        """The chaser of a new episode."""
        return FrontierChaser(view.n_robots)

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        self._chaser = self.chaser(view, rng)

    def act(self, view: "TeamView") -> Action:
        follow = view.active.copy()
        paths, idle = self._chaser.update(view, np.flatnonzero(follow))
        return Action(follow=follow & ~idle, paths=paths, idle=idle)
