"""Per-step cost of the troopers simulator, incremental vs. a full-recompute reference.

Run::

    python benchmarks/bench_step.py                    # full table, nearest (1-2 minutes on 2 cores)
    python benchmarks/bench_step.py --strategy leader  # the same for the paper's strategy
    python benchmarks/bench_step.py --quick            # 30 steps, fewer configurations
    python benchmarks/bench_step.py --steps 200 --profile

What is measured
----------------
For every combination of team size (4, 10, 50 robots), sensor radius (25, 40 cells) and map
size (200x200, 1000x1000, 2000x2000 cells at 0.05 m) the script builds a team running the
strategy ``--strategy`` (``nearest``, the default: every robot chases its closest frontier;
``leader``: the paper's leaders and potential-field troopers, default parameters), calls
``sim.reset(seed)`` and times each ``sim.step()`` (decide -> move -> sense -> share -> measure)
with ``time.perf_counter`` for ``--steps`` steps, stopping early if the episode ends. Numba
compilation is excluded by one small warm-up episode of both simulators before any timing.

The maps are one 200x200 pattern from ``troopers.maps.generate.obstacles`` tiled to the larger
sizes (``--layout open``, the default, removes the frame lines between tiles so the whole tiled
world is one connected free space; ``--layout closed`` keeps every tile's frame, so the robots'
reachable world is exactly the start tile on every map size). The team starts at the same point
of the lower-left tile, so the surroundings of the start, the deployment and -- until the robots
reach the first tile's far edge -- the trajectories are identical on every map size: only the
size of the arrays differs.

The reference (``FullRecomputeSimulation``) does the same kind of work each step the naive way:
it re-tests every cell of every robot's sensor disc (its own-sensed bits are cleared over the
robot's window before each scan), recomputes the frontier set from the whole belief map with
``troopers.belief.frontier_mask``, and replans every planned robot every step with a full-map
Dijkstra (``Planner.distances``) followed by an arg-min over all frontier cells: for ``nearest``
every robot, for ``leader`` every leader (the troopers follow the potential field as in the
strategy, whose per-step work has no incremental shortcut to replace). It follows its own
trajectory; it is timed for fewer steps (``--ref-steps``) because it is slow.

How to read the table
---------------------
``inc med``/``inc mean``/``inc p90``
    median / mean / 90th-percentile milliseconds per incremental step over the timed steps
    (``steps``).
``ref med``
    median milliseconds per reference step over ``ref steps`` steps.
``ref/inc``
    ``ref med`` divided by the incremental median over the *same first* ``ref steps`` steps
    (the same phase of the episode: early steps, when most of the view is new, are the most
    expensive ones for the incremental simulator), i.e. the speed-up of the incremental design.
``seen``
    cells ever sensed at the end of the incremental run; equal values across map sizes mean the
    runs explored the same environment, so their timings differ by map size alone.

Targets (checked on the incremental medians):
(a) at most 1 ms per step for up to 10 robots with radius 40 on the 1000x1000 map;
(b) per-step cost on 2000x2000 within 1.5x of 200x200 for the same team and radius.
The exit status is 0 when every target passes, 1 otherwise. Timings are wall clock on a shared
machine: rerun before trusting a single FAIL.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import gc
import io
import math
import pstats
import resource
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np

from troopers.grid import Grid
from troopers.maps.generate import START_POINT, obstacles
from troopers.planning import shorten
from troopers.policies import make_policy
from troopers.policies.leader import LeaderTroopers
from troopers.protocol import Action
from troopers.sensing import sense
from troopers.sim import SimConfig, Simulation
from troopers.team import Deployment

RESOLUTION = 0.05
TILE = 200  # cells per side of the base pattern (10 m at 0.05 m)
MAP_SIZES = (200, 1000, 2000)
TEAMS = (4, 10, 50)
RADII = (25, 40)  # sensor radius in cells
SPREAD_M = 2.0  # deployment spread, enough distinct free cells for 50 robots
T_MAX = 1e6  # never time out inside the benchmark
STRATEGY_NAMES = ("nearest", "leader")


# ----------------------------------------------------------------------------------- the maps
def tiled_grid(size: int, seed: int, layout: str) -> Grid:
    """The 200x200 obstacle pattern tiled to ``size`` x ``size`` cells."""
    base = obstacles(seed, width_m=TILE * RESOLUTION, height_m=TILE * RESOLUTION,
                     resolution=RESOLUTION, count=15).occupied
    k = size // TILE
    occ = np.tile(base, (k, k))
    if layout == "open":
        # remove the two frame lines where neighbouring tiles meet (the outer border stays), so
        # the tiles' free spaces join along every seam; a seam cell stays occupied only where the
        # cells on both sides of the seam are occupied, so no thin slit opens between obstacles
        for j in range(1, k):
            s = j * TILE
            occ[s - 1 : s + 1, 1:-1] = (occ[s - 2] & occ[s + 1])[1:-1]
            occ[1:-1, s - 1 : s + 1] = (occ[:, s - 2] & occ[:, s + 1])[1:-1, None]
    return Grid(occ, RESOLUTION, name=f"obstacles-seed{seed}-x{k}-{layout}")


# ------------------------------------------------------------------------------ the reference
class FullReplanChaser:
    """Naive stand-in for :class:`troopers.policies.planned.FrontierChaser`: every robot it is
    given, every step, runs a full-map Dijkstra from its cell and takes the closest frontier cell
    of the whole map (no target is kept between steps). It reads the simulation it serves
    directly (a benchmark's reference, not a strategy: strategies see only the team view)."""

    def __init__(self, sim: Simulation):
        self.sim = sim
        self.turning = np.zeros(sim.n_robots, dtype=bool)  # (planar robots never turn on the spot)

    def forget(self, robots: np.ndarray) -> None:
        pass

    def heading(self, view, idle: np.ndarray) -> dict:
        return {}  # (headings to face: only in space)

    def update(self, view, robots: np.ndarray) -> tuple[dict[int, np.ndarray], np.ndarray]:
        sim = self.sim
        idle = np.zeros(sim.n_robots, dtype=bool)
        paths: dict[int, np.ndarray] = {}
        for i in robots:
            belief = sim.belief_of(int(i))
            x, y = float(sim.xy[i, 0]), float(sim.xy[i, 1])
            dist = sim.planner.distances(belief.known, (int(math.floor(y)), int(math.floor(x))))
            cand = np.where(belief.frontier_map(), dist, np.inf)
            target = int(np.argmin(cand))
            if not np.isfinite(cand.flat[target]):
                idle[i] = True
                paths[int(i)] = np.empty((0, 2))
            else:
                cells = shorten(belief.known, x, y, sim.planner.path_to(target))
                paths[int(i)] = sim.grid.to_world(cells)
        return paths, idle


class FullReplanNearest:
    """Naive ``nearest``: every robot replans every step (:class:`FullReplanChaser`)."""

    name = "nearest-full-replan"

    def __init__(self):
        self.sim: Simulation | None = None  # set by FullRecomputeSimulation

    def reset(self, view, rng: np.random.Generator) -> None:
        self._chaser = FullReplanChaser(self.sim)

    def act(self, view) -> Action:
        follow = np.array(view.active)
        paths, idle = self._chaser.update(view, np.flatnonzero(follow))
        return Action(follow=follow & ~idle, paths=paths, idle=idle)


class FullReplanLeader(LeaderTroopers):
    """Naive ``leader``: the same roles and trooper field, every leader replans every step
    (:class:`FullReplanChaser`)."""

    name = "leader-full-replan"
    sim: Simulation | None = None  # set by FullRecomputeSimulation

    def chaser(self, view) -> FullReplanChaser:
        return FullReplanChaser(self.sim)


def full_replan_policy(policy):
    """The naive counterpart of ``policy`` (a ``nearest`` or ``leader`` strategy)."""
    name = getattr(policy, "name", None)
    if name == "nearest":
        return FullReplanNearest()
    if name == "leader":
        return FullReplanLeader(r_lead=policy.r_lead, single_leader=policy.single_leader,
                                **dataclasses.asdict(policy.params))
    raise ValueError(f"the full-recompute reference implements {', '.join(STRATEGY_NAMES)} only, not {name!r}")


class FullRecomputeSimulation(Simulation):
    """The same loop with every incremental shortcut replaced by a full recomputation.

    * sensing re-tests every cell of each robot's disc (the robot's own-sensed bits are cleared
      over its window, not over the map);
    * the frontier set is rebuilt from the whole belief with :func:`frontier_mask`
      (``BeliefMap.rebuild_frontiers``);
    * the policy is the naive counterpart of ``policy`` (:func:`full_replan_policy`: ``nearest``
      or ``leader``), whose planned robots replan every step with a full-map Dijkstra.
    """

    def __init__(self, grid: Grid, deployment: Deployment, policy, config: SimConfig | None = None):
        naive = full_replan_policy(policy)
        naive.sim = self
        super().__init__(grid, deployment, naive, config)

    def _clear_own_window(self, i: int) -> None:
        h, w = self.grid.shape
        ir = int(np.ceil(self.sensor_cells)) + 1
        cx, cy = int(np.floor(self.xy[i, 0])), int(np.floor(self.xy[i, 1]))
        rows = slice(max(0, cy - ir), min(h - 1, cy + ir) + 1)
        cols = slice(max(0, cx - ir) >> 3, (min(w - 1, cx + ir) >> 3) + 1)
        block = self._own_bits[i, rows, cols]
        self.own_count[i] -= int(np.unpackbits(block).sum())
        block[...] = 0

    def _sense(self) -> int:
        total_new = 0
        for team, belief in enumerate(self.beliefs):
            robots = np.flatnonzero(self.active & (self.team_of == team))
            if len(robots) == 0:
                continue
            for i in robots:
                self._clear_own_window(int(i))
            n_new, n_seen, n_expl = sense(self.truth, belief.known, self._seen, self._reach,
                                          self._own_bits, self.own_count, self.xy, robots,
                                          self.sensor_cells, self._new_cells)
            belief.rebuild_frontiers()
            self.n_seen += n_seen
            self.n_explored += n_expl
            total_new += n_new
        return total_new


# ---------------------------------------------------------------------------------- timing
@dataclass
class Timing:
    ms: list[float]
    seen: int
    ended: str | None

    @property
    def median(self) -> float:
        return statistics.median(self.ms) if self.ms else math.nan

    @property
    def mean(self) -> float:
        return statistics.fmean(self.ms) if self.ms else math.nan

    @property
    def p90(self) -> float:
        return float(np.percentile(self.ms, 90)) if self.ms else math.nan


def build(cls, grid: Grid, robots: int, radius: int, strategy: str = "nearest") -> Simulation:
    deployment = Deployment((START_POINT,), robots=robots, spread=SPREAD_M)
    config = SimConfig(sensor_range=radius * RESOLUTION, t_max=T_MAX)
    return cls(grid, deployment, make_policy(strategy), config)


def time_steps(sim: Simulation, steps: int, seed: int) -> Timing:
    sim.reset(seed)
    gc.collect()
    ms: list[float] = []
    clock = time.perf_counter
    for _ in range(steps):
        t0 = clock()
        done = sim.step()
        ms.append((clock() - t0) * 1e3)
        if done:
            break
    return Timing(ms, int(sim.n_seen), sim.termination)


def warm_up(seed: int, layout: str, strategy: str) -> None:
    """Run both simulators briefly so every numba kernel is compiled (or loaded) before timing."""
    grid = tiled_grid(TILE, seed, layout)
    for cls in (Simulation, FullRecomputeSimulation):
        sim = build(cls, grid, 4, 25, strategy)
        sim.reset(seed)
        for _ in range(15):
            if sim.step():
                break


def ref_steps_for(size: int, robots: int, args) -> int:
    if args.ref_steps is not None:
        return args.ref_steps
    if args.quick:
        return 5
    return 20 if size <= 1000 or robots <= 10 else 10


# ------------------------------------------------------------------------------------ main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strategy", choices=STRATEGY_NAMES, default="nearest",
                    help="strategy of the timed team and of its full-recompute reference (default nearest)")
    ap.add_argument("--quick", action="store_true", help="30 steps, teams 10 and 50, radius 40 only")
    ap.add_argument("--steps", type=int, default=None, help="incremental steps per row (default 100, quick 30)")
    ap.add_argument("--ref-steps", type=int, default=None,
                    help="reference steps per row (default 20; 10 for 50 robots on 2000x2000; quick 5)")
    ap.add_argument("--no-ref", action="store_true", help="skip the reference")
    ap.add_argument("--layout", choices=("open", "closed"), default="open",
                    help="open: inner tile frames removed (one connected world); closed: plain tiling")
    ap.add_argument("--seed", type=int, default=3, help="map and episode seed")
    ap.add_argument("--profile", action="store_true",
                    help="cProfile the slowest incremental configuration afterwards")
    args = ap.parse_args(argv)
    steps = args.steps if args.steps is not None else (30 if args.quick else 100)
    teams = (10, 50) if args.quick else TEAMS
    radii = (40,) if args.quick else RADII

    t_start = time.perf_counter()
    print(f"troopers per-step benchmark: layout={args.layout} seed={args.seed} steps={steps} "
          f"resolution={RESOLUTION} m, policy={args.strategy}, start={START_POINT} m spread={SPREAD_M} m")
    warm_up(args.seed, args.layout, args.strategy)
    grids = {size: tiled_grid(size, args.seed, args.layout) for size in MAP_SIZES}

    header = (f"{'robots':>6} {'radius':>6} {'map':>9} | {'inc med':>8} {'inc mean':>8} {'inc p90':>8} {'steps':>5} "
              f"{'seen':>7} | {'ref med':>9} {'ref steps':>9} | {'ref/inc':>7}")
    print()
    print("milliseconds per step")
    print(header)
    print("-" * len(header))
    rows: dict[tuple[int, int, int], tuple[Timing, Timing | None]] = {}
    for robots in teams:
        for radius in radii:
            for size in MAP_SIZES:
                grid = grids[size]
                inc = time_steps(build(Simulation, grid, robots, radius, args.strategy), steps, args.seed)
                ref = None
                ratio = math.nan
                if not args.no_ref:
                    ref = time_steps(build(FullRecomputeSimulation, grid, robots, radius, args.strategy),
                                     ref_steps_for(size, robots, args), args.seed)
                    k = min(len(ref.ms), len(inc.ms))
                    if k:
                        ratio = ref.median / statistics.median(inc.ms[:k])
                gc.collect()
                rows[robots, radius, size] = (inc, ref)
                end = "" if inc.ended is None else f"  (episode ended: {inc.ended})"
                ref_txt = f"{ref.median:9.3f} {len(ref.ms):9d}" if ref else f"{'-':>9} {'-':>9}"
                ratio_txt = f"{ratio:7.1f}" if math.isfinite(ratio) else f"{'-':>7}"
                print(f"{robots:6d} {radius:6d} {f'{size}x{size}':>9} | {inc.median:8.3f} {inc.mean:8.3f} {inc.p90:8.3f} "
                      f"{len(inc.ms):5d} {inc.seen:7d} | {ref_txt} | {ratio_txt}{end}", flush=True)

    print()
    ok_all = True
    a_rows = [(r, rad, s) for (r, rad, s) in rows if r <= 10 and rad == 40 and s == 1000]
    if a_rows:
        worst = max(a_rows, key=lambda key: rows[key][0].median)
        ok = all(rows[key][0].median <= 1.0 for key in a_rows)
        ok_all &= ok
        detail = ", ".join(f"{key[0]} robots {rows[key][0].median:.3f} ms" for key in sorted(a_rows))
        print(f"(a) <= 1 ms/step, <= 10 robots, radius 40, 1000x1000: {'PASS' if ok else 'FAIL'}  ({detail}; "
              f"worst {worst[0]} robots)")
    for robots in teams:
        for radius in radii:
            small, large = rows.get((robots, radius, 200)), rows.get((robots, radius, 2000))
            if small is None or large is None:
                continue
            q = large[0].median / small[0].median
            ok = q <= 1.5
            ok_all &= ok
            print(f"(b) 2000x2000 / 200x200 <= 1.5, {robots:2d} robots radius {radius}: "
                  f"{'PASS' if ok else 'FAIL'}  ({large[0].median:.3f} / {small[0].median:.3f} ms = {q:.2f}x)")
    print(f"overall: {'PASS' if ok_all else 'FAIL'}")

    if args.profile:
        key = max(rows, key=lambda k: rows[k][0].median)
        robots, radius, size = key
        print(f"\ncProfile of the slowest incremental row: {robots} robots, radius {radius}, {size}x{size}, "
              f"{steps} steps")
        sim = build(Simulation, grids[size], robots, radius, args.strategy)
        sim.reset(args.seed)
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(steps):
            if sim.step():
                break
        prof.disable()
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(15)
        print(buf.getvalue())

    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    print(f"peak RSS: {peak_kib / 1024:.0f} MiB; total wall time {time.perf_counter() - t_start:.0f} s")
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
