"""Leader, field and nearest in 3-D: a MAV team over generated cities, paired by seed.

Run::

    python benchmarks/compare_3d.py                       # 10 seeds, 64 m x 64 m x 20 m cities
    python benchmarks/compare_3d.py --seeds 4 --size 96   # quicker: 48 m x 48 m x 20 m
    python benchmarks/compare_3d.py --out runs/compare_3d --workers 2

Seed ``s`` (0 .. ``--seeds`` - 1) draws both the scene, ``city(s, nx=size, ny=size, nz=40)``
(0.5 m voxels, the flight band from 1 m to the top), and the deployment: the same scene and the
same starts for the three strategies, so their differences are paired per seed. Each team has
``--robots`` MAVs (10) with the default cone (90 degrees wide, 60 degrees high, about the yaw and
the pitch), a ``--range`` of 10 m, 1 m/s and unlimited communication; a run ends when it is
complete, stalled, or at ``--t-max`` of simulated time (1800 s: six times what the leader needs
on these scenes, so that ``nearest`` mostly finishes too).

Per strategy: the completion rate (with its Wilson 95 % interval), the mean and 95 % Student-t
half-width of t_50, t_90 and t_99, where a run that never reached the level counts as ``--t-max``
(so those means are lower bounds whenever a level was missed; the number of runs that reached it
is given beside them), the explored fraction at the end, the total path length, the overlap rate
and the wall contacts; then the per-seed differences leader - field and leader - nearest on t_90
(censored the same way) and on the explored fraction at the end. Runs go to a process pool; the
tables are printed and written, with every run's summary, into ``--out``; ``--table-from
RUNS_JSON`` prints the tables of runs written before.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from troopers.params import SimConfig
from troopers.space import city
from troopers.space.sim import SpaceSimulation
from troopers.stats import mean_ci, paired_difference, wilson_interval

STRATEGIES = ("leader", "field", "nearest")
LEVELS = ("t_50", "t_90", "t_99")
NZ = 40  # 20 m of 0.5 m voxels
SENSOR = (90.0, 60.0)  # the cone's horizontal and vertical fields of view [deg]
KEEP = ("termination", "sim_time", "steps", "explored_fraction", *LEVELS, "t_complete", "path_length_total",
        "overlap_rate", "wall_contacts", "stalls", "role_changes", "reachable_volume_m3", "wall_clock_s")


def one_run(strategy: str, seed: int, size: int, robots: int, sensor_range: float, t_max: float) -> dict:
    """Seed ``seed``'s city and deployment explored by ``strategy``; the summary's keys of :data:`KEEP`."""
    world = city(seed, nx=size, ny=size, nz=NZ)
    sim = SpaceSimulation(world, robots, strategy, SimConfig(sensor_range=sensor_range, t_max=t_max), sensor=SENSOR)
    t0 = time.perf_counter()
    s = sim.run(seed=seed).summary
    out = {k: s[k] for k in KEEP}
    out.update(strategy=strategy, seed=seed, wall_clock_s=round(time.perf_counter() - t0, 2))
    return out


def censored(runs: list[dict], key: str, t_max: float) -> list[float]:
    """``key`` of every run, ``t_max`` where the level was never reached."""
    return [t_max if r[key] is None else float(r[key]) for r in runs]


def cell(values: list[float], digits: int = 1, scale: float = 1.0) -> str:
    m, h = mean_ci(values)
    if m is None:
        return "-"
    return f"{scale * m:.{digits}f}" + ("" if h is None else f" ± {scale * h:.{digits}f}")


def table(runs: list[dict], t_max: float) -> str:
    """The Markdown tables of the runs (grouped by strategy, paired by seed)."""
    by = {s: sorted((r for r in runs if r["strategy"] == s), key=lambda r: r["seed"]) for s in STRATEGIES}
    head = ["strategy", "runs", "complete", *(f"{k} (s)" for k in LEVELS), "explored at end (%)",
            "path length (m)", "overlap rate", "wall contacts", "wall clock / run (s)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s, rs in by.items():
        if not rs:
            continue
        k = sum(r["termination"] == "complete" for r in rs)
        lo, hi = wilson_interval(k, len(rs))
        levels = [f"{cell(censored(rs, key, t_max))} ({sum(r[key] is not None for r in rs)}/{len(rs)})"
                  for key in LEVELS]
        ends = {t: sum(r["termination"] == t for r in rs) for t in ("stalled", "timeout")}
        end_note = ", ".join(f"{n} {t}" for t, n in ends.items() if n)
        lines.append("| " + " | ".join([
            s, str(len(rs)),
            f"{k}/{len(rs)} [{100 * lo:.0f}-{100 * hi:.0f} %]" + (f" ({end_note})" if end_note else ""),
            *levels, cell([r["explored_fraction"] for r in rs], 1, 100.0),
            cell([r["path_length_total"] for r in rs], 0), cell([r["overlap_rate"] for r in rs], 2),
            cell([r["wall_contacts"] for r in rs], 1), cell([r["wall_clock_s"] for r in rs], 0)]) + " |")
    pairs = [o for o in ("field", "nearest") if by["leader"] and by[o]]
    if pairs:
        lines += ["", "| paired difference | mean | 95 % CI | d_z | seeds |", "|---|---|---|---|---|"]
    for what, unit, scale, pick in (
            ("t_90 (censored at the limit)", " s", 1.0, lambda rs: censored(rs, "t_90", t_max)),
            ("explored at the end (percentage points)", "", 100.0, lambda rs: [r["explored_fraction"] for r in rs])):
        for other in pairs:
            a, b = by["leader"], by[other]
            seeds = sorted({r["seed"] for r in a} & {r["seed"] for r in b})
            if not seeds:
                continue
            d = paired_difference(pick([r for r in a if r["seed"] in seeds]),
                                  pick([r for r in b if r["seed"] in seeds]))
            lines.append(f"| leader - {other}, {what} | {scale * d.mean:+.1f}{unit} | "
                         f"[{scale * d.low:+.1f}, {scale * d.high:+.1f}] | "
                         f"{'-' if d.effect is None else f'{d.effect:.2f}'} | {d.n} |")
    lines += ["", f"Means ± the half-width of the 95 % Student-t interval over the seeds. A level a run never "
              f"reached counts as the time limit ({t_max:g} s), so a mean with fewer runs than seeds beside it "
              "is a lower bound; the completion interval is Wilson's. Wall clock: one worker, while the others "
              "ran.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0 .. SEEDS-1 (scene and deployment)")
    ap.add_argument("--size", type=int, default=128, help="the city's voxels along x and y (0.5 m each)")
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--range", type=float, default=10.0, dest="sensor_range", help="the cone's radius [m]")
    ap.add_argument("--t-max", type=float, default=1800.0, help="simulated time limit [s]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--strategies", nargs="+", default=list(STRATEGIES), choices=STRATEGIES)
    ap.add_argument("--out", type=Path, default=Path("runs/compare_3d"))
    ap.add_argument("--table-from", type=Path, metavar="RUNS_JSON",
                    help="print the tables of a runs.json written before (with its --t-max) instead of running")
    args = ap.parse_args(argv)
    if args.table_from is not None:
        print(table(json.loads(args.table_from.read_text(encoding="utf-8")), args.t_max))
        return 0
    if args.seeds < 2 or args.size < 16 or args.workers < 1:
        ap.error("--seeds must be >= 2, --size >= 16 and --workers >= 1")
    res = 0.5
    print(f"{args.seeds} seeds x {', '.join(args.strategies)}: city {args.size * res:g} m x {args.size * res:g} m x "
          f"{NZ * res:g} m, {args.robots} MAVs, cone {SENSOR[0]:g} x {SENSOR[1]:g} deg, range {args.sensor_range:g} m, "
          f"t_max {args.t_max:g} s, {args.workers} workers on {os.cpu_count()} CPUs", flush=True)
    jobs = [(s, seed) for seed in range(args.seeds) for s in args.strategies]
    runs: list[dict] = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(one_run, s, seed, args.size, args.robots, args.sensor_range, args.t_max): (s, seed)
                   for s, seed in jobs}
        for f in as_completed(futures):
            r = f.result()
            runs.append(r)
            print(f"  [{len(runs):2d}/{len(jobs)}] {r['strategy']:7s} seed {r['seed']}: {r['termination']:8s} "
                  f"{100 * r['explored_fraction']:5.1f} % at {r['sim_time']:6.1f} s, t_90 {r['t_90']}, "
                  f"{r['wall_clock_s']:.0f} s wall", flush=True)
    wall = time.perf_counter() - t0
    text = table(runs, args.t_max)
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    note = (f"{len(runs)} runs in {wall / 60:.1f} min wall clock with {args.workers} workers on {os.cpu_count()} CPUs"
            + (f" (load average at the end {load[0]:.1f})" if load else "") + f"; {platform.python_version()}, "
            f"{platform.machine()}.")
    cmd = "python benchmarks/compare_3d.py " + " ".join(sys.argv[1:] if argv is None else argv)
    print()
    print(text)
    print(note)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "compare_3d.md").write_text(f"`{cmd.strip()}`\n\n{text}\n{note}\n", encoding="utf-8")
    (args.out / "runs.json").write_text(json.dumps(sorted(runs, key=lambda r: (r["strategy"], r["seed"])), indent=1),
                                        encoding="utf-8")
    print(f"written: {args.out / 'compare_3d.md'}, {args.out / 'runs.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
