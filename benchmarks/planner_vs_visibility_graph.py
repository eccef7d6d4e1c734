"""How far troopers' grid planner is from the paper's visibility-graph planner.

Renzaglia & Martinelli (SSRR 2010, section III-A) send the leader to its closest frontier point
along the shortest collision-free path, found by Dijkstra on the visibility graph of the area
detected so far. troopers instead runs Dijkstra on the 8-connected grid of known-free cells (no
corner cutting), stops at the first frontier cell it settles, and shortens the cell path by line
of sight (:class:`troopers.planning.Planner`). This script measures what that deviation changes
on the paper's scenes (``paper-fig2``, ``paper-fig3``, ``paper-fig6``).

Run::

    python benchmarks/planner_vs_visibility_graph.py               # defaults: about 20 s on 2 cores
    python benchmarks/planner_vs_visibility_graph.py --pairs 50 --seeds 1 --every 100   # a few seconds
    python benchmarks/planner_vs_visibility_graph.py --pairs 2000 --seeds 30 --every 5 --seed 1

It prints two Markdown tables.

(a) Path length, whole map known
--------------------------------
For ``--pairs`` random pairs of free cell centres of one 4-connected free region (a seeded
``numpy.random.Generator`` per scene), with a belief equal to the truth (``int8``: 0 free,
1 occupied):

* *troopers*: :meth:`Planner.plan` -- the very call the leader makes (``FrontierChaser`` calls
  ``plan_many`` for its leaders, which for one robot is ``plan``) -- from the start cell's centre
  with a frontier bitmap in which only the goal cell is set. That runs the leader's search
  (Dijkstra stopping at the first goal cell settled) and its line-of-sight shortening, and the
  length is measured along the returned way points from the start point. A fresh ``Planner`` is
  made for every pair, because a planner keeps a "frontier field" per belief array and would
  reuse it for a later pair whose one-cell "frontier" differs.
* *grid*: the unshortened grid path length of the same search (``Planner.nearest_target`` and
  ``distance_to``), for reference.
* *visibility graph*: the exact shortest Euclidean path in the closed free space (see below).

Reported per scene: the number of pairs, the mean visibility-graph length, the mean and maximum
of ``length / visibility-graph length - 1`` in percent for both grid lengths, the troopers path's
extra length in centimetres, and how many pairs exceed 1 %.

(b) Target choice, partially known map
--------------------------------------
For ``--seeds`` seeds the scene's scenario file (``scenarios/<scene>.toml``: three robots, the
``leader`` strategy, t_max = 300 s) is run, and after every ``--every``-th step the leader's
sub-team belief (``sim.beliefs[sim.team_of[0]]``) and the leader's position are taken. Its
frontier target is chosen twice: by troopers (``Planner.plan`` of a planner of the benchmark's
own, so the simulation's planner and hence the run are not disturbed) and by the exact geodesic
distance to every frontier cell centre in the visibility graph of the known-free area (unknown
and occupied cells are obstacles). Reported: how often the planner picks a different cell (most
of these are ties or near-ties), how often the geodesic distance of the planner's pick exceeds
the optimum by more than 1 %, the mean and largest excess (relative and in centimetres), and the
excess of the leader's shortened path over the geodesic to its own target. Samples are taken at
fixed steps whether or not the leader replans then: they probe the planner's choice on the
beliefs a leader really meets, not the leader's actual replanning instants.

Relative excesses are large for very short paths: a leader standing at a cell centre next to a
wall corner whose target is the diagonal neighbour beyond that corner goes round the corner cell
(2 cells) where the geodesic touches the corner (sqrt 2 cells), +41 % but 3 cm at 0.05 m per
cell. That is troopers' no-corner-touching rule, not a search error; the centimetre columns show
the absolute size.

The visibility graph
--------------------
Blocked cells are those whose value is not 0 (and everything outside the map). Vertices: the
start, the goal(s), and every grid corner touching exactly one blocked cell among its four
(the convex corners of the blocked union; corners where two blocked cells touch diagonally are
pinch points that no path may pass, and are not vertices). Edges join mutually visible vertices;
an edge at a corner vertex is kept only when its line does not enter the corner's blocked cell
(the usual tangent rule: a shortest path bends only around an obstacle). The shortest path is
found by A* with the Euclidean distance to the closest goal as heuristic, generating a vertex's
edges when it is settled; that equals Dijkstra on the full graph.

Visibility uses troopers' own exact segment test, :func:`troopers.segment.segment_free`, with
the motion tolerance ``EPS_MOVE``. That test never lets a segment touch a blocked cell: a segment
through a cell corner counts as passing both side cells, and a segment along a cell edge counts
as passing the cells on one side of it, whatever the tolerance (a larger tolerance only merges
more near-corner crossings, so it is stricter). A segment that starts at an obstacle corner or
runs along an obstacle edge therefore fails in general. So the test is run between points moved ``--offset`` cells (default 1e-3) from
each corner diagonally away from its blocked cell (into the free cell opposite), while edge
lengths use the exact corner positions. A tangent segment between two offset points lies strictly
on the free side of both corners, so the graph finds the exact closed-free-space geodesic as long
as no third obstacle grazes the segment on the side the offsets move it to (then it bends around
that obstacle's corner instead, within ``2 * offset`` per vertex). As a check, every pair of (a)
must have ``visibility graph <= troopers`` (troopers' path is itself collision-free); violations
are counted in the ``pairs with VG > troopers`` column. Lengths are computed in cells and
reported in metres or centimetres.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit
from scipy import ndimage

from troopers.bitmap import bitmap, set_bit
from troopers.maps import builtin_map
from troopers.planning import Planner
from troopers.scenario import build_simulation, load_scenario
from troopers.segment import EPS_MOVE, segment_free
from troopers.sim import Simulation

SCENES = ("paper-fig2", "paper-fig3", "paper-fig6")
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BAD_PICK = 0.01  # relative geodesic excess above which the planner's target counts as a worse pick


# --------------------------------------------------------------------------- visibility graph
@dataclass(frozen=True)
class Corners:
    """Convex corners of the blocked union of a grid, in cell coordinates."""

    xy: np.ndarray  # float64 (n, 2): exact corner positions (grid points)
    test_xy: np.ndarray  # float64 (n, 2): positions moved off the corner for the visibility test
    quadrant: np.ndarray  # int64 (n,): sx * sy, the signs of the direction to the blocked cell


def convex_corners(grid: np.ndarray, offset: float) -> Corners:
    """The grid corners of ``grid`` (``int8``, non-zero blocks) touching exactly one blocked cell,
    each with its test point ``offset`` cells away from that cell and the sign of its quadrant."""
    b = np.pad(grid != 0, 1, constant_values=True).astype(np.int64)
    ll, lr, ul, ur = b[:-1, :-1], b[:-1, 1:], b[1:, :-1], b[1:, 1:]  # around grid point (x=j, y=i)
    one = (ll + lr + ul + ur) == 1
    ys, xs = np.nonzero(one)
    sx = np.where((lr + ur)[ys, xs] == 1, 1, -1)  # the blocked cell lies right (+1) or left (-1)
    sy = np.where((ul + ur)[ys, xs] == 1, 1, -1)  # above (+1) or below (-1)
    xy = np.stack([xs, ys], axis=1).astype(np.float64)
    test = xy - offset * np.stack([sx, sy], axis=1)
    return Corners(xy, test, (sx * sy).astype(np.int64))


@njit(cache=False)
def _geodesic(grid: np.ndarray, pos: np.ndarray, test: np.ndarray, quadrant: np.ndarray, n_goals: int,
              eps: float) -> tuple[float, int]:
    """A* over a lazily built visibility graph; returns ``(distance, goal index)``, or ``(inf, -1)``.

    Node 0 is the start, the last ``n_goals`` nodes are the goals (sinks), the others are corner
    vertices. ``pos`` (n, 2) holds the exact node positions used for lengths, ``test`` the points
    the visibility test runs between, ``quadrant`` per node ``sx * sy`` of a corner's blocked
    cell (0: not a corner): an edge of direction ``(dx, dy)`` is kept at a corner only when
    ``quadrant * dx * dy <= 0`` (its line does not enter the blocked cell).
    """
    n = pos.shape[0]
    first_goal = n - n_goals
    h = np.zeros(n)
    for v in range(first_goal):
        best_h = np.inf
        for g in range(first_goal, n):
            best_h = min(best_h, math.hypot(pos[g, 0] - pos[v, 0], pos[g, 1] - pos[v, 1]))
        h[v] = best_h
    dist = np.full(n, np.inf)
    key = np.full(n, np.inf)
    done = np.zeros(n, dtype=np.bool_)
    dist[0] = 0.0
    key[0] = h[0]
    bound = np.inf  # the shortest distance to a goal found so far
    while True:
        u = int(np.argmin(key))
        if key[u] == np.inf:
            return np.inf, -1
        if u >= first_goal:
            return dist[u], u - first_goal
        done[u] = True
        key[u] = np.inf
        for v in range(1, n):
            if done[v]:
                continue
            dx = pos[v, 0] - pos[u, 0]
            dy = pos[v, 1] - pos[u, 1]
            cross = dx * dy
            if quadrant[u] * cross > 0 or quadrant[v] * cross > 0:
                continue
            nd = dist[u] + math.hypot(dx, dy)
            if nd >= dist[v] or nd + h[v] >= bound:
                continue
            if not segment_free(grid, test[u, 0], test[u, 1], test[v, 0], test[v, 1], eps):
                continue
            dist[v] = nd
            key[v] = nd + h[v]
            if v >= first_goal:
                bound = nd
    return np.inf, -1


def geodesic(grid: np.ndarray, corners: Corners, start: tuple[float, float],
             goals: np.ndarray) -> tuple[float, int]:
    """Shortest collision-free Euclidean distance (cells) from ``start`` to the closest of the
    points ``goals`` (n, 2) in the closed free space of ``grid``, and that goal's index."""
    goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    s = np.array([start], dtype=np.float64)
    pos = np.concatenate([s, corners.xy, goals])
    test = np.concatenate([s, corners.test_xy, goals])
    quadrant = np.concatenate([[0], corners.quadrant, np.zeros(len(goals), dtype=np.int64)])
    d, k = _geodesic(np.ascontiguousarray(grid), pos, test, quadrant, len(goals), EPS_MOVE)
    return float(d), int(k)


# ----------------------------------------------------------------------------- troopers' side
def polyline_length(start: tuple[float, float], waypoints: np.ndarray) -> float:
    """Length (cells) from ``start`` along ``waypoints`` (k, 2)."""
    pts = np.concatenate([np.array([start], dtype=np.float64), waypoints])
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def cell_centre(flat: int, width: int) -> tuple[float, float]:
    return flat % width + 0.5, flat // width + 0.5


# ------------------------------------------------------------------------------ (a) path length
@dataclass
class PathStats:
    scene: str
    resolution: float
    vg: list[float] = field(default_factory=list)
    grid_excess: list[float] = field(default_factory=list)
    troopers_excess: list[float] = field(default_factory=list)
    troopers_extra: list[float] = field(default_factory=list)  # troopers - geodesic (cells)
    violations: int = 0


def path_length_scene(scene: str, pairs: int, seed: int, offset: float) -> PathStats:
    """Part (a) on one scene: ``pairs`` random start/goal pairs on the fully known map."""
    grid = builtin_map(scene)
    known = np.ascontiguousarray(grid.occupied.astype(np.int8))  # the belief: known = the truth
    h, w = known.shape
    corners = convex_corners(known, offset)
    labels, _ = ndimage.label(known == 0)  # 4-connected free regions
    rng = np.random.default_rng(np.random.SeedSequence([seed, SCENES.index(scene)]))
    free = np.flatnonzero(labels.ravel() > 0)
    stats = PathStats(scene, grid.resolution)
    while len(stats.vg) < pairs:
        a = int(rng.choice(free))
        region = np.flatnonzero(labels.ravel() == labels.ravel()[a])
        b = int(rng.choice(region))
        if a == b:
            continue
        start, goal = cell_centre(a, w), cell_centre(b, w)
        goal_bits = bitmap((h, w))
        set_bit(goal_bits, b)
        target, waypoints = Planner((h, w)).plan(known, goal_bits, start)
        if target != b or waypoints is None:
            raise RuntimeError(f"{scene}: the planner did not reach cell {b} from {a}")
        troopers = polyline_length(start, waypoints)
        reference = Planner((h, w))
        if reference.nearest_target(known, np.array([b]), start) != 0:
            raise RuntimeError(f"{scene}: the grid search did not reach cell {b} from {a}")
        grid_len = reference.distance_to(b)
        vg, _ = geodesic(known, corners, start, np.array([goal]))
        if not math.isfinite(vg):
            raise RuntimeError(f"{scene}: no visibility-graph path from {a} to {b}")
        if vg > troopers + 1e-9:
            stats.violations += 1
        stats.vg.append(vg)
        stats.grid_excess.append(grid_len / vg - 1.0)
        stats.troopers_excess.append(troopers / vg - 1.0)
        stats.troopers_extra.append(troopers - vg)
    return stats


# ---------------------------------------------------------------------------- (b) target choice
@dataclass
class ChoiceStats:
    scene: str
    resolution: float
    runs: int = 0
    steps: int = 0
    samples: int = 0
    different: int = 0
    worse: int = 0
    excess: list[float] = field(default_factory=list)  # geodesic of the pick / optimum - 1
    extra: list[float] = field(default_factory=list)  # geodesic of the pick - optimum (cells)
    path_excess: list[float] = field(default_factory=list)  # leader's path / geodesic to its pick - 1
    path_extra: list[float] = field(default_factory=list)  # leader's path - geodesic to its pick (cells)


class ChoiceSampler:
    """An ``on_step`` callback: every ``every``-th step, compare the leader's frontier choice by
    grid path length with the choice by visibility-graph geodesic length."""

    def __init__(self, sim: Simulation, stats: ChoiceStats, every: int, offset: float):
        self.stats = stats
        self.every = every
        self.offset = offset
        self.planner = Planner(sim.grid.shape)  # not the simulation's: its state must stay untouched

    def __call__(self, sim: Simulation) -> None:
        if sim.steps % self.every != 0 or not sim.active[0]:
            return
        belief = sim.beliefs[sim.team_of[0]]
        if belief.n_frontier == 0:
            return
        known = np.ascontiguousarray(belief.known)
        w = known.shape[1]
        xy = (float(sim.xy[0, 0]), float(sim.xy[0, 1]))
        target, waypoints = self.planner.plan(known, belief.frontier_bits, xy)
        if target < 0 or waypoints is None:
            return
        frontier = np.array(belief.frontier_flat(), dtype=np.int64)
        centres = np.stack([frontier % w + 0.5, frontier // w + 0.5], axis=1)
        corners = convex_corners(known, self.offset)
        best, k = geodesic(known, corners, xy, centres)
        picked, _ = geodesic(known, corners, xy, np.array([cell_centre(target, w)]))
        if not (math.isfinite(best) and math.isfinite(picked)) or best <= 0.0:
            return
        st = self.stats
        st.samples += 1
        st.different += int(frontier[k] != target)
        excess = picked / best - 1.0  # >= 0 up to rounding: best is the minimum over all frontier cells
        st.excess.append(max(excess, 0.0))
        st.extra.append(max(picked - best, 0.0))
        st.worse += int(excess > BAD_PICK)
        path = polyline_length(xy, waypoints)
        st.path_excess.append(path / picked - 1.0)
        st.path_extra.append(path - picked)


def target_choice_scene(scene: str, seeds: int, every: int, offset: float) -> ChoiceStats:
    """Part (b) on one scene: run the scene's scenario for ``seeds`` seeds and sample."""
    scenario = load_scenario(SCENARIOS / f"{scene}.toml")
    stats = ChoiceStats(scene, builtin_map(scene).resolution)
    for seed in range(seeds):
        sim = build_simulation(scenario)
        sim.run(seed=seed, on_step=ChoiceSampler(sim, stats, every, offset))
        stats.runs += 1
        stats.steps += sim.steps
    return stats


# ------------------------------------------------------------------------------------- report
def pct(values: list[float], how: str) -> str:
    """Mean or maximum of relative values, in percent."""
    if not values:
        return "-"
    v = 100.0 * np.asarray(values)
    return f"{float(v.mean() if how == 'mean' else v.max()):.2f}"


def cm(values: list[float], resolution: float, how: str) -> str:
    """Mean or maximum of lengths in cells, in centimetres."""
    if not values:
        return "-"
    v = 100.0 * resolution * np.asarray(values)
    return f"{float(v.mean() if how == 'mean' else v.max()):.1f}"


def path_table(rows: list[PathStats]) -> str:
    out = ["| scene | pairs | mean VG length (m) | grid path excess, mean / max (%) "
           "| troopers path excess, mean / max (%) | troopers extra length, mean / max (cm) "
           "| pairs with troopers excess > 1 % | pairs with VG > troopers |",
           "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for s in rows:
        over = int(np.sum(np.asarray(s.troopers_excess) > 0.01))
        out.append(f"| {s.scene} | {len(s.vg)} | {np.mean(s.vg) * s.resolution:.2f} "
                   f"| {pct(s.grid_excess, 'mean')} / {pct(s.grid_excess, 'max')} "
                   f"| {pct(s.troopers_excess, 'mean')} / {pct(s.troopers_excess, 'max')} "
                   f"| {cm(s.troopers_extra, s.resolution, 'mean')} / {cm(s.troopers_extra, s.resolution, 'max')} "
                   f"| {over} | {s.violations} |")
    return "\n".join(out)


def choice_table(rows: list[ChoiceStats]) -> str:
    out = ["| scene | runs (steps) | samples | other frontier cell picked | pick's geodesic excess > 1 % "
           "| pick's geodesic excess, mean / max (%) | pick's extra geodesic, mean / max (cm) "
           "| leader path vs geodesic to its pick, mean / max (%) | leader path extra, mean / max (cm) |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for s in rows:
        n = max(s.samples, 1)
        r = s.resolution
        out.append(f"| {s.scene} | {s.runs} ({s.steps}) | {s.samples} | {s.different / n:.1%} "
                   f"| {s.worse / n:.1%} ({s.worse}) | {pct(s.excess, 'mean')} / {pct(s.excess, 'max')} "
                   f"| {cm(s.extra, r, 'mean')} / {cm(s.extra, r, 'max')} "
                   f"| {pct(s.path_excess, 'mean')} / {pct(s.path_excess, 'max')} "
                   f"| {cm(s.path_extra, r, 'mean')} / {cm(s.path_extra, r, 'max')} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=500, help="random start/goal pairs per scene for (a)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the pairs of (a)")
    ap.add_argument("--seeds", type=int, default=10, help="simulation seeds 0..N-1 per scene for (b); 0 skips (b)")
    ap.add_argument("--every", type=int, default=10, help="sample (b) after every N-th step")
    ap.add_argument("--offset", type=float, default=1e-3,
                    help="cells a corner's visibility test point is moved into free space")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES, help="the paper's scenes")
    args = ap.parse_args(argv)
    if args.pairs < 0 or args.seeds < 0 or args.every < 1 or not 0 < args.offset < 0.1:
        ap.error("need --pairs >= 0, --seeds >= 0, --every >= 1 and 0 < --offset < 0.1")

    t0 = time.perf_counter()
    paths = [path_length_scene(s, args.pairs, args.seed, args.offset) for s in args.scenes] if args.pairs else []
    t1 = time.perf_counter()
    choices = [target_choice_scene(s, args.seeds, args.every, args.offset) for s in args.scenes] if args.seeds else []
    t2 = time.perf_counter()

    if paths:
        print(f"### (a) Path length on the fully known map ({args.pairs} pairs per scene, seed {args.seed})\n")
        print(path_table(paths))
        print("\nexcess = length / visibility-graph geodesic - 1; grid = unshortened 8-connected Dijkstra; "
              "troopers = Planner.plan way points (line-of-sight shortened)\n")
    if choices:
        print(f"### (b) Leader's target: closest frontier by grid path vs by geodesic "
              f"({args.seeds} seeds, every {args.every}th step)\n")
        print(choice_table(choices))
        print("\nexcess = geodesic to the planner's frontier cell / geodesic to the closest frontier cell - 1 "
              "(frontier cells reached at their centres; unknown cells are obstacles)\n")
    print(f"time: (a) {t1 - t0:.1f} s, (b) {t2 - t1:.1f} s (including numba compilation)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
