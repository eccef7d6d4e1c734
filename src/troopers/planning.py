"""Geodesic search to the nearest frontier, and path shortening by line of sight.

The leader of Renzaglia & Martinelli (2010, section III-A) drives to its closest frontier cell by
path length along a shortest collision-free path; the paper searches a visibility graph with
Dijkstra. Here Dijkstra runs on the 8-connected grid of known-free cells (diagonal steps only
where both side cells are known free, so paths never cut a corner), stops at the first frontier
cell it settles, and the cell path is then shortened by line of sight with the exact segment test
of :mod:`troopers.segment`. That gives the same path up to grid error at a cost that grows with the
area searched, not with the map. All buffers are allocated once per planner and reused; a search
stamp marks which entries belong to the current search, so nothing is cleared between searches.

References
----------
E. W. Dijkstra, "A note on two problems in connexion with graphs", 1959.
B. Yamauchi, "Frontier-based exploration using multiple robots", Agents 1998.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .segment import EPS_PLAN, segment_free

__all__ = ["Planner"]

_SQRT2 = math.sqrt(2.0)
_DR = np.array([0, 0, 1, -1, 1, 1, -1, -1], dtype=np.int64)
_DC = np.array([1, -1, 0, 0, 1, -1, 1, -1], dtype=np.int64)


@njit(cache=True, inline="always")
def _sift_up(heap: np.ndarray, hpos: np.ndarray, dist: np.ndarray, k: int) -> None:
    v = heap[k]
    dv = dist[v]
    while k > 0:
        p = (k - 1) >> 1
        u = heap[p]
        if dist[u] <= dv:
            break
        heap[k] = u
        hpos[u] = k
        k = p
    heap[k] = v
    hpos[v] = k


@njit(cache=True, inline="always")
def _pop(heap: np.ndarray, hpos: np.ndarray, dist: np.ndarray, n: int) -> int:
    top = heap[0]
    hpos[top] = -1
    n -= 1
    if n > 0:
        v = heap[n]
        dv = dist[v]
        k = 0
        while True:
            child = 2 * k + 1
            if child >= n:
                break
            if child + 1 < n and dist[heap[child + 1]] < dist[heap[child]]:
                child += 1
            if dist[heap[child]] >= dv:
                break
            heap[k] = heap[child]
            hpos[heap[k]] = k
            k = child
        heap[k] = v
        hpos[v] = k
    return top


@njit(cache=True)
def _dijkstra(
    known: np.ndarray,
    fr_idx: np.ndarray,
    starts: np.ndarray,
    stop_at_frontier: bool,
    dist: np.ndarray,
    parent: np.ndarray,
    stamp: np.ndarray,
    sid: int,
    heap: np.ndarray,
    hpos: np.ndarray,
    dr: np.ndarray,
    dc: np.ndarray,
) -> int:
    h, w = known.shape
    n = 0
    for s in starts:
        if stamp[s] == sid:
            continue
        stamp[s] = sid
        dist[s] = 0.0
        parent[s] = -1
        heap[n] = s
        hpos[s] = n
        n += 1
    while n > 0:
        u = _pop(heap, hpos, dist, n)
        n -= 1
        r = u // w
        c = u % w
        if stop_at_frontier and fr_idx[r, c] >= 0:
            return u
        du = dist[u]
        for k in range(8):
            rr = r + dr[k]
            cc = c + dc[k]
            if rr < 0 or rr >= h or cc < 0 or cc >= w or known[rr, cc] != 0:
                continue
            if k >= 4:
                if known[r, cc] != 0 or known[rr, c] != 0:
                    continue
                nd = du + _SQRT2
            else:
                nd = du + 1.0
            v = rr * w + cc
            if stamp[v] != sid:
                stamp[v] = sid
                dist[v] = nd
                parent[v] = u
                heap[n] = v
                hpos[v] = n
                n += 1
                _sift_up(heap, hpos, dist, n - 1)
            elif hpos[v] >= 0 and nd < dist[v]:
                dist[v] = nd
                parent[v] = u
                _sift_up(heap, hpos, dist, hpos[v])
    return -1


@njit(cache=True)
def _trace(parent: np.ndarray, target: int) -> np.ndarray:
    n = 0
    v = target
    while v >= 0:
        n += 1
        v = parent[v]
    out = np.empty(n, dtype=np.int64)
    v = target
    for k in range(n - 1, -1, -1):
        out[k] = v
        v = parent[v]
    return out


@njit(cache=True)
def _visible(known: np.ndarray, x: float, y: float, cell: int) -> bool:
    w = known.shape[1]
    return segment_free(known, x, y, cell % w + 0.5, cell // w + 0.5, EPS_PLAN)


@njit(cache=True)
def shorten(known: np.ndarray, x0: float, y0: float, cells: np.ndarray) -> np.ndarray:
    """Greedy line-of-sight shortening of a cell path starting at point ``(x0, y0)``.

    Returns ``(k, 2)`` way points (cell centres, in cell coordinates) such that every segment,
    from the start point on, passes only through known-free cells; the last is the path's end.
    """
    w = known.shape[1]
    m = cells.shape[0]
    out = np.empty((m, 2), dtype=np.float64)
    k = 0
    ax, ay = x0, y0
    i = -1
    while i < m - 1:
        lo = i + 1
        hi = m
        step = 1
        while lo < m - 1:
            cand = min(lo + step, m - 1)
            if _visible(known, ax, ay, cells[cand]):
                lo = cand
                step *= 2
            else:
                hi = cand
                break
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if _visible(known, ax, ay, cells[mid]):
                lo = mid
            else:
                hi = mid
        ax = cells[lo] % w + 0.5
        ay = cells[lo] // w + 0.5
        out[k, 0] = ax
        out[k, 1] = ay
        k += 1
        i = lo
    return out[:k].copy()


class Planner:
    """Dijkstra to the nearest frontier on reused buffers (one planner serves a whole team).

    Parameters
    ----------
    shape
        ``(rows, cols)`` of the maps it will search.
    """

    def __init__(self, shape: tuple[int, int]):
        n = shape[0] * shape[1]
        self.shape = shape
        self._dist = np.empty(n, dtype=np.float64)
        self._parent = np.empty(n, dtype=np.int32)
        self._stamp = np.zeros(n, dtype=np.int32)
        self._heap = np.empty(n, dtype=np.int32)
        self._hpos = np.empty(n, dtype=np.int32)
        self._sid = 0

    def _search(self, known: np.ndarray, fr_idx: np.ndarray, starts: np.ndarray, stop: bool) -> int:
        self._sid += 1
        if self._sid >= np.iinfo(np.int32).max:
            self._stamp[:] = 0
            self._sid = 1
        return int(
            _dijkstra(known, fr_idx, starts, stop, self._dist, self._parent, self._stamp, self._sid,
                      self._heap, self._hpos, _DR, _DC)
        )

    def nearest_frontier(self, known: np.ndarray, fr_idx: np.ndarray, start_rc: tuple[int, int]) -> int:
        """Flat index of the frontier cell closest by path length from ``start_rc``, or -1."""
        return self._search(known, fr_idx, np.array([start_rc[0] * self.shape[1] + start_rc[1]]), True)

    def any_reachable_frontier(self, known: np.ndarray, fr_idx: np.ndarray, cells_rc: np.ndarray) -> bool:
        """True when some frontier cell can be reached from any of the cells ``cells_rc (n, 2)``."""
        starts = np.asarray(cells_rc[:, 0] * self.shape[1] + cells_rc[:, 1], dtype=np.int64)
        return self._search(known, fr_idx, starts, True) >= 0

    def path_to(self, target: int) -> np.ndarray:
        """Flat cell indices from the last search's start to ``target`` (inclusive)."""
        return _trace(self._parent, target)

    def distance_to(self, target: int) -> float:
        """Path length in cells from the last search's start to a settled ``target``."""
        return float(self._dist[target])

    def plan(
        self, known: np.ndarray, fr_idx: np.ndarray, xy: tuple[float, float]
    ) -> tuple[int, np.ndarray | None]:
        """Nearest frontier from the point ``xy`` (cell coordinates) and the shortened path to it.

        Returns ``(target, waypoints)``; ``(-1, None)`` when no frontier is reachable.
        """
        x, y = xy
        target = self.nearest_frontier(known, fr_idx, (int(math.floor(y)), int(math.floor(x))))
        if target < 0:
            return -1, None
        return target, shorten(known, x, y, self.path_to(target))

    def distances(self, known: np.ndarray, start_rc: tuple[int, int]) -> np.ndarray:
        """Full Dijkstra reference: path lengths (cells) to every cell, ``inf`` where unreached."""
        no_frontier = np.full(known.shape, -1, dtype=np.int32)
        self._search(known, no_frontier, np.array([start_rc[0] * self.shape[1] + start_rc[1]]), False)
        out = np.where(self._stamp == self._sid, self._dist, np.inf)
        return out.reshape(self.shape)
