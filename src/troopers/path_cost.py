"""Path costs beside length: clearance from walls and view-pose targets (:class:`PathCost`).

*Clearance* is costmap inflation, the idea of the inflation layer of the ROS navigation
``costmap_2d``: a cell at distance ``d`` (cells, centre to centre) from its nearest known occupied
cell (or the map's edge) costs ``weight * max(0, 1 - d / radius)`` extra per unit of length, a step
``u -> v`` of length ``l`` costs ``l (1 + (p(u) + p(v)) / 2)``, and the search is exact on that cost
(Dijkstra on a bucket queue; A* on a heap where a field guides it). Unknown cells are not obstacles
for the clearance (they are never entered either); since occupied cells only appear, a cell's
clearance is final once no unknown cell lies closer than its nearest obstacle, and it is computed
lazily, only for the cells a search reaches, and cached once final (:func:`_clear_d2`).
Line-of-sight shortening then keeps a shortcut only where it comes no closer to walls than the
stretch of path it replaces. *View poses*: a frontier target is seen from a cell within ``view``
cells of each of its unknown neighbours with a line of sight over known-free cells; the path ends
at the closest such cell the search settled (:func:`_view_pose`).

References
----------
D. V. Lu, D. Hershberger, W. D. Smart, "Layered costmaps for context-sensitive navigation",
IROS 2014 (the inflation layer of ROS ``costmap_2d``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .bitmap import bit
from .grid_search import _SQRT2, _grown_ring, _neighbours, _visible
from .segment import EPS_PLAN, NO_HIT, segment_hit

__all__ = ["PathCost", "shorten_clear", "disc_offsets"]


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
        if goals == 1 and bit(goal, u):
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
            if goals == 1 and bit(goal, u) and (best < 0 or du < dist[best] or (du == dist[best] and u < best)):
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
    kx = abs(ex - cx) if sx != 0 else 0  # (bounded, as in troopers.segment.segment_hit)
    ky = abs(ey - cy) if sy != 0 else 0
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
