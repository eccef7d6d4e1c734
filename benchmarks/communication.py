"""The paper's claim under realistic radio: strategies x radios x scenes x seeds (docs/communication.md).

    python benchmarks/communication.py                    # the tables of docs/communication.md
    python benchmarks/communication.py --seeds 3 --scenes paper-fig3 office
    python benchmarks/communication.py --store            # also the store, 10 robots, 600 s, 3 seeds

Scenes: the paper's four ready scenarios (their maps, team, starts and sensors) and the built-in
office with 4 robots and a 2.5 m sensor; with ``--store``, the 196 m x 118 m store of
``../shared/maps/big-retail.yaml`` with 10 robots. Strategies: ``leader`` (the paper's local
leaders), ``nearest``, ``utility``, and ``nearest`` with the reconnection rule
(``reconnect_after`` = 10 s). Radios (which links work):

``any range``
    every robot hears every other (the default);
``disc 3 m``
    the paper's model with ``comm_range`` = 3 m (and ``r_lead`` = 3 m, condition (9));
``multiwall -20 dBm``
    log-distance path loss with 3.4 dB per wall (COST 231) and -90 dBm sensitivity, the
    documented defaults of a 2.4 GHz low-power radio, at its lowest transmit power (at the
    default 0 dBm it reaches 300 m in free space and never splits a team in these scenes);

each with the maps merged at once (``unlimited``, the paper's) or sent at 100, 10 or 1 kB/s a
link (``link_rate``, :mod:`troopers.exchange`).

Each row (the table of docs/communication.md; ``--csv`` keeps every run): completed runs, the
times to completion and to 99 % as geometric means of the ratio to the same strategy, scene and
seed with any range and merged maps, the mean link up-time, knowledge age and kilobytes sent per
run, and the most leaders at once. Trials run in a process pool (``--workers``); the
numbers do not depend on it.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from troopers import Scenario, run_scenario
from troopers.scenario import load_scenario

STORE = Path(__file__).resolve().parents[2] / "shared" / "maps" / "big-retail.yaml"
SCENES = ("paper-fig2", "paper-fig3", "paper-fig4", "paper-fig6", "office")
STRATEGIES: dict[str, dict[str, Any]] = {
    "leader": {"strategy": "leader"},
    "nearest": {"strategy": "nearest"},
    "utility": {"strategy": "utility"},
    "nearest + reconnect 10 s": {"strategy": "nearest", "reconnect_after": 10.0},
}
LINKS: dict[str, dict[str, Any]] = {
    "any range": {},
    "disc 3 m": {"comm_range": 3.0},
    "multiwall -20 dBm": {"radio": "multiwall", "radio_tx_power": -20.0},
}
RATES: dict[str, dict[str, Any]] = {
    "unlimited": {}, "100 kB/s": {"link_rate": 1e5}, "10 kB/s": {"link_rate": 1e4}, "1 kB/s": {"link_rate": 1e3},
}
RADIOS: dict[str, dict[str, Any]] = {f"{link}, {rate}": {**lk, **rt} for link, lk in LINKS.items()  # the first: the reference
                                     for rate, rt in RATES.items()}
KEYS = ("termination", "t_99", "t_complete", "explored_fraction", "link_uptime", "knowledge_age_mean",
        "overlap_rate", "leaders_max", "bytes_sent_total", "wall_clock_s")


def base(scene: str) -> Scenario:
    """The scene's scenario."""
    if scene == "office":
        return Scenario(map="office", robots=4, sensor_range=2.5, t_max=600.0)
    if scene == "store":
        return Scenario(map=str(STORE), starts=((97.83, 58.83),), robots=10, sensor_range=2.5, t_max=600.0)
    return load_scenario(scene)


def trial(scene: str, strategy: str, radio: str, seed: int) -> dict[str, Any]:
    changes = {**STRATEGIES[strategy], **RADIOS[radio], "seed": seed}
    if "comm_range" in changes and changes["strategy"] == "leader":
        changes["r_lead"] = min(6.0, changes["comm_range"])  # condition (9): R_com >= r_lead
    s = run_scenario(base(scene).with_overrides(changes)).summary
    return {"scene": scene, "strategy": strategy, "radio": radio, "seed": seed, **{k: s[k] for k in KEYS}}


def _ratio(cell: list[dict[str, Any]], base: dict[tuple, dict[str, Any]], key: str) -> str:
    """The geometric mean over ``cell``'s runs of ``key`` against the same scene and seed in ``base``."""
    ratios = [r[key] / base[r["scene"], r["seed"]][key] for r in cell
              if r[key] and base.get((r["scene"], r["seed"]), {}).get(key)]
    return f"{math.exp(statistics.fmean(math.log(x) for x in ratios)):.2f}x" if ratios else "-"


def _mean(values: list, fmt: str) -> str:
    got = [v for v in values if v is not None]
    return fmt.format(statistics.fmean(got)) if got else "-"


def table(rows: list[dict[str, Any]]) -> str:
    """The table of docs/communication.md: per radio and strategy, the completed runs, ``t_complete``
    and ``t_99`` as geometric means of the ratio to the same strategy, scene and seed with any range
    and merged maps, and the means of the link up-time, knowledge age and kilobytes sent."""
    reference = next(iter(RADIOS))
    out = ["| links, maps | strategy | complete | t_complete | t_99 | link up-time | knowledge age (s) | kB sent "
           "| leaders (max) |", "|---|---|---|---|---|---|---|---|---|"]
    for radio in RADIOS:
        for strategy in STRATEGIES:
            cell = [r for r in rows if (r["strategy"], r["radio"]) == (strategy, radio)]
            if not cell:
                continue
            base = {(r["scene"], r["seed"]): r for r in rows if (r["strategy"], r["radio"]) == (strategy, reference)}
            done = sum(r["termination"] == "complete" for r in cell)
            kb = [None if r["bytes_sent_total"] is None else r["bytes_sent_total"] / 1e3 for r in cell]
            out.append(f"| {radio} | {strategy} | {done}/{len(cell)} | {_ratio(cell, base, 't_complete')} | "
                       f"{_ratio(cell, base, 't_99')} | {_mean([r['link_uptime'] for r in cell], '{:.2f}')} | "
                       f"{_mean([r['knowledge_age_mean'] for r in cell], '{:.1f}')} | {_mean(kb, '{:.0f}')} | "
                       f"{max(r['leaders_max'] for r in cell)} |")
    medians = ", ".join(
        f"`{s}` {statistics.median(v):.1f} s" for s in STRATEGIES
        if (v := [r["t_complete"] for r in rows if (r["strategy"], r["radio"]) == (s, reference) and r["t_complete"]]))
    return "\n".join(out) + f"\n\nMedians with {reference}: {medians} to complete."


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1 per cell (the store: at most 3)")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES))
    ap.add_argument("--strategies", nargs="+", default=list(STRATEGIES), choices=list(STRATEGIES))
    ap.add_argument("--store", action="store_true", help="also the store (10 robots, 600 s)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--csv", type=Path, default=None, help="also write every run's row here")
    args = ap.parse_args(argv)
    scenes = list(args.scenes) + (["store"] if args.store else [])
    if "store" in scenes and not STORE.is_file():
        print(f"map not found: {STORE} (expected ../shared/maps beside the project)", file=sys.stderr)
        return 2
    jobs = [(scene, strategy, radio, seed) for scene in scenes for strategy in args.strategies for radio in RADIOS
            for seed in range(min(args.seeds, 3) if scene == "store" else args.seeds)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(trial, *zip(*jobs), chunksize=4))
    print(f"{len(rows)} runs in {time.perf_counter() - t0:.0f} s ({args.workers} workers)")
    print(table(rows))
    if args.csv is not None:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
