"""How fast each strategy explores: strategies x maps x team sizes x seeds, in simulated time.

Run::

    python benchmarks/quality.py --quick          # 3 test maps, 3 robots, 3 seeds (a minute or two)
    python benchmarks/quality.py                  # the test split, 3 and 5 robots, 5 seeds
    python benchmarks/quality.py --split train    # the training split (for choosing parameters)

Maps are split in two so that parameters chosen on one are reported on the other: *train* is
each DungeonMaps difficulty's first map (``../shared/maps``) and generated rooms, caves and
obstacle fields of seeds 1-2; *test* is the other DungeonMaps and the generators' seeds 101-102.
Every strategy runs the same seeds (same deployment). A run that does not reach 99 % by ``t_max``
counts as ``t_max`` in the medians (a censored value: the table says how many reached it).

Printed per map and team size: the median ``t_99`` [s] of each strategy with the number of runs
that reached 99 %, and ``troopers`` against the best other strategy there: the ratio of medians
and the seeds on which ``troopers`` was at least as fast as every other strategy.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

MAPS_DIR = Path(__file__).resolve().parents[2] / "shared" / "maps"
STRATEGIES = ("troopers", "leader", "utility", "nearest", "field")
SPLITS = {
    "train": [f"dungeon-{d}-1" for d in ("easy", "medium", "complex")] + [f"gen:{k}:{s}" for k in ("rooms", "cave", "obstacles")
                                                                           for s in (1, 2)],
    "test": [f"dungeon-{d}-{i}" for d in ("easy", "medium", "complex") for i in (2, 3)]
    + [f"gen:{k}:{s}" for k in ("rooms", "cave", "obstacles") for s in (101, 102)],
}
QUICK = ["dungeon-easy-2", "gen:rooms:101", "gen:cave:101"]


def _source(name: str) -> str:
    return name if name.startswith("gen:") else str(MAPS_DIR / f"{name}.yaml")


def one_run(job: tuple[str, str, int, int, float, float, dict]) -> dict:
    """Run one job ``(strategy, map, robots, seed, sensor_range, t_max, troopers' parameters)``;
    its summary's numbers."""
    from troopers import Scenario
    from troopers.scenario import build_simulation

    strategy, name, robots, seed, sensor, t_max, params = job
    sc = Scenario().with_overrides({"map": _source(name), "robots": robots, "strategy": strategy, "seed": seed,
                                    "sensor_range": sensor, "t_max": t_max, **(params if strategy == "troopers" else {})})
    s = build_simulation(sc).run(seed=seed).summary
    return {"strategy": strategy, "map": name, "robots": robots, "seed": seed, "t_99": s["t_99"],
            "t_90": s["t_90"], "termination": s["termination"], "path": s["path_length_total"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 test maps, 3 robots, 3 seeds")
    ap.add_argument("--split", choices=sorted(SPLITS), default="test")
    ap.add_argument("--robots", type=int, nargs="+", default=None, help="team sizes (default 3 5; --quick: 3)")
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default 5; --quick: 3)")
    ap.add_argument("--sensor", type=float, default=2.0, help="sensor range [m]")
    ap.add_argument("--t-max", type=float, default=600.0)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--set", dest="params", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter of the troopers strategy (repeatable), e.g. --set r_lead=2")
    args = ap.parse_args(argv)
    if not MAPS_DIR.is_dir():
        print(f"{MAPS_DIR} not found: the DungeonMaps are read from there", file=sys.stderr)
        return 2
    maps = QUICK if args.quick else SPLITS[args.split]
    sizes = args.robots or ([3] if args.quick else [3, 5])
    seeds = range(args.seeds or (3 if args.quick else 5))
    params = {k: float(v) for k, _, v in (p.partition("=") for p in args.params)}
    jobs = [(s, m, n, k, args.sensor, args.t_max, params) for m in maps for n in sizes for k in seeds for s in STRATEGIES]
    one_run((STRATEGIES[0], maps[0], sizes[0], 0, args.sensor, 5.0, params))  # compile once before the pool
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one_run, jobs, chunksize=2))
    wall = time.perf_counter() - t0
    print(f"{len(rows)} runs in {wall:.0f} s wall ({args.workers} workers); split {'quick' if args.quick else args.split}, "
          f"sensor {args.sensor:g} m, t_max {args.t_max:g} s; troopers {params or 'defaults'}\n")
    head = " | ".join(f"{s} t_99 (reached)" for s in STRATEGIES)
    print(f"| map | robots | {head} | troopers / best other | seeds troopers is fastest |")
    print("|---|---|" + "---|" * (len(STRATEGIES) + 2))
    ratios, wins, total = [], 0, 0
    for m in maps:
        for n in sizes:
            cell = {s: [r for r in rows if r["map"] == m and r["robots"] == n and r["strategy"] == s] for s in STRATEGIES}
            t99 = {s: [r["t_99"] if r["t_99"] is not None else args.t_max for r in sorted(cell[s], key=lambda r: r["seed"])]
                   for s in STRATEGIES}
            med = {s: statistics.median(v) for s, v in t99.items()}
            best = min((s for s in STRATEGIES if s != "troopers"), key=lambda s: med[s])
            ratio = med["troopers"] / med[best]
            ratios.append(ratio)
            fastest = sum(all(t99["troopers"][k] <= t99[s][k] for s in STRATEGIES) for k in range(len(seeds)))
            wins += fastest
            total += len(seeds)
            cols = " | ".join(f"{med[s]:.0f} ({sum(r['t_99'] is not None for r in cell[s])}/{len(cell[s])})" for s in STRATEGIES)
            print(f"| {m} | {n} | {cols} | {ratio:.2f} ({best}) | {fastest}/{len(seeds)} |")
    print(f"\ntroopers / best other strategy, median t_99: geometric mean {statistics.geometric_mean(ratios):.2f}, "
          f"range {min(ratios):.2f}-{max(ratios):.2f}; troopers fastest on {wins} of {total} (map, size, seed) runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
