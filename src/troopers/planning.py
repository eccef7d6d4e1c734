"""Geodesic search to the nearest frontier, and path shortening by line of sight.

The leader of Renzaglia & Martinelli (2010, section III-A) drives to its closest frontier cell by
path length along a shortest collision-free path; the paper searches a visibility graph with
Dijkstra. Here Dijkstra runs on the 8-connected grid of known-free cells (diagonal steps only
where both side cells are known free, so paths never cut a corner), stops at the first frontier
cell it settles, and the cell path is then shortened by line of sight with the exact segment test
of :mod:`troopers.segment`. That gives the same path up to grid error at a cost that grows with the
area searched, not with the map. All buffers are allocated once per planner and reused; each
cell's state carries the id of the search that wrote it, so nothing is cleared between searches.
Late in a mission, when the closest frontier is far from most robots, :meth:`Planner.plan`
answers from a :mod:`~troopers.frontier_field` while that is still exact, and once its answer has
lapsed searches by A* with the field's distances as the heuristic (they stay lower bounds).
Robots of one map that replan in the same step share one search from all frontier cells
(:meth:`Planner.plan_many`).

Two options change the paths (:class:`PathCost`; off by default, so the paper's leader is
unchanged). *Clearance*: costmap inflation, the idea of the inflation layer of the ROS
navigation ``costmap_2d``: a cell at distance ``d`` (cells, centre to centre) from its nearest
known occupied cell (or the map's edge) costs ``weight * max(0, 1 - d / radius)`` extra per unit
of length, a step ``u -> v`` of length ``l`` costs ``l (1 + (p(u) + p(v)) / 2)``, and the search
is exact on that cost (Dijkstra on a bucket queue; A* on a heap where a field guides it). Unknown cells are not obstacles for the
clearance (they are never entered either); since occupied cells only appear, a cell's
clearance is final once no unknown cell lies closer than its nearest obstacle, and it is
computed lazily, only for the cells a search reaches, and cached once final
(:func:`_clear_d2`). Line-of-sight shortening then keeps a shortcut only where it comes no
closer to walls than the stretch of path it replaces. *View poses*: a frontier target is seen
from a cell within ``view`` cells of each of its unknown neighbours with a line of sight over
known-free cells; the path ends at the closest such cell the search settled
(:func:`_view_pose`). With either option each robot searches on its own: no frontier-field
answers and no shared search (their distances are plain lengths), though a field's distances
still guide A* under clearance alone (they stay lower bounds of any inflated cost).

References
----------
E. W. Dijkstra, "A note on two problems in connexion with graphs", 1959.
P. E. Hart, N. J. Nilsson, B. Raphael, "A formal basis for the heuristic determination of
minimum cost paths", 1968.
B. Yamauchi, "Frontier-based exploration using multiple robots", Agents 1998.
D. V. Lu, D. Hershberger, W. D. Smart, "Layered costmaps for context-sensitive navigation",
IROS 2014 (the inflation layer of ROS ``costmap_2d``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .bitmap import bit, bitmap, clear_bit, set_bit, set_bits, unpack
from .frontier_field import FrontierField, descend, encode_field
from .segment import EPS_PLAN, NO_HIT, segment_free, segment_hit

__all__ = ["Planner", "PathCost", "shorten", "shorten_clear"]

_SQRT2 = math.sqrt(2.0)
_MAX_SID = 1 << 30  # search ids before the state array is cleared (state values stay < 2**62)
_QUEUE = 1 << 15  # entries per bucket of a planner's queue buffer: a bucket holds about one wavefront
_CHEAP = 4096  # cells a search may settle without counting as work a frontier field could save
_FIRST_FIELD = 1 << 20  # work (cells settled beyond _CHEAP) before the first field of a belief
_FIELD_RENT = 2  # a field is rebuilt after searches settled this many times the cells its build did
_FIELDS_KEPT = 4  # belief arrays whose fields a planner keeps (one per recent sub-team)
_NO_FIELD = np.empty(0, dtype=np.uint8)
_NO_BOUND = np.empty(0, dtype=np.float32)
_UNBOUNDED = 1 << 62  # a search budget that never runs out (passed as np.int64: a literal compiles anew)
_NO_SOURCES = np.empty(0, dtype=np.int64)
_NO_CLR = np.empty(0, dtype=np.int32)
_NO_OFF = np.empty(0, dtype=np.int64)
_SHARED_BACKOFF_MAX = 64  # most calls a shared search that did not pay is left out
_OWN_SHARE = 4  # robots' own A* searches of one call expand at most a field's cells / this (then one shared search)
_FIELD_TOL = 1e-6  # relative slack of a costed field's answer against its bound (float32 rounding, sum order)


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
                if bit(goal, r, c):
                    n_goals += 1
                if n_goals == goals or n_settled >= budget:
                    return n_goals, n_settled
            elif goals == 1 and bit(goal, r, c) and (best < 0 or du < dist[best] or (du == dist[best] and u < best)):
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
            if bit(goal, r, c):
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
def _shared_search(
    known: np.ndarray, fr_bits: np.ndarray, xy: np.ndarray, robots: np.ndarray, starts: np.ndarray,
    pending: np.ndarray, targets: np.ndarray, ways: list, dist: np.ndarray, parent: np.ndarray, state: np.ndarray,
    base: int, queue: np.ndarray, sources: np.ndarray, mark: np.ndarray, budget: int,
) -> tuple[int, int]:
    """One search from all frontier cells ``sources`` (search id ``base``) for the ``pending``
    robots of :func:`_plan_many`: it stops when every one's cell is settled, or after ``budget``
    cells; each settled robot descends its parents to its closest frontier cell (its target and
    way points are written, and it is no longer pending). Returns the cells settled and the
    robots answered."""
    w = known.shape[1]
    n = robots.shape[0]
    goals = np.int64(0)  # (typed: a literal would compile _search_cells once more)
    for k in range(n):
        if pending[k] and not bit(mark, starts[k] // w, starts[k] % w):
            set_bit(mark, starts[k] // w, starts[k] % w)
            goals += 1
    _, settled = _search_cells(known, mark, sources, goals, dist, parent, state, base, queue, np.inf, budget)
    answered = 0
    for k in range(n):
        clear_bit(mark, starts[k] // w, starts[k] % w)
        if pending[k] and state[starts[k]] == base - 1:
            cells = _trace(parent, starts[k])[::-1].copy()  # the robot's cell up to its source
            targets[k] = cells[-1]
            ways[k] = shorten(known, xy[robots[k], 0], xy[robots[k], 1], cells)
            pending[k] = False
            answered += 1
    return settled, answered


@njit(cache=True)
def _plan_many(
    known: np.ndarray, fr_bits: np.ndarray, xy: np.ndarray, robots: np.ndarray, dist: np.ndarray,
    parent: np.ndarray, state: np.ndarray, base: int, queue: np.ndarray, codes: np.ndarray, bound: np.ndarray,
    sources: np.ndarray, share: bool, mark: np.ndarray, budget_each: int, own_budget: int, ring: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int]:
    """:meth:`Planner.plan_many` in one call. Each robot (position ``xy[robots[k]]``) is answered

    1. by the field ``codes`` when it has an exact answer (see :mod:`troopers.frontier_field`;
       empty: no field, and then ``bound`` is empty too);
    2. else, when two or more robots are left and ``sources`` (the frontier cells) is not
       empty, by one *shared search* from all frontier cells at once (search id ``base``): it
       stops when every such robot's cell is settled, or after ``budget_each`` cells per robot,
       and each settled robot descends its parents to its closest frontier cell;
    3. else by its own search from its cell (search id ``base + ((k + 1) << 32)``): A* guided by
       the field's lower bound ``bound`` (:func:`_search_guided`) where there is a field,
       Dijkstra otherwise. Guided searches draw on one allowance of ``own_budget`` cells
       expanded in all (the cells the field's build settled: what one search over the known
       map costs);
    4. once that has run out (far from the frontier, late in a mission, a lapsed field's A*
       expands most of the map for each robot), by one more shared search from all frontier
       cells, without a budget (search id ``base + ((n + 1) << 32)``): so a call costs at most
       about three searches of the known map, however many robots replan.

    The cell path is then shortened. ``mark`` (an all-zero bitmap of the map) marks the robots'
    cells during the shared search and is all zero again on return. Returns the targets
    (-1: no reachable frontier), the way points of all robots one after the other with each
    robot's start offset (``n + 1`` offsets), the cells each robot's own search settled (0 when
    1 or 2 answered), and the cells the shared search settled and the robots it answered."""
    n = robots.shape[0]
    w = known.shape[1]
    targets = np.full(n, -1, dtype=np.int64)
    settled = np.zeros(n, dtype=np.int64)
    starts = np.empty(n, dtype=np.int64)
    ways = [np.empty((0, 2), dtype=np.float64) for _ in range(n)]
    pending = np.ones(n, dtype=np.bool_)
    for k in range(n):
        x, y = xy[robots[k], 0], xy[robots[k], 1]
        starts[k] = int(math.floor(y)) * w + int(math.floor(x))
        if codes.shape[0] > 0:
            cells = descend(codes, fr_bits, starts[k], w)
            if cells.shape[0] > 0:
                targets[k] = cells[-1]
                ways[k] = shorten(known, x, y, cells)
                pending[k] = False
    shared = 0
    n_shared = 0
    n_pending = int(pending.sum())
    budget = n_pending * budget_each
    far = 0.0  # own searches' cost, about: the squared lower bounds of the robots' distances
    if bound.shape[0] > 0:
        for k in range(n):
            if pending[k]:
                far += float(bound[starts[k]]) ** 2
    if sources.shape[0] > 0 and n_pending >= 2 and (share or far > budget):
        shared, n_shared = _shared_search(known, fr_bits, xy, robots, starts, pending, targets, ways, dist, parent,
                                          state, base, queue, sources, mark, max(budget, np.int64(far)))
    one = np.empty(1, dtype=np.int64)
    allowance = own_budget
    for k in range(n):
        if pending[k] and allowance > 0:
            own = base + ((k + 1) << 32)
            if bound.shape[0] > 0:
                t, settled[k] = _search_guided(known, fr_bits, starts[k], bound, dist, parent, state, own, ring,
                                               allowance)
            else:
                one[0] = starts[k]
                t, settled[k] = _search_cells(known, fr_bits, one, np.int64(1), dist, parent, state, own, queue, np.inf,
                                              np.int64(_UNBOUNDED))
            allowance -= settled[k]
            if t >= 0:
                targets[k] = t
                ways[k] = shorten(known, xy[robots[k], 0], xy[robots[k], 1], _trace(parent, t))
            pending[k] = t == -2
    if sources.shape[0] > 0 and pending.any():  # the allowance ran out: one search serves the rest
        more, answered = _shared_search(known, fr_bits, xy, robots, starts, pending, targets, ways, dist, parent,
                                        state, base + ((n + 1) << 32), queue, sources, mark, np.int64(_UNBOUNDED))
        shared += more
        n_shared += answered
    offsets = np.zeros(n + 1, dtype=np.int64)
    for k in range(n):
        offsets[k + 1] = offsets[k] + ways[k].shape[0]
    out = np.empty((offsets[n], 2), dtype=np.float64)
    for k in range(n):
        for j in range(ways[k].shape[0]):
            out[offsets[k] + j, 0] = ways[k][j, 0]
            out[offsets[k] + j, 1] = ways[k][j, 1]
    return targets, offsets, out, settled, shared, n_shared


# ------------------------------------------------------------------ clearance and view poses
@dataclass(frozen=True)
class PathCost:
    """How a search weighs paths, in cells (see the module docstring).

    ``radius``: inflation radius (0: plain path length); ``weight``: extra cost per unit of
    length at a wall (falling linearly to 0 at ``radius``); ``view``: view-pose range (0: paths
    end at the target cell itself).
    """

    radius: float = 0.0
    weight: float = 0.0
    view: float = 0.0

    @property
    def inflated(self) -> bool:
        return self.radius > 0.0 and self.weight > 0.0

    @property
    def plain(self) -> bool:
        """True when the options change nothing: the planner's usual searches answer."""
        return not self.inflated and self.view <= 0.0


def disc_offsets(radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Row and column offsets of the cells whose centre lies closer than ``radius`` cells to the
    origin's, sorted by squared distance (then row, column), the squared distances, and the
    value that stands for "nothing closer than ``radius``" (an integer above ``radius ** 2``)."""
    k = int(math.ceil(radius))
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    d2 = (dr * dr + dc * dc).ravel()
    keep = d2 < radius * radius
    dr, dc, d2 = dr.ravel()[keep], dc.ravel()[keep], d2[keep]
    order = np.lexsort((dc, dr, d2))
    return (dr[order].astype(np.int64), dc[order].astype(np.int64), d2[order].astype(np.int64),
            int(math.floor(radius * radius)) + 1)


@njit(cache=True)
def _clear_d2(kf: np.ndarray, h: int, w: int, v: int, clr: np.ndarray, odr: np.ndarray, odc: np.ndarray,
              od2: np.ndarray, cap: int) -> int:
    """Squared distance (cells, centre to centre) from the flat cell ``v`` to its nearest known
    occupied cell or to the outside of the map, ``cap`` when none is within the offsets' disc.

    ``clr`` caches final values as ``d2 + 1`` (0: not final yet). A value is final once no
    unknown cell lies closer than the obstacle found (or within the disc when none is): cells
    only ever become known, so nothing can come closer then."""
    c = clr[v]
    if c > 0:
        return c - 1
    r = v // w
    col = v - r * w
    final = True
    d2 = cap
    for k in range(od2.shape[0]):
        rr = r + odr[k]
        cc = col + odc[k]
        if rr < 0 or rr >= h or cc < 0 or cc >= w:
            d2 = od2[k]
            break
        s = kf[rr * w + cc]
        if s > 0:
            d2 = od2[k]
            break
        if s < 0:
            final = False
    if final:
        clr[v] = d2 + 1
    return d2


@njit(cache=True)
def _penalty(d2: int, radius: float, weight: float) -> float:
    """Extra cost per unit of length at squared clearance ``d2``: ``weight * max(0, 1 - d / radius)``."""
    d = math.sqrt(d2)
    return weight * (1.0 - d / radius) if d < radius else 0.0


@njit(cache=True)
def _cell_penalty(kf: np.ndarray, h: int, w: int, v: int, clr: np.ndarray, odr: np.ndarray, odc: np.ndarray,
                  od2: np.ndarray, cap: int, radius: float, weight: float) -> float:
    if weight <= 0.0 or od2.shape[0] == 0:
        return 0.0
    return _penalty(_clear_d2(kf, h, w, v, clr, odr, odc, od2, cap), radius, weight)


@njit(cache=True)
def _heap_push(keys: np.ndarray, cells: np.ndarray, size: int, kv: float, v: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Push ``(kv, v)`` on the binary heap ``keys``/``cells`` of ``size`` entries (ordered by key,
    then cell), growing its buffers when full; returns them and the new size."""
    if size == keys.shape[0]:
        keys = np.concatenate((keys, np.empty(size, dtype=np.float64)))
        cells = np.concatenate((cells, np.empty(size, dtype=np.int64)))
    i = size
    while i > 0:
        j = (i - 1) // 2
        if kv < keys[j] or (kv == keys[j] and v < cells[j]):
            keys[i], cells[i] = keys[j], cells[j]
            i = j
        else:
            break
    keys[i], cells[i] = kv, v
    return keys, cells, size + 1


@njit(cache=True)
def _search_costed(
    known: np.ndarray, goal: np.ndarray, starts: np.ndarray, goals: int, bound: np.ndarray, dist: np.ndarray,
    parent: np.ndarray, state: np.ndarray, base: int, max_cost: float, clr: np.ndarray, odr: np.ndarray,
    odc: np.ndarray, od2: np.ndarray, cap: int, radius: float, weight: float, pen: np.ndarray,
) -> tuple[int, int]:
    """Dijkstra (binary heap on ``(cost, cell)``) from the flat cells ``starts`` over the
    known-free 8-connected cells, a step ``u -> v`` of length ``l`` costing
    ``l * (1 + (pen[u] + pen[v]) / 2)`` with the clearance penalties of :func:`_cell_penalty`
    (computed when a cell is first reached, into ``pen``). Returns ``(result, cells expanded)``.

    With ``goals == 1`` the result is the goal cell (``goal`` bitmap) of least cost, the lowest
    flat index among equally cheap ones, or -1; with ``goals == 0`` every cell of cost up to
    ``max_cost`` is settled and the result is -1. ``bound`` (empty: none) is a lower bound per
    cell of its plain path length to the closest goal, which makes this A*; the cost is never
    below the length, so it stays a lower bound, and a cell whose cost improves after it was
    expanded is expanded again (the rounded bound is not quite consistent). ``state`` as in
    :func:`_search_cells`: ``base - 1`` expanded, ``base`` reached.
    """
    h, w = known.shape
    kf = known.reshape(-1)
    guided = bound.shape[0] > 0
    keys = np.empty(1024, dtype=np.float64)
    cells = np.empty(1024, dtype=np.int64)
    size = 0
    settled = base - 1
    for s in starts:
        if state[s] >= settled:
            continue
        dist[s] = 0.0
        parent[s] = -1
        state[s] = base
        pen[s] = _cell_penalty(kf, h, w, s, clr, odr, odc, od2, cap, radius, weight)
        keys, cells, size = _heap_push(keys, cells, size, bound[s] if guided else 0.0, s)
    n_expanded = 0
    cand = np.empty(8, dtype=np.int64)
    while size > 0:
        f, u = keys[0], cells[0]  # pop the smallest (key, cell)
        size -= 1
        kl, cl = keys[size], cells[size]
        i = 0
        while True:
            j = 2 * i + 1
            if j >= size:
                break
            if j + 1 < size and (keys[j + 1] < keys[j] or (keys[j + 1] == keys[j] and cells[j + 1] < cells[j])):
                j += 1
            if keys[j] < kl or (keys[j] == kl and cells[j] < cl):
                keys[i], cells[i] = keys[j], cells[j]
                i = j
            else:
                break
        keys[i], cells[i] = kl, cl
        du = dist[u]
        if f != du + (bound[u] if guided else 0.0):
            continue  # superseded by a cheaper way to u
        if du > max_cost:
            break
        state[u] = settled
        r = u // w
        c = u - r * w
        if goals == 1 and bit(goal, r, c):
            return u, n_expanded
        n_expanded += 1
        m, m_straight = _neighbours(kf, u, r, c, h, w, cand)
        pu = pen[u]
        for k in range(m):
            v = cand[k]
            st = state[v]
            if st < settled:
                pen[v] = _cell_penalty(kf, h, w, v, clr, odr, odc, od2, cap, radius, weight)
            nd = du + (1.0 if k < m_straight else _SQRT2) * (1.0 + 0.5 * (pu + pen[v]))
            if st >= settled and nd >= dist[v]:
                continue
            dist[v] = nd
            parent[v] = u
            state[v] = base
            keys, cells, size = _heap_push(keys, cells, size, nd + (bound[v] if guided else 0.0), v)
    return -1, n_expanded


@njit(cache=True)
def _search_costed_dial(
    known: np.ndarray, goal: np.ndarray, starts: np.ndarray, goals: int, dist: np.ndarray, parent: np.ndarray,
    state: np.ndarray, base: int, max_cost: float, clr: np.ndarray, odr: np.ndarray, odc: np.ndarray,
    od2: np.ndarray, cap: int, radius: float, weight: float, pen: np.ndarray,
) -> tuple[int, int]:
    """:func:`_search_costed` without a bound, on a bucket queue (Dial 1969) instead of a heap:
    every step costs at least 1 and at most ``sqrt(2) (1 + weight)``, so buckets of unit width in
    a ring of ``floor(sqrt(2) (1 + weight)) + 2`` hold every live entry, and a bucket's cells all
    have their final cost when it comes up, as in :func:`_search_cells`. Returns the same
    answer (of equally cheap goals, the lowest flat index)."""
    h, w = known.shape
    kf = known.reshape(-1)
    nb = int(_SQRT2 * (1.0 + max(weight, 0.0))) + 2
    qcap = 256
    queue = np.empty((nb, qcap), dtype=np.int64)
    fill = np.zeros(nb, dtype=np.int64)
    settled = base - 1
    live = 0
    for s in starts:
        if state[s] >= settled:
            continue
        dist[s] = 0.0
        parent[s] = -1
        state[s] = base
        pen[s] = _cell_penalty(kf, h, w, s, clr, odr, odc, od2, cap, radius, weight)
        if fill[0] == qcap:
            queue, qcap = _grown_ring(queue, fill)
        queue[0, fill[0]] = s
        fill[0] += 1
        live += 1
    n_expanded = 0
    cand = np.empty(8, dtype=np.int64)
    i = 0
    while live > 0:
        b = i % nb
        if fill[b] == 0:
            i += 1
            continue
        if i > max_cost:
            return -1, n_expanded
        best = -1
        k = 0
        while k < fill[b]:
            u = queue[b, k]
            k += 1
            if state[u] == settled:
                continue
            du = dist[u]
            if du > max_cost:
                continue
            state[u] = settled
            r = u // w
            c = u - r * w
            if goals == 1 and bit(goal, r, c) and (best < 0 or du < dist[best] or (du == dist[best] and u < best)):
                best = u
            if best >= 0:
                continue  # the rest of the bucket is settled only to compare it with the best
            n_expanded += 1
            m, m_straight = _neighbours(kf, u, r, c, h, w, cand)
            pu = pen[u]
            for j in range(m):
                v = cand[j]
                st = state[v]
                if st == settled:
                    continue
                if st < settled:
                    pen[v] = _cell_penalty(kf, h, w, v, clr, odr, odc, od2, cap, radius, weight)
                nd = du + (1.0 if j < m_straight else _SQRT2) * (1.0 + 0.5 * (pu + pen[v]))
                if st == base and nd >= dist[v]:
                    continue
                dist[v] = nd
                parent[v] = u
                state[v] = base
                q = int(nd) % nb
                if fill[q] == qcap:
                    queue, qcap = _grown_ring(queue, fill)
                queue[q, fill[q]] = v
                fill[q] += 1
                live += 1
        live -= fill[b]
        fill[b] = 0
        if best >= 0:
            return best, n_expanded
        i += 1
    return -1, n_expanded


@njit(cache=True)
def _grown_ring(queue: np.ndarray, fill: np.ndarray) -> tuple[np.ndarray, int]:
    """A copy of a ring of buckets with twice the capacity, and that capacity."""
    out = np.empty((queue.shape[0], 2 * queue.shape[1]), dtype=queue.dtype)
    for b in range(queue.shape[0]):
        for k in range(fill[b]):
            out[b, k] = queue[b, k]
    return out, out.shape[1]


@njit(cache=True)
def _path_cost(known: np.ndarray, cells: np.ndarray, clr: np.ndarray, odr: np.ndarray, odc: np.ndarray,
               od2: np.ndarray, cap: int, radius: float, weight: float) -> float:
    """The cost of the cell path ``cells`` under today's clearances (the step cost of
    :func:`_search_costed`)."""
    h, w = known.shape
    kf = known.reshape(-1)
    total = 0.0
    pu = _cell_penalty(kf, h, w, cells[0], clr, odr, odc, od2, cap, radius, weight)
    for k in range(1, cells.shape[0]):
        pv = _cell_penalty(kf, h, w, cells[k], clr, odr, odc, od2, cap, radius, weight)
        d = cells[k] - cells[k - 1]
        straight = d == 1 or d == -1 or d == w or d == -w
        total += (1.0 if straight else _SQRT2) * (1.0 + 0.5 * (pu + pv))
        pu = pv
    return total


@njit(cache=True)
def _sees_all(known: np.ndarray, px: float, py: float, unknown: np.ndarray, m: int, view: float) -> bool:
    """Whether each of the ``m`` flat cells ``unknown`` lies within ``view`` cells of the point
    ``(px, py)`` with a line of sight over known-free cells (the end cell itself excepted)."""
    w = known.shape[1]
    for k in range(m):
        ux = unknown[k] % w + 0.5
        uy = unknown[k] // w + 0.5
        if math.hypot(ux - px, uy - py) > view:
            return False
        if segment_hit(known, px, py, ux, uy, True, EPS_PLAN)[0] != NO_HIT:
            return False
    return True


@njit(cache=True)
def _unknown_neighbours(known: np.ndarray, target: int, out: np.ndarray) -> int:
    h, w = known.shape
    tr = target // w
    tc = target - tr * w
    m = 0
    for dr in range(-1, 2):
        for dc in range(-1, 2):
            rr = tr + dr
            cc = tc + dc
            if (dr != 0 or dc != 0) and 0 <= rr < h and 0 <= cc < w and known[rr, cc] < 0:
                out[m] = rr * w + cc
                m += 1
    return m


@njit(cache=True)
def _view_pose(known: np.ndarray, target: int, start: int, view: float, dist: np.ndarray, state: np.ndarray,
               settled: int) -> int:
    """The closest cell (least ``dist``, then lowest index) among those the last search settled
    (``state == settled``) from which every unknown 8-neighbour of ``target`` is seen
    (:func:`_sees_all` from the cell's centre), if it is cheaper to reach than ``target``;
    otherwise, and when that cell is ``start`` (the robot scanned from there and still left
    the target a frontier), ``target`` itself.

    Every cell cheaper than the target was settled by a search that stopped at the target, so
    this is the closest such pose of all, or the target."""
    h, w = known.shape
    unknown = np.empty(8, dtype=np.int64)
    m = _unknown_neighbours(known, target, unknown)
    if m == 0:
        return target
    tr = target // w
    tc = target - tr * w
    k = int(math.ceil(view)) + 2
    r0, r1 = max(0, tr - k), min(h - 1, tr + k)
    c0, c1 = max(0, tc - k), min(w - 1, tc + k)
    n = 0
    cand = np.empty((r1 - r0 + 1) * (c1 - c0 + 1), dtype=np.int64)
    limit = dist[target]
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            v = r * w + c
            if state[v] == settled and dist[v] < limit:
                cand[n] = v
                n += 1
    keys = np.empty(n, dtype=np.float64)
    for j in range(n):
        keys[j] = dist[cand[j]]
    order = np.argsort(keys, kind="mergesort")  # stable: equal costs keep the lower index first
    for j in range(n):
        v = cand[order[j]]
        if _sees_all(known, v % w + 0.5, v // w + 0.5, unknown, m, view):
            return target if v == start else v
    return target


@njit(cache=True)
def _segment_worst(kf: np.ndarray, h: int, w: int, x0: float, y0: float, x1: float, y1: float, clr: np.ndarray,
                   odr: np.ndarray, odc: np.ndarray, od2: np.ndarray, cap: int, radius: float,
                   weight: float) -> float:
    """The largest clearance penalty of the cells the segment passes through (a traversal in the
    manner of :mod:`troopers.segment`; at a corner both side cells count)."""
    cx = int(math.floor(x0))
    cy = int(math.floor(y0))
    ex = int(math.floor(x1))
    ey = int(math.floor(y1))
    worst = _cell_penalty(kf, h, w, cy * w + cx, clr, odr, odc, od2, cap, radius, weight)
    dx = x1 - x0
    dy = y1 - y0
    sx = 1 if dx > 0 else (-1 if dx < 0 else 0)
    sy = 1 if dy > 0 else (-1 if dy < 0 else 0)
    tdx = abs(1.0 / dx) if dx != 0 else np.inf
    tdy = abs(1.0 / dy) if dy != 0 else np.inf
    tmx = ((cx + 1 - x0) / dx if dx > 0 else (cx - x0) / dx) if dx != 0 else np.inf
    tmy = ((cy + 1 - y0) / dy if dy > 0 else (cy - y0) / dy) if dy != 0 else np.inf
    length = math.hypot(dx, dy)
    teps = EPS_PLAN / length if length > 0 else 0.0
    kx = abs(ex - cx)
    ky = abs(ey - cy)
    while kx > 0 or ky > 0:
        if kx > 0 and ky > 0 and abs(tmx - tmy) <= teps:
            for v in (cy * w + cx + sx, (cy + sy) * w + cx):
                worst = max(worst, _cell_penalty(kf, h, w, v, clr, odr, odc, od2, cap, radius, weight))
            cx += sx
            cy += sy
            tmx += tdx
            tmy += tdy
            kx -= 1
            ky -= 1
        elif ky == 0 or (kx > 0 and tmx < tmy):
            cx += sx
            tmx += tdx
            kx -= 1
        else:
            cy += sy
            tmy += tdy
            ky -= 1
        if cx < 0 or cy < 0 or cx >= w or cy >= h:
            return np.inf
        worst = max(worst, _cell_penalty(kf, h, w, cy * w + cx, clr, odr, odc, od2, cap, radius, weight))
    return worst


@njit(cache=True)
def shorten_clear(known: np.ndarray, x0: float, y0: float, cells: np.ndarray, clr: np.ndarray, odr: np.ndarray,
                  odc: np.ndarray, od2: np.ndarray, cap: int, radius: float, weight: float) -> np.ndarray:
    """:func:`shorten` that keeps the margin: a shortcut from the current way point (or the
    start point) to path cell ``j`` is taken only when its segment is known free and none of the
    cells it passes through has a larger clearance penalty than the worst cell of the stretch
    of path it replaces (start cell included), so it comes no closer to a wall than that path."""
    h, w = known.shape
    kf = known.reshape(-1)
    m = cells.shape[0]
    pp = np.empty(m, dtype=np.float64)
    for j in range(m):
        pp[j] = _cell_penalty(kf, h, w, cells[j], clr, odr, odc, od2, cap, radius, weight)
    start_pen = _cell_penalty(kf, h, w, int(math.floor(y0)) * w + int(math.floor(x0)), clr, odr, odc, od2, cap,
                              radius, weight)
    out = np.empty((m, 2), dtype=np.float64)
    k = 0
    ax, ay = x0, y0
    anchor_pen = start_pen
    i = -1
    while i < m - 1:
        lo = i + 1
        hi = m
        step = 1
        while lo < m - 1:
            cand = min(lo + step, m - 1)
            if _shortcut_ok(known, kf, h, w, ax, ay, cells, pp, anchor_pen, i, cand, clr, odr, odc, od2, cap, radius,
                            weight):
                lo = cand
                step *= 2
            else:
                hi = cand
                break
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if _shortcut_ok(known, kf, h, w, ax, ay, cells, pp, anchor_pen, i, mid, clr, odr, odc, od2, cap, radius,
                            weight):
                lo = mid
            else:
                hi = mid
        ax = cells[lo] % w + 0.5
        ay = cells[lo] // w + 0.5
        anchor_pen = pp[lo]
        out[k, 0] = ax
        out[k, 1] = ay
        k += 1
        i = lo
    return out[:k].copy()


@njit(cache=True)
def _shortcut_ok(known: np.ndarray, kf: np.ndarray, h: int, w: int, ax: float, ay: float, cells: np.ndarray,
                 pp: np.ndarray, anchor_pen: float, i: int, j: int, clr: np.ndarray, odr: np.ndarray, odc: np.ndarray,
                 od2: np.ndarray, cap: int, radius: float, weight: float) -> bool:
    if not _visible(known, ax, ay, cells[j]):
        return False
    allowed = anchor_pen
    for k in range(i + 1, j + 1):
        allowed = max(allowed, pp[k])
    bx = cells[j] % w + 0.5
    by = cells[j] // w + 0.5
    return _segment_worst(kf, h, w, ax, ay, bx, by, clr, odr, odc, od2, cap, radius, weight) <= allowed + 1e-12


class _FieldRecord:
    """Per belief array: its frontier field (or None), the search work done since it was built,
    and what a robot's own search on it costs lately."""

    def __init__(self, known: np.ndarray):
        self.known = known
        self.field: FrontierField | None = None
        self.work = 0
        self.search_cost = float(_CHEAP)  # running mean of the cells a robot's own search settles
        self.shared_skip = 0  # calls of plan_many left without a shared search
        self._backoff = 0
        self.clearance: dict[float, np.ndarray] = {}  # inflation radius -> cache of _clear_d2
        self.costed: dict[tuple[float, float], FrontierField] = {}  # (radius, weight) -> a field on that cost
        self.costed_work: dict[tuple[float, float], int] = {}

    def clearance_cache(self, radius: float) -> np.ndarray:
        """The final clearances of this belief for ``radius`` (:func:`_clear_d2`); zeros at first."""
        clr = self.clearance.get(radius)
        if clr is None:
            clr = self.clearance[radius] = np.zeros(self.known.size, dtype=np.int32)
        return clr

    def shared_paid(self, cells: int, answered: int) -> None:
        """Book a shared search: one that cost more per robot it answered than their own searches
        would have lately is not tried again for 2, 4, ... 64 calls (reset by one that paid)."""
        if cells <= answered * self.search_cost:
            self._backoff = 0
        else:
            self._backoff = min(2 * self._backoff or 2, _SHARED_BACKOFF_MAX)
            self.shared_skip = self._backoff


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
        self._state = np.zeros(n, dtype=np.int64)  # see _dijkstra
        self._queue = np.empty((3, min(n, _QUEUE)), dtype=np.int32)  # see _dijkstra
        self._ring = np.empty((5, min(n, _QUEUE)), dtype=np.int32)  # see _search_guided
        self._sid = 0
        self._fields: list[_FieldRecord] = []
        self.fields_built = 0
        self._last_from_field = False
        self._pen: np.ndarray | None = None  # clearance penalty per cell reached by a costed search
        self._offsets: dict[float, tuple] = {}  # inflation radius -> disc_offsets

    # ------------------------------------------------------------------ clearance and view poses
    def _cost_args(self, known: np.ndarray, cost: PathCost) -> tuple:
        """The clearance arguments of the costed kernels for ``cost`` on the belief ``known``."""
        if not cost.inflated:
            return _NO_CLR, _NO_OFF, _NO_OFF, _NO_OFF, np.int64(0), 0.0, 0.0
        offs = self._offsets.get(cost.radius)
        if offs is None:
            offs = self._offsets[cost.radius] = disc_offsets(cost.radius)
        odr, odc, od2, cap = offs
        return (self._record(known).clearance_cache(cost.radius), odr, odc, od2, np.int64(cap), float(cost.radius),
                float(cost.weight))

    def _pens(self) -> np.ndarray:
        if self._pen is None:
            self._pen = np.empty(self.shape[0] * self.shape[1], dtype=np.float64)
        return self._pen

    def _search_cost(self, known: np.ndarray, goal: np.ndarray, starts: np.ndarray, goals: int, cost: PathCost,
                     bound: np.ndarray = _NO_BOUND, max_cost: float = math.inf) -> tuple[int, int]:
        """A search under ``cost``: A* on a heap with a ``bound``, Dijkstra on buckets without."""
        base = self._next_base()
        if bound.shape[0] > 0:
            return _search_costed(known, goal, starts, np.int64(goals), bound, self._dist, self._parent, self._state,
                                  base, float(max_cost), *self._cost_args(known, cost), self._pens())
        return _search_costed_dial(known, goal, starts, np.int64(goals), self._dist, self._parent, self._state, base,
                                   float(max_cost), *self._cost_args(known, cost), self._pens())

    def _goal_of(self, known: np.ndarray, target: int, start: int, cost: PathCost) -> int:
        """Where the path of the last search to ``target`` ends: its view pose, or the target."""
        if cost.view <= 0.0:
            return target
        return int(_view_pose(known, np.int64(target), np.int64(start), float(cost.view), self._dist, self._state,
                              np.int64((self._sid << 32) - 1)))

    def _waypoints(self, known: np.ndarray, x: float, y: float, cells: np.ndarray, cost: PathCost | None) -> np.ndarray:
        if cost is None or not cost.inflated:
            return shorten(known, x, y, cells)
        clr, odr, odc, od2, cap, radius, weight = self._cost_args(known, cost)
        return shorten_clear(known, x, y, cells, clr, odr, odc, od2, cap, radius, weight)

    def _plan_costed(self, known: np.ndarray, fr_bits: np.ndarray, xy: np.ndarray, robots: np.ndarray,
                     cost: PathCost, rec: "_FieldRecord", frontier_cells: np.ndarray | None,
                     ) -> list[tuple[int, np.ndarray | None]]:
        """:meth:`plan_many` under ``cost``: one search per robot (A* on the field's bound where
        there is one and no view poses are asked for), then its view pose and the shortening."""
        out: list[tuple[int, np.ndarray | None]] = []
        w = self.shape[1]
        guided = cost.view <= 0.0  # view poses need the cells a search settled: no field, no guide
        key = (cost.radius, cost.weight)
        field = rec.costed.get(key) if guided and cost.inflated else None
        self._last_from_field = False
        for i in robots.tolist():
            x, y = float(xy[i, 0]), float(xy[i, 1])
            start = int(math.floor(y)) * w + int(math.floor(x))
            if field is not None:
                cells = descend(field.codes, fr_bits, start, w)
                if len(cells) and _path_cost(known, cells, *self._cost_args(known, cost)) \
                        <= float(field.bound[start]) * (1.0 + _FIELD_TOL) + _FIELD_TOL:
                    out.append((int(cells[-1]), self._waypoints(known, x, y, cells, cost)))
                    self._last_from_field = len(robots) == 1
                    continue
            bound = _NO_BOUND
            if guided:
                bound = field.bound if field is not None else (rec.field.bound if rec.field is not None else _NO_BOUND)
            t, n = self._search_cost(known, fr_bits, np.array([start], dtype=np.int64), 1, cost, bound)
            if guided:
                rec.work += max(int(n) - _CHEAP, 0)
                if cost.inflated:
                    rec.costed_work[key] = rec.costed_work.get(key, 0) + max(int(n) - _CHEAP, 0)
            if t < 0:
                out.append((-1, None))
                continue
            goal = self._goal_of(known, int(t), start, cost)
            out.append((int(t), self._waypoints(known, x, y, _trace(self._parent, goal), cost)))
        if guided and cost.inflated:
            if rec.costed_work.get(key, 0) >= (_FIELD_RENT * field.size if field is not None else _FIRST_FIELD):
                self._build_costed_field(rec, fr_bits, frontier_cells, cost)
        elif guided and rec.work >= (_FIELD_RENT * rec.field.size if rec.field is not None else _FIRST_FIELD):
            self._build_field(rec, fr_bits, frontier_cells)
        return out

    def _build_costed_field(self, rec: "_FieldRecord", fr_bits: np.ndarray, frontier_cells: np.ndarray | None,
                            cost: PathCost) -> None:
        """A frontier field on the clearance ``cost``: one search from every frontier cell.

        Its answer for a start cell (the descent to a frontier cell that is still one) is taken
        only while the descent costs today what it cost at the build, within :data:`_FIELD_TOL`:
        clearances only shrink, so every cost only grows, and the field's costs stay lower bounds
        of the cost to a closest frontier by the argument of :mod:`troopers.frontier_field`; a
        descent that still costs its bound is then a cheapest path. Its costs guide A* after."""
        if frontier_cells is None:
            frontier_cells = np.flatnonzero(unpack(fr_bits, self.shape[1]))
        key = (cost.radius, cost.weight)
        _, size = self._search_cost(rec.known, fr_bits, np.asarray(frontier_cells, dtype=np.int64), 0, cost)
        old = rec.costed.get(key)
        n = rec.known.size
        codes = old.codes if old is not None else np.empty(n, dtype=np.uint8)
        bound = old.bound if old is not None else np.empty(n, dtype=np.float32)
        encode_field(self._parent, self._state, np.int64((self._sid << 32) - 1), self.shape[1], codes, self._dist, bound)
        rec.costed[key] = FrontierField(rec.known, codes, bound, max(int(size), 1))
        rec.costed_work[key] = 0
        self.fields_built += 1

    def _next_base(self) -> int:
        """The ``base`` of a new search (see :func:`_dijkstra`)."""
        self._sid += 1
        if self._sid >= _MAX_SID:
            self._state[:] = 0
            self._sid = 1
        return self._sid << 32

    def _search(self, known: np.ndarray, fr_bits: np.ndarray, starts: np.ndarray, stop: bool) -> int:
        base = self._next_base()
        # the kernel reads the maps as flat arrays (no copy unless a caller passes a strided view)
        return int(_dijkstra(np.ascontiguousarray(known), np.ascontiguousarray(fr_bits), starts, stop, self._dist,
                             self._parent, self._state, base, self._queue))

    def _reached(self) -> np.ndarray:
        """Mask of the flat cells the last search reached (settled or still in its heap)."""
        return self._state >= (self._sid << 32) - 1

    def nearest_frontier(self, known: np.ndarray, fr_bits: np.ndarray, start_rc: tuple[int, int]) -> int:
        """Flat index of the frontier cell closest by path length from ``start_rc``, or -1."""
        return self._search(known, fr_bits, np.array([start_rc[0] * self.shape[1] + start_rc[1]]), True)

    def any_reachable_frontier(self, known: np.ndarray, fr_bits: np.ndarray, cells_rc: np.ndarray) -> bool:
        """True when some frontier cell can be reached from any of the cells ``cells_rc (n, 2)``."""
        starts = np.asarray(cells_rc[:, 0] * self.shape[1] + cells_rc[:, 1], dtype=np.int64)
        return self._search(known, fr_bits, starts, True) >= 0

    def path_to(self, target: int) -> np.ndarray:
        """Flat cell indices from the last search's start to ``target`` (inclusive)."""
        return _trace(self._parent, target)

    def distance_to(self, target: int) -> float:
        """Path length in cells from the last search's start to a settled ``target``."""
        return float(self._dist[target])

    def plan(
        self, known: np.ndarray, fr_bits: np.ndarray, xy: tuple[float, float], cost: PathCost | None = None
    ) -> tuple[int, np.ndarray | None]:
        """Nearest frontier from the point ``xy`` (cell coordinates) and the shortened path to it.

        Returns ``(target, waypoints)``; ``(-1, None)`` when no frontier is reachable. The answer
        comes from the belief's frontier field when that still has an exact one (see
        :mod:`troopers.frontier_field`), otherwise from a search (A* guided by the field where
        there is one); a field is (re)built once the searches of this belief have settled
        ``_FIELD_RENT`` times more cells (beyond ``_CHEAP`` each) than the last build did. Of
        several equally close frontier cells, which one is taken depends on what answered.
        With a ``cost`` (:class:`PathCost`) that is not plain, "closest" is by that cost and the
        path may end at a view pose of the target (:meth:`plan_many`).
        """
        return self.plan_many(known, fr_bits, np.array([xy], dtype=np.float64), np.zeros(1, dtype=np.int64),
                              cost=cost)[0]

    # ------------------------------------------------------------------ frontier fields
    def _record(self, known: np.ndarray) -> "_FieldRecord":
        """The field bookkeeping of the belief array ``known`` (the few most recent ones kept)."""
        for k, rec in enumerate(self._fields):
            if rec.known is known:
                if k:
                    self._fields.insert(0, self._fields.pop(k))
                return rec
        rec = _FieldRecord(known)
        self._fields.insert(0, rec)
        del self._fields[_FIELDS_KEPT:]
        return rec

    def _build_field(self, rec: "_FieldRecord", fr_bits: np.ndarray, frontier_cells: np.ndarray | None) -> None:
        """Search from every frontier cell of ``rec.known`` at once and keep the result."""
        if frontier_cells is None:
            frontier_cells = np.flatnonzero(unpack(fr_bits, self.shape[1]))
        starts = np.asarray(frontier_cells, dtype=np.int64)
        base = self._next_base()
        _, size = _search_cells(rec.known, fr_bits, starts, 0, self._dist, self._parent, self._state, base,
                                self._queue, np.inf, _UNBOUNDED)
        if rec.field is None:
            codes, bound = np.empty(rec.known.size, dtype=np.uint8), np.empty(rec.known.size, dtype=np.float32)
        else:
            codes, bound = rec.field.codes, rec.field.bound
        encode_field(self._parent, self._state, base - 1, self.shape[1], codes, self._dist, bound)
        rec.field = FrontierField(rec.known, codes, bound, max(size, 1))
        rec.work = 0
        self.fields_built += 1

    def plan_many(
        self, known: np.ndarray, fr_bits: np.ndarray, xy: np.ndarray, robots: np.ndarray,
        frontier_cells: np.ndarray | None = None, cost: PathCost | None = None,
    ) -> list[tuple[int, np.ndarray | None]]:
        """:meth:`plan` for the robots ``robots`` at ``xy[robots]`` (cell coordinates), all
        sharing the map ``known``, in one compiled call; one ``(target, waypoints)`` per robot.

        ``fr_bits`` is the frontier bitmap of ``known`` (:attr:`~troopers.belief.BeliefMap.frontier_bits`).
        Given ``frontier_cells`` (the flat indices of its frontier cells), the robots the
        field cannot answer share one search from all frontier cells, which is cheaper than a
        search per robot when many replan at once (a team whose common target was just seen);
        it is given up after as many cells per robot as their own searches have settled lately,
        and the robots it did not reach search on their own (:func:`_plan_many`). Where shared
        searches do not pay (robots far apart, a long frontier), they are tried ever more rarely
        (:meth:`_FieldRecord.shared_paid`).

        A ``cost`` that is not plain (:class:`PathCost`: clearance, view poses) takes the target
        of least cost, one search per robot (:meth:`_plan_costed`); the target returned is
        still the frontier cell, the way points may end at its view pose.
        """
        robots = np.asarray(robots, dtype=np.int64)
        if len(robots) == 0:
            return []
        known = np.ascontiguousarray(known)
        fr_bits = np.ascontiguousarray(fr_bits)
        rec = self._record(known)
        if cost is not None and not cost.plain:
            return self._plan_costed(known, fr_bits, np.ascontiguousarray(xy, dtype=np.float64), robots, cost, rec,
                                     frontier_cells)
        codes, bound = (rec.field.codes, rec.field.bound) if rec.field is not None else (_NO_FIELD, _NO_BOUND)
        if self._sid + len(robots) + 2 >= _MAX_SID:
            self._state[:] = 0
            self._sid = 0
        base = (self._sid + 1) << 32
        self._sid += len(robots) + 2
        if frontier_cells is not None:
            frontier_cells = np.asarray(frontier_cells, dtype=np.int64)
        share = frontier_cells is not None and rec.shared_skip == 0
        rec.shared_skip = max(0, rec.shared_skip - 1)
        sources = frontier_cells if frontier_cells is not None else _NO_SOURCES
        targets, offsets, wps, settled, shared, n_shared = _plan_many(
            known, fr_bits, np.ascontiguousarray(xy, dtype=np.float64), robots, self._dist, self._parent,
            self._state, base, self._queue, codes, bound, sources, share, self._marks(), int(rec.search_cost),
            rec.field.size // _OWN_SHARE if rec.field is not None and frontier_cells is not None else _UNBOUNDED,
            self._ring)
        if shared:
            rec.shared_paid(shared, n_shared)
        own = settled[settled > 0]
        if len(own):
            rec.search_cost = 0.5 * rec.search_cost + 0.5 * float(own.mean())
        self._last_from_field = len(robots) == 1 and targets[0] >= 0 and settled[0] == 0
        rec.work += int(np.maximum(settled - _CHEAP, 0).sum())
        if rec.work >= (_FIELD_RENT * rec.field.size if rec.field is not None else _FIRST_FIELD):
            self._build_field(rec, fr_bits, frontier_cells)
        return [(int(t), wps[offsets[k] : offsets[k + 1]] if t >= 0 else None) for k, t in enumerate(targets)]

    def distances(self, known: np.ndarray, start_rc: tuple[int, int]) -> np.ndarray:
        """Full Dijkstra reference: path lengths (cells) to every cell, ``inf`` where unreached."""
        no_frontier = bitmap(self.shape)
        self._search(known, no_frontier, np.array([start_rc[0] * self.shape[1] + start_rc[1]]), False)
        out = np.where(self._reached(), self._dist, np.inf)
        return out.reshape(self.shape)

    # ---------------------------------------------------------- searches towards given cells
    def _marks(self) -> np.ndarray:
        """An all-zero bitmap (allocated on first use), marked only during a search towards given cells."""
        if getattr(self, "_mark", None) is None:
            self._mark = bitmap(self.shape)
        return self._mark

    def _start(self, xy: tuple[float, float]) -> np.ndarray:
        return np.array([int(math.floor(xy[1])) * self.shape[1] + int(math.floor(xy[0]))], dtype=np.int64)

    def nearest_target(self, known: np.ndarray, targets: np.ndarray, xy: tuple[float, float],
                       cost: PathCost | None = None) -> int:
        """Position in ``targets`` (flat cells) of the one closest by path length (or of least
        ``cost``) from the point ``xy`` (cell coordinates), or -1 when none is reachable. The
        search stops at the first target it settles; :meth:`distance_to` and
        :meth:`waypoints_to` then read it."""
        mark = self._marks()
        w = self.shape[1]
        targets = np.asarray(targets, dtype=np.int64)
        set_bits(mark, targets // w, targets % w)
        try:
            if cost is not None and not cost.plain:
                found = self._search_cost(np.ascontiguousarray(known), mark, self._start(xy), 1, cost)[0]
            else:
                found = self._search(known, mark, self._start(xy), True)
            return -1 if found < 0 else int(np.flatnonzero(targets == found)[0])
        finally:
            mark[targets // w, (targets % w) >> 3] = 0

    def distances_within(
        self, known: np.ndarray, targets: np.ndarray, xy: tuple[float, float], radius: float = math.inf,
        cost: PathCost | None = None,
    ) -> np.ndarray:
        """Path lengths (cells; with a ``cost``, its cost) from the point ``xy`` to the flat
        cells ``targets``: the search settles only the cells within ``radius``, so farther or
        unreachable targets get ``inf``. :meth:`waypoints_to` then works for every target with
        a finite distance."""
        if cost is not None and not cost.plain:
            self._search_cost(np.ascontiguousarray(known), self._marks(), self._start(xy), 0, cost,
                              max_cost=float(radius))
            base = self._sid << 32
            return np.where(self._state[targets] == base - 1, self._dist[targets], np.inf)
        base = self._next_base()
        _dijkstra(np.ascontiguousarray(known), self._marks(), self._start(xy), False, self._dist, self._parent,
                  self._state, base, self._queue, float(radius))
        return np.where(self._state[targets] == base - 1, self._dist[targets], np.inf)

    def waypoints_to(self, known: np.ndarray, xy: tuple[float, float], target: int,
                     cost: PathCost | None = None) -> np.ndarray:
        """Shortened way points from the point ``xy`` to ``target``, reached by the last search;
        with a ``cost``, shortened keeping the margin, and ending at the target's view pose
        when it asks for view poses (the last search must then have been under that cost)."""
        known = np.ascontiguousarray(known)
        goal = target if cost is None else self._goal_of(known, int(target), int(self._start(xy)[0]), cost)
        return self._waypoints(known, float(xy[0]), float(xy[1]), _trace(self._parent, goal), cost)
