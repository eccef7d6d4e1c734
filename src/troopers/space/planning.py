"""3-D planning for a MAV team: the exact segment-against-voxels test, the leader's search for
its closest frontier voxel and the shortening of the path it finds.

The leader of Renzaglia & Martinelli (SSRR 2010, section III-A) drives to its closest frontier
by path length along a shortest collision-free path. In 3-D the path runs over the voxels the
sub-team knows free inside the flight band, 26-connected with Euclidean step costs (1, sqrt 2 and
sqrt 3 voxel sides). A diagonal step is taken only when every voxel it sweeps is known free (the
face and edge neighbours between its two ends), so a path never cuts a corner or an edge. The
search is Dijkstra's on a binary heap that stops at the first frontier voxel it settles: its cost
grows with the known volume around the leader, not with the scene. Its buffers (distances,
parents, a generation stamp per voxel) are allocated once per scene and never cleared: a voxel's
entries count only when its stamp holds the current search's generation.

The voxel path is then shortened by line of sight (string pulling) over known-free voxels with
the same exact traversal that clips the motion (:func:`troopers.segment.segment_hit3`, after Amanatides & Woo), so
a planned straight segment is never refused by the motion check.

Conventions: voxel arrays are indexed ``[z, y, x]`` and flat indices are ``(z * ny + y) * nx + x``;
positions are float voxel coordinates ``(x, y, z)`` (the voxel ``[k, j, i]`` spans
``[i, i + 1) x [j, j + 1) x [k, k + 1)``); the flight band is the inclusive layer range
``(k_lo, k_hi)``: a voxel outside it, or outside the array, blocks.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010, section III-A.
E. W. Dijkstra, "A note on two problems in connexion with graphs", Numerische Mathematik 1959.
J. Amanatides and A. Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from ..errors import ScenarioError
from ..segment import EPS_PLAN, segment_free3
from ..view import Route, read_only

if TYPE_CHECKING:
    from scipy.sparse import csr_matrix

__all__ = ["shorten3", "is_frontier3", "Planner3D", "Route3",
           "neighbour_graph",
           "PLANNER_BYTES_PER_VOXEL", "VoxelPlanning", "discount3"]

# The 26 steps ordered by their number of non-zero components (faces, edges, corners), so that the
# voxels a diagonal step sweeps are decided before the step itself.
_STEPS = np.array(sorted(((dx, dy, dz) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
                          if (dx, dy, dz) != (0, 0, 0)), key=lambda s: (sum(map(abs, s)), s[2], s[1], s[0])),
                  dtype=np.int64)
_STEP_LEN = np.sqrt(np.abs(_STEPS).sum(axis=1)).astype(np.float64)


def _sub_steps() -> np.ndarray:
    """For each step, the positions in :data:`_STEPS` of the steps with one non-zero component
    fewer (the sweep's voxels one level down; -1 pads)."""
    index = {tuple(s): k for k, s in enumerate(_STEPS.tolist())}
    out = np.full((26, 3), -1, dtype=np.int64)
    for k, s in enumerate(_STEPS.tolist()):
        m = 0
        for a in range(3):
            if s[a] != 0 and sum(map(abs, s)) > 1:
                t = list(s)
                t[a] = 0
                out[k, m] = index[tuple(t)]
                m += 1
    return out


_SUBS = _sub_steps()
_NO_PARENT = 255  # the parent code of a search's start voxels


# ------------------------------------------------------------------------------ the search
@njit(cache=True)
def is_frontier3(known: np.ndarray, k_lo: int, k_hi: int, x: int, y: int, z: int) -> bool:
    """Whether the voxel ``[z, y, x]`` is a frontier voxel: known free, inside the flight band,
    with an unknown 6-neighbour (inside the array)."""
    nz, ny, nx = known.shape
    if x < 0 or y < 0 or z < 0 or x >= nx or y >= ny or z >= nz or z < k_lo or z > k_hi:
        return False
    if known[z, y, x] != 0:
        return False
    return ((x > 0 and known[z, y, x - 1] == -1) or (x + 1 < nx and known[z, y, x + 1] == -1)
            or (y > 0 and known[z, y - 1, x] == -1) or (y + 1 < ny and known[z, y + 1, x] == -1)
            or (z > 0 and known[z - 1, y, x] == -1) or (z + 1 < nz and known[z + 1, y, x] == -1))


@njit(cache=True)
def _heap_push(hk: np.ndarray, hv: np.ndarray, size: int, key: float, v: int) -> int:
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= key:
            break
        hk[i] = hk[p]
        hv[i] = hv[p]
        i = p
    hk[i] = key
    hv[i] = v
    return size + 1


@njit(cache=True)
def _heap_pop(hk: np.ndarray, hv: np.ndarray, size: int) -> tuple[float, int, int]:
    key = hk[0]
    v = hv[0]
    size -= 1
    if size > 0:
        lk = hk[size]
        lv = hv[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and hk[c + 1] < hk[c]:
                c += 1
            if hk[c] >= lk:
                break
            hk[i] = hk[c]
            hv[i] = hv[c]
            i = c
        hk[i] = lk
        hv[i] = lv
    return key, v, size


@njit(cache=True)
def _in_sorted(a: np.ndarray, v: int) -> bool:
    k = np.searchsorted(a, v)
    return k < a.shape[0] and a[k] == v


@njit(cache=True)
def _search(known: np.ndarray, k_lo: int, k_hi: int, starts: np.ndarray, stop_at_frontier: bool,
            skip: np.ndarray, goals: np.ndarray, radius: float, resolution: float, dist: np.ndarray,
            parent: np.ndarray, stamp: np.ndarray, gen: int, hk: np.ndarray, hv: np.ndarray, steps: np.ndarray,
            step_len: np.ndarray, subs: np.ndarray) -> tuple[int, int, np.ndarray, np.ndarray]:
    """Dijkstra over known-free band voxels from ``starts`` (flat indices, distance 0), settling
    voxels up to ``radius`` [m]. With ``stop_at_frontier`` it stops at the first frontier voxel it
    settles that is not in ``skip`` (sorted flat indices), or, when ``goals`` (sorted flat
    indices) is not empty, at the first of them it settles. ``stamp[v] == 2 gen`` marks a reached
    voxel (``dist``, ``parent`` valid), ``2 gen + 1`` a settled one. Returns the voxel it stopped
    at (-1: none), the number of voxels settled and the heap arrays (grown when they had to be)."""
    nz, ny, nx = known.shape
    plane = nx * ny
    reached = 2 * gen
    settled = reached + 1
    size = 0
    for s in range(starts.shape[0]):
        v = starts[s]
        if stamp[v] != reached:
            stamp[v] = reached
            dist[v] = 0.0
            parent[v] = _NO_PARENT
            size = _heap_push(hk, hv, size, 0.0, v)
    ok = np.zeros(26, dtype=np.bool_)
    n_settled = 0
    while size > 0:
        d, u, size = _heap_pop(hk, hv, size)
        if stamp[u] != reached or d > dist[u]:
            continue  # settled already, or a stale entry
        if d > radius:
            break
        stamp[u] = settled
        n_settled += 1
        z = u // plane
        y = (u - z * plane) // nx
        x = u - z * plane - y * nx
        if stop_at_frontier:
            if goals.shape[0] > 0:
                if _in_sorted(goals, u):
                    return u, n_settled, hk, hv
            elif is_frontier3(known, k_lo, k_hi, x, y, z) and (skip.shape[0] == 0 or not _in_sorted(skip, u)):
                return u, n_settled, hk, hv
        if size + 26 > hk.shape[0]:  # room for every neighbour's push
            grown_k = np.empty(2 * hk.shape[0] + 26)
            grown_v = np.empty(2 * hk.shape[0] + 26, dtype=np.int64)
            grown_k[:size] = hk[:size]
            grown_v[:size] = hv[:size]
            hk = grown_k
            hv = grown_v
        for k in range(26):
            ax = x + steps[k, 0]
            ay = y + steps[k, 1]
            az = z + steps[k, 2]
            free = (0 <= ax < nx and 0 <= ay < ny and k_lo <= az <= k_hi and 0 <= az < nz
                    and known[az, ay, ax] == 0)
            for m in range(3):
                if subs[k, m] >= 0 and not ok[subs[k, m]]:
                    free = False
            ok[k] = free
            if not free:
                continue
            w = u + steps[k, 0] + steps[k, 1] * nx + steps[k, 2] * plane
            if stamp[w] == settled:
                continue
            nd = d + step_len[k] * resolution
            if stamp[w] != reached or nd < dist[w]:
                stamp[w] = reached
                dist[w] = nd
                parent[w] = k  # the step that reached it (1 byte a voxel, not a voxel index)
                size = _heap_push(hk, hv, size, nd, w)
    return -1, n_settled, hk, hv


@njit(cache=True)
def _trace(parent: np.ndarray, target: int, shape: tuple[int, int, int], steps: np.ndarray) -> np.ndarray:
    """The voxels from the search's start to ``target`` (flat indices), following the steps
    recorded in ``parent``."""
    nz, ny, nx = shape
    plane = nx * ny
    n = 1
    v = target
    while parent[v] != _NO_PARENT:
        k = parent[v]
        v -= steps[k, 0] + steps[k, 1] * nx + steps[k, 2] * plane
        n += 1
    out = np.empty(n, dtype=np.int64)
    v = target
    for m in range(n - 1, -1, -1):
        out[m] = v
        if m > 0:
            k = parent[v]
            v -= steps[k, 0] + steps[k, 1] * nx + steps[k, 2] * plane
    return out


@njit(cache=True)
def shorten3(known: np.ndarray, k_lo: int, k_hi: int, start: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Shorten a voxel path by line of sight (string pulling).

    ``start`` is the robot's position (voxel coordinates) and ``cells`` the path's voxels (flat
    indices, ``cells[0]`` the robot's own). From each way point the path goes straight to the
    farthest later voxel centre in line of sight over known-free band voxels
    (:func:`segment_free3` with :data:`EPS_PLAN`), testing the path's voxels in order and
    stopping at the first one out of sight. Returns the way points ``(k, 3)`` after ``start``,
    the last one the centre of ``cells[-1]``. A step between neighbouring voxels of the path is
    kept even where the test refuses it (it sweeps only known-free voxels by construction).
    """
    nz, ny, nx = known.shape
    plane = nx * ny
    m = cells.shape[0]
    pts = np.empty((m, 3))
    for k in range(m):
        v = cells[k]
        z = v // plane
        y = (v - z * plane) // nx
        pts[k, 0] = v - z * plane - y * nx + 0.5
        pts[k, 1] = y + 0.5
        pts[k, 2] = z + 0.5
    out = np.empty((m, 3))
    n_out = 0
    ax, ay, az = start[0], start[1], start[2]
    i = 0  # the path voxel of the anchor (the start stands in voxel cells[0])
    while i < m - 1:
        j = i + 1
        while j + 1 < m and segment_free3(known, k_lo, k_hi, ax, ay, az, pts[j + 1, 0], pts[j + 1, 1],
                                          pts[j + 1, 2], EPS_PLAN):
            j += 1
        out[n_out] = pts[j]
        n_out += 1
        ax, ay, az = pts[j, 0], pts[j, 1], pts[j, 2]
        i = j
    if n_out == 0 and m >= 1:  # the target is the robot's own voxel: go to its centre
        out[0] = pts[m - 1]
        n_out = 1
    return out[:n_out].copy()


@dataclass(frozen=True)
class Route3:
    """A planned route: the frontier voxel ``target`` (flat index), its path length ``cost`` [m]
    over the voxel graph, the voxel path ``cells`` (flat indices, the start's voxel first) and the
    shortened ``waypoints`` ``(k, 3)`` in voxel coordinates (after the start)."""

    target: int
    cost: float
    cells: np.ndarray
    waypoints: np.ndarray


_NO_SKIP = np.empty(0, dtype=np.int64)

#: Bytes a :class:`Planner3D` holds per voxel of the scene.
PLANNER_BYTES_PER_VOXEL = 8 + 1 + 4


class Planner3D:
    """The leader's search for the closest frontier voxel, on buffers reused between calls.

    One planner serves every robot of a scene in turn. Its buffers (a distance, the step that
    reached the voxel and a generation stamp per voxel: :data:`PLANNER_BYTES_PER_VOXEL` bytes) are allocated and written once, when it is
    made; a search touches only the voxels it reaches, and a call never clears or allocates
    anything of the scene's size (the heap grows, rarely, by doubling).

    Parameters
    ----------
    shape
        The scene's ``(nz, ny, nx)``.
    resolution
        Voxel side [m] (path costs are in metres).

    Examples
    --------
    >>> known = np.zeros((3, 1, 6), dtype=np.int8)
    >>> known[:, :, 5] = -1                       # unknown beyond x = 5
    >>> p = Planner3D(known.shape, 0.5)
    >>> r = p.closest_frontier(known, (0, 2), np.array([0.5, 0.5, 0.5]))
    >>> r.target, r.cost, r.waypoints.tolist()
    (4, 2.0, [[4.5, 0.5, 0.5]])
    """

    def __init__(self, shape: tuple[int, int, int], resolution: float = 1.0):
        self.shape = tuple(int(s) for s in shape)
        self.resolution = float(resolution)
        n = self.shape[0] * self.shape[1] * self.shape[2]
        # every page written once now (np.zeros alone maps pages lazily): no search pays the
        # operating system's first-touch faults, whose count would grow with the scene's width
        self.dist = np.zeros(n)
        self.dist.fill(0.0)
        self.parent = np.zeros(n, dtype=np.uint8)  # the step (index into the 26) that reached a voxel
        self.parent.fill(0)
        self.stamp = np.zeros(n, dtype=np.int32)
        self.stamp.fill(0)
        self.gen = 0
        self._hk = np.empty(4096)
        self._hv = np.empty(4096, dtype=np.int64)
        self.settled_last = 0  # voxels the last search settled (its cost)

    def _next_gen(self) -> int:
        self.gen += 1
        if 2 * self.gen + 1 >= 2**31 - 1:  # a billion searches: start the stamps afresh (once)
            self.stamp[:] = 0
            self.gen = 1
        return self.gen

    def _starts(self, positions: np.ndarray) -> np.ndarray:
        nz, ny, nx = self.shape
        p = np.floor(np.asarray(positions, dtype=np.float64).reshape(-1, 3)).astype(np.int64)
        p[:, 0] = np.clip(p[:, 0], 0, nx - 1)
        p[:, 1] = np.clip(p[:, 1], 0, ny - 1)
        p[:, 2] = np.clip(p[:, 2], 0, nz - 1)
        return (p[:, 2] * ny + p[:, 1]) * nx + p[:, 0]

    def search(self, known: np.ndarray, band: tuple[int, int], positions: np.ndarray, stop_at_frontier: bool = True,
               skip: np.ndarray | None = None, goals: np.ndarray | None = None, radius: float = math.inf) -> int:
        """Run one search from the voxels of ``positions`` (``(k, 3)`` voxel coordinates), up to
        ``radius`` [m]; returns the frontier voxel found, or with ``goals`` (flat indices) the
        closest of them (-1: none, or ``stop_at_frontier`` False). The distances and parents of
        the voxels it reached stay readable until the next search (:meth:`settled`)."""
        gen = self._next_gen()
        skip_arr = _NO_SKIP if skip is None or len(skip) == 0 else np.sort(np.asarray(skip, dtype=np.int64))
        goal_arr = _NO_SKIP if goals is None else np.unique(np.asarray(goals, dtype=np.int64))
        found, settled, self._hk, self._hv = _search(
            known, int(band[0]), int(band[1]), self._starts(positions), stop_at_frontier, skip_arr, goal_arr,
            float(radius), self.resolution, self.dist, self.parent, self.stamp, gen, self._hk, self._hv, _STEPS,
            _STEP_LEN, _SUBS)
        self.settled_last = int(settled)
        return int(found)

    def settled(self, voxels: np.ndarray) -> np.ndarray:
        """The last search's path lengths [m] to the flat ``voxels`` (``inf`` where it did not settle them)."""
        voxels = np.asarray(voxels, dtype=np.int64)
        return np.where(self.stamp[voxels] == 2 * self.gen + 1, self.dist[voxels], np.inf)

    def route(self, known: np.ndarray, band: tuple[int, int], position: np.ndarray, found: int,
              shorten: bool = True) -> Route3:
        """The last search's route from ``position`` to the voxel ``found`` it reached."""
        cells = _trace(self.parent, found, self.shape, _STEPS)
        if shorten:
            wp = shorten3(known, int(band[0]), int(band[1]), position, cells)
        else:
            nz, ny, nx = self.shape
            z, rem = np.divmod(cells[1:], nx * ny)
            y, x = np.divmod(rem, nx)
            wp = np.stack([x + 0.5, y + 0.5, z + 0.5], axis=1) if len(cells) > 1 else \
                np.array([[found % nx + 0.5, (found // nx) % ny + 0.5, found // (nx * ny) + 0.5]])
        return Route3(int(found), float(self.dist[found]), cells, wp)

    def closest_frontier(self, known: np.ndarray, band: tuple[int, int], position: np.ndarray,
                         skip: np.ndarray | None = None, shorten: bool = True) -> Route3 | None:
        """The closest frontier voxel by path length from ``position`` (voxel coordinates) over
        the known-free band voxels of ``known``, and the route to it; None when no frontier is
        reachable. Frontier voxels in ``skip`` (flat indices) are passed over.

        References
        ----------
        A. Renzaglia and A. Martinelli, SSRR 2010, section III-A (the leader's motion).
        """
        position = np.asarray(position, dtype=np.float64).reshape(3)
        found = self.search(known, band, position, True, skip)
        return None if found < 0 else self.route(known, band, position, found, shorten)

    def any_reachable_frontier(self, belief: Any, positions: np.ndarray) -> bool:
        """Whether a frontier voxel of ``belief`` (a :class:`~troopers.belief.BeliefMap`) is
        reachable from any of ``positions`` (``(n, 3)`` voxel coordinates; the termination test)."""
        return self.search(belief.known, belief.band, positions, True) >= 0

    def distances(self, known: np.ndarray, band: tuple[int, int], positions: np.ndarray) -> np.ndarray:
        """Path lengths [m] from ``positions`` to every voxel (``inf``: unreachable), shaped like
        ``known``: a full search, for tests and figures (it costs the whole reachable volume)."""
        self.search(known, band, positions, False)
        return self.settled(np.arange(self.dist.size)).reshape(self.shape)


def neighbour_graph(known: np.ndarray, band: tuple[int, int], resolution: float = 1.0) -> "csr_matrix":
    """The 26-connected graph of the known-free band voxels that :class:`Planner3D` searches, as a
    ``scipy.sparse`` matrix over flat voxel indices with Euclidean step lengths [m] (diagonal
    steps only where every swept voxel is free): the plain reference the planner's distances are
    tested against. Costs the whole scene; for tests only."""
    from scipy.sparse import coo_matrix

    nz, ny, nx = known.shape
    k_lo, k_hi = int(band[0]), int(band[1])
    free = np.zeros((nz + 2, ny + 2, nx + 2), dtype=bool)
    free[1:-1, 1:-1, 1:-1] = known == 0
    free[: k_lo + 1] = False
    free[k_hi + 2:] = False
    ok: dict[tuple[int, int, int], np.ndarray] = {}
    rows, cols, vals = [], [], []
    zz, yy, xx = np.nonzero(free[1:-1, 1:-1, 1:-1])
    src = (zz * ny + yy) * nx + xx
    for k, (dx, dy, dz) in enumerate(_STEPS.tolist()):
        mask = free[1 + zz + dz, 1 + yy + dy, 1 + xx + dx]
        for m in range(3):
            if _SUBS[k, m] >= 0:
                mask = mask & ok[tuple(_STEPS[_SUBS[k, m]].tolist())]
        ok[(dx, dy, dz)] = mask
        rows.append(src[mask])
        cols.append(src[mask] + dx + dy * nx + dz * nx * ny)
        vals.append(np.full(int(mask.sum()), _STEP_LEN[k] * resolution))
    n = nz * ny * nx
    return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()


class VoxelPlanning:
    """The planner service of :class:`~troopers.view.TeamView` in a voxel scene: the queries of
    the planar :class:`~troopers.view.Planning`, answered by :class:`Planner3D` over a sub-team's
    known-free voxels of the flight band (26-connected, no corner cutting). Routes carry their way
    points in metres and, for the simulator, in voxel coordinates.

    Clearance costs and view poses are planar so far: :meth:`cost` refuses them.
    """

    def __init__(self, sim: Any):
        self._sim = sim
        self._planner: Planner3D = sim.planner

    def _known(self, robot: int) -> np.ndarray:
        return self._sim.beliefs[self._sim.team_of[robot]].known

    def _route(self, r: Route3, distance: float | None = None, index: int = -1) -> Route:
        return Route(r.target, read_only(self._sim.world.to_world(r.waypoints)), distance, index,
                     read_only(r.waypoints))

    def cost(self, clearance: float = 0.0, clearance_weight: float = 0.0, view_margin: float | None = None) -> None:
        """None (plain path lengths); clearance costs and view poses raise :class:`ScenarioError`."""
        if (clearance > 0 and clearance_weight > 0) or view_margin is not None:
            raise ScenarioError("clearance and view_poses: 3-D runs plan plain shortest paths so far "
                                "(leave clearance at 0 and view_poses off)")
        return None

    @staticmethod
    def _plain(cost: Any) -> None:
        if cost is not None:
            raise ScenarioError("a path cost: 3-D runs plan plain shortest paths so far")

    def closest_frontier(self, robot: int, cost: Any = None, skip: np.ndarray | None = None) -> Route | None:
        """The route to ``robot``'s closest frontier voxel by path length, passing over the flat
        voxels ``skip``; None when its map has no reachable frontier."""
        self._plain(cost)
        sim = self._sim
        r = self._planner.closest_frontier(self._known(robot), sim.band, sim.pos[robot], skip)
        return None if r is None else self._route(r)

    def closest_frontiers(self, robots: np.ndarray, cost: Any = None, skip: dict[int, np.ndarray] | None = None
                          ) -> dict[int, Route | None]:
        """:meth:`closest_frontier` for each of ``robots`` (``skip``: robot -> the voxels it passes over)."""
        skip = skip or {}
        return {int(i): self.closest_frontier(int(i), cost, skip.get(int(i))) for i in np.asarray(robots)}

    def closest_of(self, robot: int, targets: np.ndarray, cost: Any = None) -> Route | None:
        """The route to whichever of ``targets`` (flat voxels) is closest to ``robot`` by path
        length (:attr:`~troopers.view.Route.index` says which); None when none is reachable."""
        self._plain(cost)
        targets = np.asarray(targets, dtype=np.int64)
        if len(targets) == 0:
            return None
        sim, known = self._sim, self._known(robot)
        found = self._planner.search(known, sim.band, sim.pos[robot], True, goals=targets)
        if found < 0:
            return None
        r = self._planner.route(known, sim.band, sim.pos[robot], found)
        return self._route(r, r.cost, int(np.flatnonzero(targets == found)[0]))

    def route_to(self, robot: int, target: int, cost: Any = None) -> Route | None:
        """The route from ``robot`` to the flat voxel ``target``; None when it is unreachable."""
        return self.closest_of(robot, np.array([target]), cost)

    def distances(self, robot: int, targets: np.ndarray, radius: float = math.inf, cost: Any = None) -> np.ndarray:
        """Path lengths [m] from ``robot`` to each of ``targets`` (flat voxels); ``inf`` for the
        unreachable ones and those farther than ``radius`` [m], where the search stops."""
        self._plain(cost)
        sim = self._sim
        self._planner.search(self._known(robot), sim.band, sim.pos[robot], False, radius=radius)
        return self._planner.settled(targets)

    def distance_field(self, robot: int) -> np.ndarray:
        """Path lengths [m] from ``robot`` to every voxel (``inf`` where unreachable), ``[z, y, x]``."""
        sim = self._sim
        return self._planner.distances(self._known(robot), sim.band, sim.pos[robot])

    def line_of_sight(self, robot: int, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the segment between the points ``a`` and ``b`` (metres) crosses only band voxels
        that ``robot``'s map knows free."""
        sim = self._sim
        (ax, ay, az), (bx, by, bz) = sim.world.to_cell_coords(np.array([a, b], dtype=np.float64))
        return bool(segment_free3(self._known(robot), *sim.band, ax, ay, az, bx, by, bz, EPS_PLAN))


@njit(cache=True)
def discount3(known: np.ndarray, k_lo: int, k_hi: int, targets: np.ndarray, utility: np.ndarray, assigned: int,
              r: float) -> None:
    """The discount of Burgard et al. (2005) in a voxel scene: ``utility[k] -= 1 - d / r`` (floored
    at 0) for each of ``targets`` (flat voxels) whose centre the centre of voxel ``assigned`` sees
    through band voxels known free within ``r`` voxels (:func:`troopers.policies.utility.discount`
    in the plane)."""
    nz, ny, nx = known.shape
    plane = nx * ny
    az = assigned // plane
    ay = (assigned - az * plane) // nx
    ax = assigned - az * plane - ay * nx
    for k in range(targets.shape[0]):
        v = targets[k]
        z = v // plane
        y = (v - z * plane) // nx
        x = v - z * plane - y * nx
        d = math.sqrt((x - ax) ** 2 + (y - ay) ** 2 + (z - az) ** 2)
        if d < r and utility[k] > 0.0 and segment_free3(known, k_lo, k_hi, ax + 0.5, ay + 0.5, az + 0.5, x + 0.5,
                                                         y + 0.5, z + 0.5, EPS_PLAN):
            utility[k] = max(0.0, utility[k] - (1.0 - d / r))
