"""Shared machinery of planned robots: frontier targets, shortest paths to them, when to replan.

A planned robot travels along a shortest path to a frontier target and replans only when it has
no target, its target stops being a frontier, or it has reached the end of its path; so it never
waits on a frontier (docs/model.md). The paper's leaders (Renzaglia & Martinelli 2010, section
III-A) and the ``nearest`` baseline take the closest frontier cell; ``random`` and ``utility``
choose among frontier *targets*, one representative cell per piece of frontier
(:func:`frontier_targets`), by overriding :meth:`FrontierChaser.choose`.

Every planned strategy takes the path options of :class:`PathOptions` (``clearance``,
``clearance_weight``, ``view_poses``, ``view_margin``; see :mod:`troopers.planning`). With view
poses a robot's path ends where it sees its target's unknown neighbours; if it arrives there and
the target is still a frontier (the scan missed it), its next path to that target goes to the
target cell itself, so it cannot wait on a frontier.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from ..belief import BeliefMap
from ..errors import ScenarioError
from ..planning import PathCost
from ..protocol import Action
from ..team import by_team
from ..view import BeliefView
from .reconnect import Reconnection

if TYPE_CHECKING:
    from ..view import Route, TeamView

__all__ = ["FrontierChaser", "PlannedTeam", "PathOptions", "frontier_targets", "nearest_plan"]

CLEARANCE_MAX = 2.0  # m: largest inflation radius (a cell's clearance scans a disc of this radius)
_FACED = math.radians(2.0)  # a heading within this of the direction to face has turned
WEIGHT_MAX = 100.0  # largest clearance weight


def _number(key: str, value: object, low: float, high: float, unit: str) -> float:
    if (not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value)
            or not low <= value <= high):
        raise ScenarioError(f"{key} = {value!r}: must be a number from {low:g} to {high:g}{unit}")
    return float(value)


@dataclass(frozen=True)
class PathOptions:
    """How a planned robot's paths are made (validated strategy parameters).

    Attributes
    ----------
    clearance
        Inflation radius [m] (0 to 2; 0: plain shortest paths): cells closer than this to a
        known wall cost extra.
    clearance_weight
        Extra cost per metre of path at a wall (0 to 100), falling linearly to 0 at
        ``clearance``; 0: plain shortest paths.
    view_poses
        Paths end at the closest cell that sees the target's unknown neighbours within
        ``sensor_range - view_margin``, not at the target cell.
    view_margin
        Metres kept off the sensor range for view poses (0 to the sensor range).
    """

    clearance: float = 0.0
    clearance_weight: float = 10.0
    view_poses: bool = False
    view_margin: float = 0.25

    def __post_init__(self) -> None:
        object.__setattr__(self, "clearance", _number("clearance", self.clearance, 0.0, CLEARANCE_MAX, " (metres)"))
        object.__setattr__(self, "clearance_weight",
                           _number("clearance_weight", self.clearance_weight, 0.0, WEIGHT_MAX, ""))
        if not isinstance(self.view_poses, bool):
            raise ScenarioError(f"view_poses = {self.view_poses!r}: must be true or false")
        object.__setattr__(self, "view_margin", _number("view_margin", self.view_margin, 0.0, math.inf, " (metres)"))

    def cost(self, view: "TeamView") -> PathCost | None:
        """The planner's cost for a run (None: the plain shortest paths)."""
        if self.view_poses and self.view_margin >= view.sensor_range:
            raise ScenarioError(f"view_margin = {self.view_margin}: must be below sensor_range = "
                                f"{view.sensor_range} m (view poses see within sensor_range - view_margin)")
        return view.planning.cost(self.clearance, self.clearance_weight,
                                  self.view_margin if self.view_poses else None)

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


@njit(cache=True)
def _frontier_targets_nd(cells: np.ndarray, shape: np.ndarray, spacing: int) -> np.ndarray:
    """:func:`_frontier_targets` for a map of any dimension (``shape`` its sizes, C order): the
    pieces are those of the full neighbourhood (8 in the plane, 26 in space) cut by cubes of
    ``spacing`` cells."""
    n = cells.shape[0]
    d = shape.shape[0]
    fr_list = np.sort(cells)
    parent = np.arange(n)
    stride = np.ones(d, dtype=np.int64)
    for a in range(d - 2, -1, -1):
        stride[a] = stride[a + 1] * shape[a + 1]
    n_off = 3 ** d
    coord = np.empty(d, dtype=np.int64)
    for k in range(n):
        u = fr_list[k]
        rem = u
        for a in range(d):
            coord[a] = rem // stride[a]
            rem -= coord[a] * stride[a]
        for m in range(n_off // 2 + 1, n_off):  # the neighbours after u in flat order
            code = m
            off = 0
            ok = True
            for a in range(d - 1, -1, -1):
                step = code % 3 - 1
                code //= 3
                c = coord[a] + step
                if c < 0 or c >= shape[a]:
                    ok = False
                    break
                off += step * stride[a]
            if ok:
                j = np.searchsorted(fr_list, u + off)
                if j < n and fr_list[j] == u + off:
                    _union_roots(parent, k, j)
    blocks = np.empty(d, dtype=np.int64)
    for a in range(d):
        blocks[a] = (shape[a] + spacing - 1) // spacing
    n_blocks = 1
    for a in range(d):
        n_blocks *= blocks[a]
    key = np.empty(n, dtype=np.int64)
    for k in range(n):
        rem = fr_list[k]
        b = 0
        for a in range(d):
            c = rem // stride[a]
            rem -= c * stride[a]
            b = b * blocks[a] + c // spacing
        key[k] = _find(parent, k) * n_blocks + b
    order = np.argsort(key, kind="mergesort")
    out = np.empty(n, dtype=np.int64)
    centre = np.empty(d)
    m = 0
    lo = 0
    while lo < n:
        hi = lo
        centre[:] = 0.0
        while hi < n and key[order[hi]] == key[order[lo]]:
            rem = fr_list[order[hi]]
            for a in range(d):
                c = rem // stride[a]
                rem -= c * stride[a]
                centre[a] += c
            hi += 1
        for a in range(d):
            centre[a] /= hi - lo
        best = -1
        best_d = np.inf
        for j in range(lo, hi):  # the member closest to the piece's centroid (ties: lowest cell)
            v = fr_list[order[j]]
            rem = v
            dist = 0.0
            for a in range(d):
                c = rem // stride[a]
                rem -= c * stride[a]
                dist += (c - centre[a]) ** 2
            if dist < best_d or (dist == best_d and v < best):
                best = v
                best_d = dist
        out[m] = best
        m += 1
        lo = hi
    return np.sort(out[:m])


def frontier_targets(belief: "BeliefView | BeliefMap", spacing: int) -> np.ndarray:
    """Frontier targets: one representative cell per piece of frontier (flat indices, sorted).

    The frontier cells are split into their 8-connected components (26-connected in space), and
    each component into the squares (cubes) of a fixed grid of ``spacing`` cells; a piece's representative is its cell closest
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
    cells = np.asarray(belief.frontier_cells() if isinstance(belief, BeliefView) else belief.frontier_flat())
    if len(belief.shape) == 2:  # (the planar kernel: a forward scan instead of a search per neighbour)
        h, w = belief.shape
        return _frontier_targets(cells, h, w, max(1, int(spacing)))
    return _frontier_targets_nd(cells.astype(np.int64), np.array(belief.shape, dtype=np.int64), max(1, int(spacing)))


def nearest_plan(view: "TeamView", robot: int, cost: PathCost | None = None, skip: np.ndarray | None = None
                 ) -> Choice:
    """The closest frontier cell of ``robot`` by path length (or least ``cost``; passing over
    ``skip``) and the route to it (Yamauchi 1998; the paper's leader): ``(-1, None)`` when its map
    has no reachable frontier."""
    route = view.planning.closest_frontier(robot, cost, skip)
    return (-1, None) if route is None else (route.target, route)


def _unknown_directions(known: np.ndarray, v: int) -> list[tuple[float, float]]:
    """Yaw and pitch [rad] from the centre of voxel ``v`` towards each of its unknown face
    neighbours (the yaw NaN for one straight above or below)."""
    nz, ny, nx = known.shape
    z, rem = divmod(int(v), nx * ny)
    y, x = divmod(rem, nx)
    out = []
    for dx, dy, dz in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)):
        i, j, k = x + dx, y + dy, z + dz
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz and known[k, j, i] < 0:
            out.append((math.atan2(dy, dx) if dz == 0 else math.nan, 0.5 * math.pi * dz))
    return out


class FrontierChaser:
    """Per-robot frontier targets and the decision of when to replan.

    :meth:`choose` picks the new targets; here every robot takes its nearest frontier cell.
    ``options`` (:class:`PathOptions`) shape the paths; :attr:`cost` is the planner's cost they
    give for the run (None: plain shortest paths), set at the first :meth:`update`.
    """

    def __init__(self, n_robots: int, options: "PathOptions | None" = None):
        self.target = np.full(n_robots, -1, dtype=np.int64)
        self.options = options or PathOptions()
        self.cost: PathCost | None = None
        self._cost_set = False
        self._posed = np.zeros(n_robots, dtype=bool)  # the route to target ends at a view pose
        self._direct: list[set[int]] = [set() for _ in range(n_robots)]  # targets to approach directly
        self.skip: list[set[int]] = [set() for _ in range(n_robots)]  # in space: targets passed over
        self.facing = np.full((n_robots, 2), math.nan)  # in space: the yaw and pitch turned to at the target
        self.faced = np.zeros(n_robots, dtype=np.int64)  # in space: unknown neighbours of the target faced so far
        self.face = np.full((n_robots, 2), math.nan)  # the headings to turn to this step (NaN: none)
        self.turning = np.zeros(n_robots, dtype=bool)  # the robots turning on the spot this step

    def forget(self, robots: np.ndarray) -> None:
        """Drop the targets of ``robots`` (their next update replans)."""
        self.target[robots] = -1
        self.facing[robots] = math.nan
        self.faced[robots] = 0

    def update(self, view: "TeamView", robots: np.ndarray) -> tuple[dict[int, "Route | np.ndarray"], np.ndarray]:
        """Replan where needed for ``robots``; return new routes and the idle mask (and, in
        space, set :attr:`turning` and :attr:`face` for the robots facing an unresolved target)."""
        if not self._cost_set:
            self.cost, self._cost_set = self.options.cost(view), True
        idle = np.zeros(view.n_robots, dtype=bool)
        paths: dict[int, "Route | np.ndarray"] = {}
        need = robots[self._needs_plan(view, robots)]
        if view.dimension == 3:
            need = self._turn_at_unresolved(view, need)
        if self.cost is not None and self.cost.view > 0:
            self._arrived_at_poses(view, need)
        self.target[need] = -1
        for i, (target, route) in self.choose(view, need).items():
            if self.cost is not None and self.cost.view > 0 and target >= 0 and route is not None:
                route = self._direct_if_seen(view, i, target, route)
            self.target[i] = target
            if target < 0 or route is None:
                idle[i] = True
                paths[i] = np.empty((0, view.dimension))
            else:
                paths[i] = route
        return paths, idle

    def _turn_at_unresolved(self, view: "TeamView", need: np.ndarray) -> np.ndarray:
        """In space a cone may arrive at its target and not see the unknown beyond it: a robot of
        ``need`` whose target is still a frontier turns on the spot to face each unknown face
        neighbour of the target in turn (:attr:`face`, :attr:`turning`), and a target still a
        frontier after that is passed over by its later searches (:attr:`skip`), so no robot
        waits on a frontier forever. Returns the robots of ``need`` that replan."""
        self.face[:] = math.nan
        self.turning[:] = False
        yaw, pitch = view.yaw, view.pitch
        replan = []
        for i in need.tolist():
            t = int(self.target[i])
            belief = view.belief_of(i)
            if t >= 0 and bool(belief.frontier_at(t)):  # arrived (its path is done): face the unknown
                if math.isnan(self.facing[i, 1]):
                    where = _unknown_directions(belief.known, t)
                    if where and self.faced[i] < 6:
                        to_yaw, to_pitch = where[self.faced[i] % len(where)]
                        self.facing[i] = (yaw[i] if math.isnan(to_yaw) else to_yaw), to_pitch
                if not math.isnan(self.facing[i, 1]):
                    off = abs((yaw[i] - self.facing[i, 0] + math.pi) % (2 * math.pi) - math.pi)
                    if max(off, abs(pitch[i] - self.facing[i, 1])) > _FACED:
                        self.face[i] = self.facing[i]
                    else:  # turned: sensed this way; the next unknown neighbour, if any
                        self.facing[i] = math.nan
                        self.faced[i] += 1
                    self.turning[i] = True
                    continue
                self.skip[i].add(t)  # faced every unknown neighbour: pass the target over
            self.facing[i] = math.nan
            self.faced[i] = 0
            replan.append(i)
        return np.array(replan, dtype=np.int64)

    def skip_of(self, robot: int) -> np.ndarray | None:
        """The targets ``robot`` passes over (:attr:`skip`) as flat cells; None: none."""
        skip = self.skip[robot]
        return np.fromiter(skip, dtype=np.int64, count=len(skip)) if skip else None

    def skipped(self, robots: np.ndarray) -> dict[int, np.ndarray] | None:
        """:meth:`skip_of` for each of ``robots``, for the planner; None: none passes over any."""
        out = {i: self.skip_of(i) for i in np.asarray(robots).tolist() if self.skip[i]}
        return out or None

    def heading(self, view: "TeamView", idle: np.ndarray) -> dict[str, np.ndarray]:
        """The :class:`~troopers.policies.Action` fields that turn the robots in space (the
        headings to face; the robots turning or idle hover); none in the plane."""
        if view.dimension != 3:
            return {}
        return {"face_yaw": self.face[:, 0].copy(), "face_pitch": self.face[:, 1].copy(),
                "hover": self.turning | idle}

    def _arrived_at_poses(self, view: "TeamView", robots: np.ndarray) -> None:
        """Remember the targets that are still frontiers though the robot reached their view pose."""
        for i in robots.tolist():
            t = int(self.target[i])
            if t >= 0 and self._posed[i] and view.path_remaining[i] == 0 and view.belief_of(i).frontier_at(t):
                self._direct[i].add(t)

    def _direct_if_seen(self, view: "TeamView", i: int, target: int, route: "Route") -> "Route | None":
        """The route to ``target`` itself where a view pose of it did not resolve it; marks
        whether the route ends at a view pose."""
        if target in self._direct[i]:
            cost = self.cost
            plain = PathCost(cost.radius, cost.weight, 0.0) if cost is not None else None
            route = view.planning.route_to(i, target, None if plain is None or plain.plain else plain) or route
        end = route.waypoints[-1] if len(route.waypoints) else None
        centre = view.cell_centres(np.array([target]))[0]
        self._posed[i] = end is not None and not np.allclose(end, centre)
        return route

    def choose(self, view: "TeamView", robots: np.ndarray) -> dict[int, Choice]:
        """New ``(target, route)`` for each of ``robots`` (which have no target now); target -1
        means: no reachable frontier. Other robots keep ``self.target``."""
        routes = view.planning.closest_frontiers(robots, self.cost, self.skipped(robots))
        return {i: (-1, None) if r is None else (r.target, r) for i, r in routes.items()}

    def _needs_plan(self, view: "TeamView", robots: np.ndarray) -> np.ndarray:
        tgt = self.target[robots]
        still = np.zeros(len(robots), dtype=bool)
        for t, at in by_team(view.team[robots], np.flatnonzero(tgt >= 0), view.n_teams):
            still[at] = view.belief(t).frontier_at(tgt[at])
        return ~still | (view.path_remaining[robots] == 0)


class PlannedTeam:
    """A strategy in which every active robot travels to the targets of one chaser.

    :attr:`paths` (:class:`PathOptions`) are its path options; a subclass that takes them as
    parameters sets it in its ``__init__``.
    """

    name = "planned"
    paths = PathOptions()
    reconnect_after = math.inf  # s: the reconnection rule (troopers.policies.reconnect); inf: off

    def chaser(self, view: "TeamView", rng: np.random.Generator) -> FrontierChaser:
        """The chaser of a new episode."""
        return FrontierChaser(view.n_robots, self.paths)

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        self.paths.cost(view)  # a view margin beyond the sensor range fails here, before the first step
        self._chaser = self.chaser(view, rng)
        self._back = Reconnection(view.n_robots, self.reconnect_after) if math.isfinite(self.reconnect_after) else None

    def act(self, view: "TeamView") -> Action:
        follow = view.active.copy()
        chaser = self._chaser
        routes = {} if self._back is None else self._back.update(view, chaser)
        explore = follow if self._back is None else follow & ~self._back.returning
        paths, idle = chaser.update(view, np.flatnonzero(explore))
        paths.update(routes)
        return Action(follow=follow & ~idle & ~chaser.turning, paths=paths, idle=idle, **chaser.heading(view, idle))
