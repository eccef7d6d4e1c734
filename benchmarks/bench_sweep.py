"""Trials per hour of a sweep: serial against a process pool, on the paper's scenes.

The default sweep is 20 trials: the four paper scenarios (``scenarios/paper-fig*.toml``) x the five
strategies x 1 seed, full missions (``t_max`` of each scenario). Both runs must write the same
``runs.csv``; the script checks it.

    python benchmarks/bench_sweep.py               # serial and 2 workers
    python benchmarks/bench_sweep.py --workers 4 --seeds 2
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from troopers.experiments import parse_sweep, run_sweep
from troopers.policies import strategy_names

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--t-max", type=float, default=None, help="override every scenario's t_max (s)")
    args = ap.parse_args()
    data = {"name": "bench", "seeds": args.seeds, "root_seed": 1,
            "vary": {"scenario": [f"paper-fig{k}.toml" for k in (2, 3, 4, 6)], "strategy": {"name": strategy_names()}}}
    if args.t_max is not None:
        data["set"] = {"t_max": args.t_max}
    sweep = parse_sweep(data, base_dir=ROOT / "scenarios")
    n = len(sweep.trials)
    run_sweep(parse_sweep({**data, "seeds": 1, "vary": {"strategy": {"name": strategy_names()}}, "set": {"t_max": 1.0},
                           "scenario": "paper-fig3.toml"}, base_dir=ROOT / "scenarios"),
              tempfile.mkdtemp(), figures=False)  # compile the kernels once (cached on disk)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers in (("serial", None), (f"{args.workers} workers", args.workers)):
            out = Path(tmp) / label.replace(" ", "-")
            start = time.perf_counter()
            if workers is None:
                run_sweep(sweep, out, figures=False)
            else:
                with ProcessPoolExecutor(workers) as pool:
                    run_sweep(sweep, out, executor=pool, in_flight=2 * workers, figures=False)
            wall = time.perf_counter() - start
            rows[label] = (wall, (out / "runs.csv").read_bytes())
            print(f"{label:>10}: {n} trials in {wall:7.1f} s = {3600 * n / wall:7.0f} trials/hour")
    first, *others = rows.values()
    same = all(r[1] == first[1] for r in others)
    print(f"speed-up {first[0] / list(rows.values())[-1][0]:.2f}x; identical runs.csv: {same}")
    if not same:
        raise SystemExit("runs.csv differs between serial and parallel runs")


if __name__ == "__main__":
    main()
