"""Per-step cost of small teams, split by phase: where the fixed cost of a step goes.

Run::

    python benchmarks/bench_small_team.py              # 1-3 robots x leader, nearest, utility, field
    python benchmarks/bench_small_team.py --steps 400

A 25 m x 25 m generated map of rooms at 0.1 m (250 x 250 cells), a 3.5 m sensor, teams of 1, 2
and 3 robots deployed around the map's most open point. Each configuration runs one warm-up
episode (compiling or loading every kernel), then ``--steps`` steps of a fresh episode, each timed
with ``time.perf_counter``; the phases are timed by wrapping the simulator's own methods and the
kernels it calls, in the same process:

``policy``   the strategy's decision (roles, targets, planning, the potential field)
``sensing``  the line-of-sight scans and the frontier update (``Simulation._sense``)
``sharing``  sub-teams and map sharing (``Simulation._share``)
``motion``   path following and force integration (the two motion kernels, called by ``PlanarMotion``)
``metrics``  per-step records, stalls and the end test
``other``    the rest of ``Simulation.step``: Python dispatch between the phases

``nearest`` and ``utility`` plan plain shortest paths by default (the reference's, so they and
``leader`` get a ``ref/inc``); ``NAME:clearance=0.4`` rows plan with a clearance cost.

Times are per step in microseconds: ``mean`` (what a mission costs: it includes the rare steps
that plan) and ``median`` of a run without the phase clocks, and per phase the medians of a
second run with them. ``ref/inc`` (``leader`` and ``nearest``) is the full-recompute reference
of ``bench_step.py`` (every disc cell re-tested, frontiers rebuilt from the whole map, every
planned robot replanned every step), median over its first ``--ref-steps`` steps, divided by
the incremental median over the same steps. On a shared machine (the load average is printed).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from collections import defaultdict

from bench_step import STRATEGY_NAMES, FullRecomputeSimulation, time_steps

from troopers import motion as motion_module
from troopers.scenario import DEFAULT_SCENARIO, build_simulation

MAP = "gen:rooms:1:width_m=25:height_m=25:resolution=0.1"
# a strategy, or NAME:KEY=VALUE for one of its parameters (the planned strategies' plain paths)
STRATEGIES = ("leader", "nearest", "nearest:clearance=0.4", "utility", "utility:clearance=0.4", "field")
PHASES = ("policy", "sensing", "sharing", "motion", "metrics", "other")


class PhaseClock:
    """Accumulates the time spent in wrapped callables, per phase, for the current step."""

    def __init__(self) -> None:
        self.step: dict[str, float] = defaultdict(float)

    def wrap(self, phase: str, fn):
        clock = time.perf_counter

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                self.step[phase] += clock() - t0

        return timed


def measure(strategy: str, robots: int, steps: int, ref_steps: int) -> dict[str, float]:
    """Microseconds per step (mean and median of an unwrapped run), per phase (medians of a
    wrapped run), and the full-recompute reference's median over the first ``ref_steps`` steps
    divided by the incremental median over the same steps (``leader`` and ``nearest``)."""
    name, _, option = strategy.partition(":")
    params = ((option.split("=")[0], float(option.split("=")[1])),) if option else ()
    sc = DEFAULT_SCENARIO.replace(map=MAP, starts=(), robots=robots, sensor_range=3.5, strategy=name,
                                  params=params, t_max=600.0)
    build_simulation(sc).run(seed=0)  # warm-up: every kernel compiled or loaded
    clean = time_steps(build_simulation(sc), steps, 0).ms
    out = {"steps": len(clean), "total": 1e3 * statistics.median(clean), "mean": 1e3 * statistics.fmean(clean),
           "ref/inc": math.nan}
    base = build_simulation(sc)
    paths = getattr(base.policy, "paths", None)  # the reference plans plain paths: compared only with those
    if name in STRATEGY_NAMES and (paths is None or (paths.clearance == 0 and not paths.view_poses)):
        ref = time_steps(FullRecomputeSimulation(base.grid, base.deployment, base.policy, base.config), ref_steps, 0)
        out["ref/inc"] = ref.median / statistics.median(clean[: len(ref.ms)])
    sim = build_simulation(sc)
    clock = PhaseClock()
    originals = {name: getattr(motion_module, name) for name in ("follow_paths", "integrate_forces")}
    for name, fn in originals.items():
        setattr(motion_module, name, clock.wrap("motion", fn))
    try:
        sim.reset(0)
        sim.policy.act = clock.wrap("policy", sim.policy.act)
        sim._sense = clock.wrap("sensing", sim._sense)
        sim._share = clock.wrap("sharing", sim._share)
        for name in ("_update_stalls", "_check_end"):
            setattr(sim, name, clock.wrap("metrics", getattr(sim, name)))
        sim.series.record = clock.wrap("metrics", sim.series.record)
        per_phase: dict[str, list[float]] = defaultdict(list)
        for _ in range(steps):
            clock.step.clear()
            t0 = time.perf_counter()
            done = sim.step()
            total = time.perf_counter() - t0
            for phase in PHASES[:-1]:
                per_phase[phase].append(clock.step[phase])
            per_phase["other"].append(total - sum(clock.step.values()))
            if done:
                break
    finally:
        for name, fn in originals.items():
            setattr(motion_module, name, fn)
    out.update({p: 1e6 * statistics.median(v) for p, v in per_phase.items()})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=300, help="timed steps per configuration")
    ap.add_argument("--ref-steps", type=int, default=40, help="timed steps of the full-recompute reference")
    ap.add_argument("--strategies", nargs="+", default=list(STRATEGIES), help="NAME or NAME:KEY=VALUE")
    args = ap.parse_args(argv)
    print(f"map {MAP} (250 x 250 cells), sensor 3.5 m; load average {os.getloadavg()[0]:.2f}; "
          "microseconds per step (phases: medians)\n")
    print(f"{'strategy':20s} {'robots':>6s} {'steps':>6s} {'mean':>8s} {'median':>8s} " + " ".join(f"{p:>8s}" for p in PHASES)
          + f" {'ref/inc':>8s}")
    for strategy in args.strategies:
        for robots in (1, 2, 3):
            r = measure(strategy, robots, args.steps, args.ref_steps)
            print(f"{strategy:20s} {robots:6d} {r['steps']:6d} {r['mean']:8.1f} {r['total']:8.1f} "
                  + " ".join(f"{r[p]:8.1f}" for p in PHASES) + f" {r['ref/inc']:8.1f}")
    print("\ntarget (issue 17): at most 100 us per step for 1-3 robots")
    return 0


if __name__ == "__main__":
    sys.exit(main())
