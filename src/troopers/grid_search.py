"""Searches on the 8-connected grid of a map's known-free cells, and path shortening.

The building blocks of :mod:`troopers.planning`: steps between known-free cells (diagonal ones
only where both side cells are known free, so paths never cut a corner), Dijkstra on a bucket
queue (Dial 1969), A* on a ring of buckets, the trace of a search's parents, and the shortening
of a cell path by line of sight with the exact segment test of :mod:`troopers.segment`.

References
----------
E. W. Dijkstra, "A note on two problems in connexion with graphs", 1959.
R. B. Dial, "Algorithm 360: shortest-path forest with topological ordering", CACM 1969.
P. E. Hart, N. J. Nilsson, B. Raphael, "A formal basis for the heuristic determination of
minimum cost paths", 1968.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bitmap import bit
from .segment import EPS_PLAN, segment_free

__all__ = ["shorten"]

_SQRT2 = math.sqrt(2.0)
_UNBOUNDED = 1 << 62  # a search budget that never runs out (passed as np.int64: a literal compiles anew)


@njit(cache=True)
def _neighbours(kf: np.ndarray, u: int, r: int, c: int, h: int, w: int, cand: np.ndarray) -> tuple[int, int]:
    """Write the known-free 8-neighbours of the flat cell ``u`` (row ``r``, column ``c``) of the
    flat map ``kf`` into ``cand``: right, left, down, up, then the diagonals (+1, +1), (+1, -1),
    (-1, +1), (-1, -1), a diagonal only where both side cells are known free. Returns how many,
    and how many of them are straight steps (the first ones)."""
    f_r = c + 1 < w and kf[u + 1] == 0
    f_l = c > 0 and kf[u - 1] == 0
    f_d = r + 1 < h and kf[u + w] == 0
    f_u = r > 0 and kf[u - w] == 0
    m = 0
    if f_r:
        cand[m] = u + 1
        m += 1
    if f_l:
        cand[m] = u - 1
        m += 1
    if f_d:
        cand[m] = u + w
        m += 1
    if f_u:
        cand[m] = u - w
        m += 1
    m_straight = m
    if f_d and f_r and kf[u + w + 1] == 0:
        cand[m] = u + w + 1
        m += 1
    if f_d and f_l and kf[u + w - 1] == 0:
        cand[m] = u + w - 1
        m += 1
    if f_u and f_r and kf[u - w + 1] == 0:
        cand[m] = u - w + 1
        m += 1
    if f_u and f_l and kf[u - w - 1] == 0:
        cand[m] = u - w - 1
        m += 1
    return m, m_straight


@njit(cache=True)
def _dijkstra(
    known: np.ndarray,
    goal: np.ndarray,
    starts: np.ndarray,
    stop_at_frontier: bool,
    dist: np.ndarray,
    parent: np.ndarray,
    state: np.ndarray,
    base: int,
    queue: np.ndarray,
    max_dist: float = np.inf,
) -> int:
    """:func:`_search_cells` for one goal (``stop_at_frontier``) or none, without the count of
    settled cells."""
    return _search_cells(known, goal, starts, np.int64(1 if stop_at_frontier else 0), dist, parent, state, base, queue,
                         max_dist, np.int64(_UNBOUNDED))[0]


@njit(cache=True)
def _search_cells(
    known: np.ndarray,
    goal: np.ndarray,
    starts: np.ndarray,
    goals: int,
    dist: np.ndarray,
    parent: np.ndarray,
    state: np.ndarray,
    base: int,
    queue: np.ndarray,
    max_dist: float,
    budget: int,
) -> tuple[int, int]:
    """Dijkstra from the flat cells ``starts`` over the 8-connected known-free cells of ``known``;
    returns ``(result, cells settled)``.

    A *goal* is a cell whose bit is set in the bitmap ``goal`` (:mod:`troopers.bitmap`: the
    frontier cells, or any marked cells). With
    ``goals == 1`` the result is the goal cell closest by path length, the lowest flat index
    among equally close ones, or -1. With ``goals > 1`` the search ends once that many goal
    cells are settled, or once ``budget`` cells are, and returns how many goals it settled; with
    ``goals == 0`` it returns -1. Any search also ends, returning -1, once every cell within
    ``max_dist`` (cells) is settled: then exactly those are settled.

    The queue holds cells in buckets of unit width by distance (Dial 1969): every step costs at
    least 1, so settling a cell of bucket ``i`` can only improve cells of buckets ``i + 1`` and
    ``i + 2``, and all cells of a bucket have their final distance when the bucket comes up;
    they are settled in any order, with no heap. The nearest frontier therefore lies in the
    first bucket that settles one, which is completed to find it. Improved cells are queued
    again and their superseded entries skipped. ``queue`` (``int32 [3, capacity]``) is the
    buffer of the three live buckets; a search that outgrows it continues in a larger copy of
    its own. ``state[v]`` says, for this search, where cell ``v`` is: ``base`` is
    ``(search id) << 32``; below ``base - 1``: not reached (values of earlier searches);
    ``base - 1``: settled; ``base``: reached, ``dist[v]`` and ``parent[v]`` holding the best way
    so far. ``known`` must be C-contiguous (it is read through a flat view).

    References
    ----------
    R. B. Dial, "Algorithm 360: shortest-path forest with topological ordering", CACM 1969.
    """
    h, w = known.shape
    kf = known.reshape(-1)
    cand = np.empty(8, dtype=np.int64)
    settled = base - 1
    cap = queue.shape[1]
    fill = np.zeros(3, dtype=np.int64)
    n_settled = 0
    n_goals = 0
    for s in starts:
        if state[s] >= settled:
            continue
        dist[s] = 0.0
        parent[s] = -1
        state[s] = base
        if fill[0] == cap:
            queue = _grown(queue, fill)
            cap = queue.shape[1]
        queue[0, fill[0]] = s
        fill[0] += 1
    i = 0
    while fill[0] + fill[1] + fill[2] > 0:
        b = i % 3
        if fill[b] == 0:
            i += 1
            continue
        if i > max_dist:
            return -1 if goals < 2 else n_goals, n_settled
        best = -1
        k = 0
        while k < fill[b]:  # (cells pushed now go to the next two buckets, never to this one)
            u = queue[b, k]
            k += 1
            if state[u] == settled:
                continue  # a superseded entry
            du = dist[u]
            if du > max_dist:
                continue
            state[u] = settled
            n_settled += 1
            r = u // w
            c = u - r * w
            if goals > 1:
                if bit(goal, u):
                    n_goals += 1
                if n_goals == goals or n_settled >= budget:
                    return n_goals, n_settled
            elif goals == 1 and bit(goal, u) and (best < 0 or du < dist[best] or (du == dist[best] and u < best)):
                best = u
            if best >= 0:
                continue  # the rest of this bucket is settled only to compare it with the best
            m, m_straight = _neighbours(kf, u, r, c, h, w, cand)
            d_straight = du + 1.0
            d_diag = du + _SQRT2
            for j in range(m):
                v = cand[j]
                nd = d_straight if j < m_straight else d_diag
                st = state[v]
                if st == settled or (st == base and nd >= dist[v]):
                    continue
                dist[v] = nd
                parent[v] = u
                state[v] = base
                q = int(nd) % 3
                if fill[q] == cap:
                    queue = _grown(queue, fill)
                    cap = queue.shape[1]
                queue[q, fill[q]] = v
                fill[q] += 1
        fill[b] = 0
        if best >= 0:
            return best, n_settled
        i += 1
    return -1 if goals < 2 else n_goals, n_settled


@njit(cache=True)
def _search_guided(
    known: np.ndarray, goal: np.ndarray, start: int, bound: np.ndarray, dist: np.ndarray, parent: np.ndarray,
    state: np.ndarray, base: int, ring: np.ndarray, budget: int,
) -> tuple[int, int]:
    """A* from the flat cell ``start`` to the closest goal cell (``goal`` bitmap), guided by
    ``bound``: per cell a lower bound of its path distance to the closest goal (the ``bound`` of
    a :class:`~troopers.frontier_field.FrontierField`). Returns ``(goal cell or -1, cells
    expanded)``, or -2 once ``budget`` cells are expanded; ``dist``, ``parent`` and ``state`` as
    in :func:`_search_cells`.

    The queue is a ring of buckets of unit width by ``distance + bound`` (as Dial's queue of
    :func:`_search_cells` is by distance): the bound is a distance of an earlier map, rounded
    down, so along a step ``distance + bound`` never falls by more than its rounding and rises
    by at most twice the step (``2 sqrt 2 < 3``), and ``ring`` (``int32 [5, capacity]``) holds
    every live bucket. A cell whose key falls below the current bucket by rounding goes into the
    current one, and a cell whose distance improves after its expansion is expanded again, so
    the first bucket that takes a goal, completed, holds a closest one: of equally close goals
    the lowest cell index is returned.

    References
    ----------
    P. E. Hart, N. J. Nilsson, B. Raphael, "A formal basis for the heuristic determination of
    minimum cost paths", IEEE Trans. SSC 1968.
    R. B. Dial, "Algorithm 360: shortest-path forest with topological ordering", CACM 1969.
    """
    h, w = known.shape
    kf = known.reshape(-1)
    nb = ring.shape[0]
    cap = ring.shape[1]
    fill = np.zeros(nb, dtype=np.int64)
    expanded = base - 1
    dist[start] = 0.0
    parent[start] = -1
    state[start] = base
    i = int(bound[start])
    ring[i % nb, 0] = start
    fill[i % nb] = 1
    queued = 1
    n_expanded = 0
    best = -1
    cand = np.empty(8, dtype=np.int64)
    while queued > 0:
        b = i % nb
        k = 0
        while k < fill[b]:  # (cells pushed into this bucket meanwhile are taken too)
            u = ring[b, k]
            k += 1
            queued -= 1
            if state[u] != base:
                continue  # expanded already at its best distance
            du = dist[u]
            r = u // w
            c = u - r * w
            if bit(goal, u):
                state[u] = expanded
                if best < 0 or du < dist[best] or (du == dist[best] and u < best):
                    best = u
                continue
            if n_expanded >= budget:
                return -2, n_expanded
            state[u] = expanded
            n_expanded += 1
            m, m_straight = _neighbours(kf, u, r, c, h, w, cand)
            for j in range(m):
                v = cand[j]
                nd = du + (1.0 if j < m_straight else _SQRT2)
                st = state[v]
                if (st == base or st == expanded) and nd >= dist[v]:
                    continue
                q = max(int(nd + bound[v]), i)
                if best >= 0 and q > i:
                    continue  # a goal is found: only this bucket can hold a closer one
                dist[v] = nd
                parent[v] = u
                state[v] = base
                qb = q % nb
                if fill[qb] == cap:
                    ring, cap = _grown_ring(ring, fill)
                ring[qb, fill[qb]] = v
                fill[qb] += 1
                queued += 1
        fill[b] = 0
        if best >= 0:
            return best, n_expanded
        i += 1
    return -1, n_expanded


@njit(cache=True)
def _grown(queue: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """A copy of the bucket buffer with twice the capacity."""
    out = np.empty((3, 2 * queue.shape[1]), dtype=queue.dtype)
    for b in range(3):
        for k in range(fill[b]):  # (element loops: a slice copy compiles a costly shape check)
            out[b, k] = queue[b, k]
    return out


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


@njit(cache=True)
def _grown_ring(queue: np.ndarray, fill: np.ndarray) -> tuple[np.ndarray, int]:
    """A copy of a ring of buckets with twice the capacity, and that capacity."""
    out = np.empty((queue.shape[0], 2 * queue.shape[1]), dtype=queue.dtype)
    for b in range(queue.shape[0]):
        for k in range(fill[b]):
            out[b, k] = queue[b, k]
    return out, out.shape[1]
