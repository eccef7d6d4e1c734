"""Paths: what clearance-aware planning and view-pose targets gain, paired over seeds.

Every strategy runs each (map, seed) pair four times: plain (the paper's rule), with clearance
(``clearance``, ``clearance_weight``), with view poses (``view_poses``), and with both; the
differences against the plain run of the same pair are averaged with a 95 % Student-t interval
and counted for a sign test (how many pairs got better, worse; two-sided binomial p).
Metrics, all in simulated time: steps to 90 % and 99 % explored (pairs where both runs got
there), total path length travelled, overlap rate, wall contacts (must stay 0); and, as means
over the runs, the robots' distance to the nearest wall (every robot, every step) and the wall
clock per step.

Maps: DungeonMaps from ``/work/shared/maps`` (seeds vary the deployment) and generated rooms and
caves (``gen:rooms:SEED``, ``gen:cave:SEED``: seeds vary the map too).

    python benchmarks/bench_paths.py                  # leader and nearest, 10 seeds (~6 min on 1 core)
    python benchmarks/bench_paths.py --workers 2      # the same on 2 processes (not timed here)
    python benchmarks/bench_paths.py --strategies nearest utility random --seeds 10
    python benchmarks/bench_paths.py --clearance 0.3 --weight 5 --seeds 5 --first-seed 100   # tuning seeds
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy import ndimage, stats

from troopers.scenario import DEFAULT_SCENARIO, build_simulation
from troopers.stats import paired_difference

MAPS_DIR = Path(os.environ.get("TROOPERS_MAPS", "/work/shared/maps"))
DUNGEONS = ("dungeon-easy-1", "dungeon-medium-2", "dungeon-complex-1")
GENERATED = ("rooms", "cave")


def variants(clearance: float, weight: float, margin: float) -> dict[str, tuple]:
    """Every option spelled out, so that a strategy's defaults do not leak into a variant."""
    off = (("clearance", 0.0), ("view_poses", False))
    clear = (("clearance", clearance), ("clearance_weight", weight), ("view_poses", False))
    view = (("clearance", 0.0), ("view_poses", True), ("view_margin", margin))
    both = (("clearance", clearance), ("clearance_weight", weight), ("view_poses", True), ("view_margin", margin))
    return {"plain": off, "clearance": clear, "view": view, "both": both}


def instances(seeds: int, first: int = 0) -> list[tuple[str, str, int]]:
    out = []
    for name in DUNGEONS:
        path = MAPS_DIR / f"{name}.yaml"
        if path.exists():
            out += [(name, str(path), s) for s in range(first, first + seeds)]
    for kind in GENERATED:
        out += [(kind, f"gen:{kind}:{s}", s) for s in range(first, first + seeds)]
    return out


def run_one(job: tuple) -> dict:
    strategy, variant, params, label, source, seed, robots, t_max = job
    sc = DEFAULT_SCENARIO.replace(map=source, starts=(), robots=robots, strategy=strategy, t_max=t_max, seed=seed,
                                  params=params)
    sim = build_simulation(sc)
    r = sim.run(seed=seed)
    s = r.summary
    dt = sc.dt
    # how far the robots kept from walls: distance [m] from each recorded position to the nearest wall
    edt = ndimage.distance_transform_edt(sim.truth == 0) * sim.resolution
    cells = sim.grid.to_cell_coords(r.trajectories.reshape(-1, 2))
    rows = np.clip(np.floor(cells[:, 1]).astype(int), 0, edt.shape[0] - 1)
    cols = np.clip(np.floor(cells[:, 0]).astype(int), 0, edt.shape[1] - 1)

    def steps(t: float | None) -> float | None:
        return None if t is None else round(t / dt)

    return {"strategy": strategy, "variant": variant, "map": label, "seed": seed, "termination": s["termination"],
            "steps_90": steps(s["t_90"]), "steps_99": steps(s["t_99"]), "path": s["path_length_total"],
            "overlap": s["overlap_rate"], "contacts": s["wall_contacts"], "wall_s": s.get("wall_clock_s"),
            "wall_dist": float(edt[rows, cols].mean()), "ms_step": 1e3 * s.get("wall_clock_s", 0.0) / max(s["steps"], 1)}


def sign_test(d: list[float]) -> tuple[int, int, float]:
    """Pairs with a negative and a positive difference, and the two-sided sign-test p value."""
    lo = sum(x < 0 for x in d)
    hi = sum(x > 0 for x in d)
    p = float(stats.binomtest(lo, lo + hi).pvalue) if lo + hi else 1.0
    return lo, hi, p


def table(rows: list[dict], strategies: list[str], names: list[str]) -> str:
    by = {(r["strategy"], r["variant"], r["map"], r["seed"]): r for r in rows}
    lines = ["| strategy | change | steps to 90 % | steps to 99 % | path length (m) | overlap | contacts | "
             "reached 99 % | wall distance (m) | ms/step |",
             "|---|---|---|---|---|---|---|---|---|---|"]

    def means(runs: list[dict]) -> str:
        return (f"{np.mean([r['wall_dist'] for r in runs]):.3f} | "
                f"{np.mean([r['ms_step'] for r in runs]):.2f}")
    for strategy in strategies:
        base = {(k[2], k[3]): r for k, r in by.items() if k[0] == strategy and k[1] == "plain"}
        mean_cells = []
        for m in ("steps_90", "steps_99", "path", "overlap"):
            v = [r[m] for r in base.values() if r[m] is not None]
            mean_cells.append(f"{sum(v) / len(v):.3g}" if v else "-")
        contacts = sum(r["contacts"] for r in base.values())
        reached = sum(r["steps_99"] is not None for r in base.values())
        lines.append(f"| {strategy} | plain (mean) | {' | '.join(mean_cells)} | {contacts} | {reached}/{len(base)} | "
                     f"{means(list(base.values()))} |")
        for variant in names[1:]:
            cells = []
            for m, scale in (("steps_90", 1.0), ("steps_99", 1.0), ("path", 1.0), ("overlap", 100.0)):
                a, b = [], []
                for key, r0 in base.items():
                    r1 = by.get((strategy, variant, *key))
                    if r1 is not None and r0[m] is not None and r1[m] is not None:
                        a.append(r1[m])
                        b.append(r0[m])
                if len(a) < 2:
                    cells.append("-")
                    continue
                d = paired_difference(a, b)
                lo, hi, p = sign_test([x - y for x, y in zip(a, b)])
                unit = " pp" if m == "overlap" else ""
                rel = f" ({100 * d.mean / (sum(b) / len(b)):+.0f} %)" if m != "overlap" else ""
                cells.append(f"{scale * d.mean:+.1f}{unit}{rel} [{scale * d.low:+.1f}, {scale * d.high:+.1f}], "
                             f"{lo}-/{hi}+ p={p:.2g}")
            runs = [r for k, r in by.items() if k[0] == strategy and k[1] == variant]
            contacts = sum(r["contacts"] for r in runs)
            reached = sum(r["steps_99"] is not None for r in runs)
            lines.append(f"| {strategy} | {variant} | {' | '.join(cells)} | {contacts} | {reached}/{len(runs)} | "
                         f"{means(runs)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strategies", nargs="+", default=["leader", "nearest"])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first .. first + seeds - 1 (tune on others)")
    ap.add_argument("--robots", type=int, default=3)
    ap.add_argument("--t-max", type=float, default=300.0)
    ap.add_argument("--clearance", type=float, default=0.4, help="inflation radius [m] of the clearance runs")
    ap.add_argument("--weight", type=float, default=10.0, help="clearance_weight of the clearance runs")
    ap.add_argument("--margin", type=float, default=0.25, help="view_margin [m] of the view-pose runs")
    ap.add_argument("--variants", nargs="+", default=None, help="of plain, clearance, view, both (plain first)")
    ap.add_argument("--workers", type=int, default=1, help="processes (default 1: the machine is shared)")
    ap.add_argument("--json", type=Path, default=None, help="write every run's metrics here")
    args = ap.parse_args(argv)
    all_variants = variants(args.clearance, args.weight, args.margin)
    names = args.variants or list(all_variants)
    if names[0] != "plain":
        names = ["plain"] + [n for n in names if n != "plain"]
    jobs = [(s, v, all_variants[v], label, source, seed, args.robots, args.t_max)
            for s in args.strategies for (label, source, seed) in instances(args.seeds, args.first_seed) for v in names]
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as ex:
            rows = list(ex.map(run_one, jobs, chunksize=4))
    else:
        rows = [run_one(j) for j in jobs]
    wall = time.perf_counter() - t0
    print(f"{len(rows)} runs in {wall:.0f} s ({args.workers} worker(s), load average "
          f"{os.getloadavg()[0]:.2f}); {args.robots} robots, t_max {args.t_max:g} s, clearance "
          f"{args.clearance} m x {args.weight}, view margin {args.margin} m; maps "
          f"{', '.join(DUNGEONS)} + gen rooms, cave; seeds {args.first_seed}-{args.first_seed + args.seeds - 1}")
    print("Paired differences against plain: mean [95 % CI], pairs lower-/higher+ and the sign test's p\n")
    print(table(rows, args.strategies, names))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    bad = [r for r in rows if r["contacts"]]
    if bad:
        print(f"\nWALL CONTACTS in {len(bad)} runs", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
