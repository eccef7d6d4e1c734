"""Per-step cost against team size and against map size, next to a full-recompute reference.

Run::

    python benchmarks/bench_scale.py                    # both tables, leader (about 2 minutes on 2 cores)
    python benchmarks/bench_scale.py --strategy nearest
    python benchmarks/bench_scale.py --table map --repeat 3

What is measured
----------------
The simulator, maps, reference and timing of ``bench_step.py`` (read its docstring): the 200 x 200
obstacle pattern tiled to larger maps with the team starting at the same point of the first
tile, ``sim.step()`` timed with ``time.perf_counter`` after a warm-up that compiles every kernel,
and the full-recompute reference step (every disc cell re-tested, the frontier set rebuilt from
the whole map, every planned robot replanned with a full-map Dijkstra each step) timed in the
same run for fewer steps.

``team``
    1, 5, 10, 20, 50, 100 and 200 robots with a 50-cell (2.5 m) sensor on the 1000 x 1000 map.
``map``
    200 x 200, 500 x 500, 1000 x 1000, 2000 x 2000 and 4000 x 4000 maps for 50 robots with a
    50-cell sensor.
``radio``
    50 robots on the store (``../shared/maps/big-retail.yaml``, 3912 x 2354 cells) with a 2.5 m
    sensor and a 10 m radio: the disc model, the multi-wall model, and each with maps sent at
    10 kB/s a link (``link_rate``, docs/communication.md); ``x disc`` is the median step over the
    disc's. Target: multi-wall with the rate within 1.5x of the disc. No reference here.

Each configuration is timed ``--repeat`` times (fresh simulator, same seed, so the same
episode); the table shows the smallest of the per-run medians (the run least disturbed by other
load on the machine) and the spread of the medians. ``ref/inc`` compares the reference's median
with the incremental median over the same first steps. Targets: the 4000 x 4000 map within 1.5x
of the 200 x 200 map, and at most 5 ms per step for 50 robots with radius 50 (on every map size).
The exit status is 0 when both pass. Wall clock on a shared machine: the load average is printed.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import statistics
import sys
import time
from pathlib import Path

from bench_step import STRATEGY_NAMES, FullRecomputeSimulation, Simulation, build, tiled_grid, time_steps, warm_up

from troopers import Scenario
from troopers.scenario import build_simulation

TEAMS = (1, 5, 10, 20, 50, 100, 200)
MAP_SIZES = (200, 500, 1000, 2000, 4000)
RADIUS = 50  # cells: the store's 2.5 m sensor at 0.05 m
TEAM_MAP = 1000
MAP_TEAM = 50
STEP_TARGET_MS = 5.0
STORE = Path(__file__).resolve().parents[2] / "shared" / "maps" / "big-retail.yaml"
RADIOS = {"disc": {}, "multiwall": {"radio": "multiwall"}, "disc, 10 kB/s": {"link_rate": 1e4},
          "multiwall, 10 kB/s": {"radio": "multiwall", "link_rate": 1e4}}
RADIO_TARGET = 1.5  # multiwall with a rate against the disc


def measure(grid, robots: int, args) -> tuple[float, float, float, float]:
    """(best median, spread of medians, reference median, ref/inc) in milliseconds per step."""
    medians = []
    first = []
    for _ in range(args.repeat):
        inc = time_steps(build(Simulation, grid, robots, RADIUS, args.strategy), args.steps, args.seed)
        medians.append(inc.median)
        first.append(inc.ms)
        gc.collect()
    ref_ms = math.nan
    ratio = math.nan
    if not args.no_ref:
        ref = time_steps(build(FullRecomputeSimulation, grid, robots, RADIUS, args.strategy), args.ref_steps, args.seed)
        ref_ms = ref.median
        k = len(ref.ms)
        ratio = ref_ms / min(statistics.median(ms[:k]) for ms in first)
        gc.collect()
    return min(medians), max(medians) - min(medians), ref_ms, ratio


def table(title: str, rows, args) -> dict:
    print(f"\n{title}")
    header = f"{'robots':>6} {'map':>9} | {'inc ms':>7} {'spread':>7} | {'ref ms':>8} | {'ref/inc':>7} | load"
    print(header)
    print("-" * len(header))
    out = {}
    for robots, size in rows:
        grid = tiled_grid(size, args.seed, "open")
        best, spread, ref_ms, ratio = measure(grid, robots, args)
        out[robots, size] = best
        ref_txt = f"{ref_ms:8.2f}" if math.isfinite(ref_ms) else f"{'-':>8}"
        ratio_txt = f"{ratio:7.1f}" if math.isfinite(ratio) else f"{'-':>7}"
        print(f"{robots:6d} {f'{size}x{size}':>9} | {best:7.3f} {spread:7.3f} | {ref_txt} | {ratio_txt} | "
              f"{os.getloadavg()[0]:.2f}", flush=True)
        del grid
        gc.collect()
    return out


def radio_table(args) -> bool:
    """The step of 50 robots on the store under each radio (the module docstring)."""
    print(f"\nper-step cost against the radio ({MAP_TEAM} robots on the store, 10 m radio)")
    header = f"{'radio':<20} | {'ms':>7} {'spread':>7} | {'x disc':>6} | load"
    print(header)
    print("-" * len(header))
    base = Scenario(map=str(STORE), starts=((97.83, 58.83),), robots=MAP_TEAM, sensor_range=2.5, t_max=600.0,
                    strategy=args.strategy).with_overrides({"comm_range": 10.0, "r_lead": 6.0}
                                                            if args.strategy == "leader" else {"comm_range": 10.0})
    out = {}
    for name, changes in RADIOS.items():
        medians = []
        for _ in range(args.repeat):
            medians.append(time_steps(build_simulation(base.with_overrides(changes)), args.steps, args.seed).median)
            gc.collect()
        out[name] = min(medians)
        print(f"{name:<20} | {out[name]:7.3f} {max(medians) - min(medians):7.3f} | {out[name] / out['disc']:6.2f} | "
              f"{os.getloadavg()[0]:.2f}", flush=True)
    q = out["multiwall, 10 kB/s"] / out["disc"]
    print(f"multiwall, 10 kB/s / disc <= {RADIO_TARGET:g}: {'PASS' if q <= RADIO_TARGET else 'FAIL'} ({q:.2f}x)")
    return q <= RADIO_TARGET


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strategy", choices=STRATEGY_NAMES, default="leader")
    ap.add_argument("--table", choices=("team", "map", "both", "radio"), default="both")
    ap.add_argument("--steps", type=int, default=300, help="incremental steps per run (default 300)")
    ap.add_argument("--ref-steps", type=int, default=10, help="reference steps (default 10)")
    ap.add_argument("--repeat", type=int, default=3, help="incremental runs per configuration (default 3)")
    ap.add_argument("--no-ref", action="store_true", help="skip the reference")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    print(f"troopers scale benchmark: policy={args.strategy}, sensor radius {RADIUS} cells, {args.steps} steps "
          f"x {args.repeat} runs, reference {args.ref_steps} steps; cores {os.cpu_count()}, "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    warm_up(args.seed, "open", args.strategy)
    ok = True
    if args.table in ("team", "both"):
        table(f"per-step cost against team size ({TEAM_MAP}x{TEAM_MAP} map)", [(n, TEAM_MAP) for n in TEAMS], args)
    if args.table in ("map", "both"):
        res = table(f"per-step cost against map size ({MAP_TEAM} robots)", [(MAP_TEAM, s) for s in MAP_SIZES], args)
        q = res[MAP_TEAM, MAP_SIZES[-1]] / res[MAP_TEAM, MAP_SIZES[0]]
        flat = q <= 1.5
        fast = max(res.values()) <= STEP_TARGET_MS
        ok = flat and fast
        print(f"\n{MAP_SIZES[-1]}x{MAP_SIZES[-1]} / {MAP_SIZES[0]}x{MAP_SIZES[0]} <= 1.5: {'PASS' if flat else 'FAIL'} "
              f"({q:.2f}x)")
        print(f"{MAP_TEAM} robots, radius {RADIUS}: <= {STEP_TARGET_MS:g} ms per step on every map: "
              f"{'PASS' if fast else 'FAIL'} (worst {max(res.values()):.3f} ms)")
    if args.table == "radio":
        if not STORE.is_file():
            print(f"map not found: {STORE} (expected ../shared/maps beside the project)", file=sys.stderr)
            return 2
        ok = radio_table(args)
    print(f"total wall time {time.perf_counter() - t0:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
