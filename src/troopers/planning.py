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

Two options change the paths (:class:`~troopers.path_cost.PathCost`: clearance from walls and
view-pose targets; off by default, so the paper's leader is unchanged). With either option each
robot searches on its own: no frontier-field answers and no shared search (their distances are
plain lengths), though a field's distances still guide A* under clearance alone (they stay lower
bounds of any inflated cost).

References
----------
E. W. Dijkstra, "A note on two problems in connexion with graphs", 1959.
P. E. Hart, N. J. Nilsson, B. Raphael, "A formal basis for the heuristic determination of
minimum cost paths", 1968.
B. Yamauchi, "Frontier-based exploration using multiple robots", Agents 1998.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from .bitmap import bit, bitmap, clear_bit, set_bit, set_bits, unpack
from .frontier_field import FrontierField, descend, encode_field
from .grid_search import _UNBOUNDED, _dijkstra, _search_cells, _search_guided, _trace, shorten
from .path_cost import PathCost, _path_cost, _search_costed, _search_costed_dial, _view_pose, disc_offsets, shorten_clear

if TYPE_CHECKING:
    from .belief import BeliefMap

__all__ = ["Planner", "PathCost", "shorten", "shorten_clear"]

_MAX_SID = 1 << 30  # search ids before the state array is cleared (state values stay < 2**62)
_QUEUE = 1 << 15  # entries per bucket of a planner's queue buffer: a bucket holds about one wavefront
_CHEAP = 4096  # cells a search may settle without counting as work a frontier field could save
_FIRST_FIELD = 1 << 20  # work (cells settled beyond _CHEAP) before the first field of a belief
_FIELD_RENT = 2  # a field is rebuilt after searches settled this many times the cells its build did
_FIELDS_KEPT = 4  # belief arrays whose fields a planner keeps (one per recent sub-team)
_NO_FIELD = np.empty(0, dtype=np.uint8)
_NO_BOUND = np.empty(0, dtype=np.float32)
_NO_SOURCES = np.empty(0, dtype=np.int64)
_NO_CLR = np.empty(0, dtype=np.int32)
_NO_OFF = np.empty(0, dtype=np.int64)
_SHARED_BACKOFF_MAX = 64  # most calls a shared search that did not pay is left out
_OWN_SHARE = 4  # robots' own A* searches of one call expand at most a field's cells / this (then one shared search)
_FIELD_TOL = 1e-6  # relative slack of a costed field's answer against its bound (float32 rounding, sum order)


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
    n = robots.shape[0]
    goals = np.int64(0)  # (typed: a literal would compile _search_cells once more)
    for k in range(n):
        if pending[k] and not bit(mark, starts[k]):
            set_bit(mark, starts[k])
            goals += 1
    _, settled = _search_cells(known, mark, sources, goals, dist, parent, state, base, queue, np.inf, budget)
    answered = 0
    for k in range(n):
        clear_bit(mark, starts[k])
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
            frontier_cells = np.flatnonzero(unpack(fr_bits, self.shape))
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

    def any_reachable_frontier(self, belief: "BeliefMap", positions: np.ndarray) -> bool:
        """True when some frontier cell of ``belief`` can be reached from any of ``positions``
        (``(n, 2)`` cell coordinates; the termination test)."""
        cells = np.floor(positions).astype(np.int64)
        return self._search(belief.known, belief.frontier_bits, cells[:, 1] * self.shape[1] + cells[:, 0], True) >= 0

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
            frontier_cells = np.flatnonzero(unpack(fr_bits, self.shape))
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
        targets = np.asarray(targets, dtype=np.int64)
        set_bits(mark, targets)
        try:
            if cost is not None and not cost.plain:
                found = self._search_cost(np.ascontiguousarray(known), mark, self._start(xy), 1, cost)[0]
            else:
                found = self._search(known, mark, self._start(xy), True)
            return -1 if found < 0 else int(np.flatnonzero(targets == found)[0])
        finally:
            mark[targets >> 3] = 0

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
