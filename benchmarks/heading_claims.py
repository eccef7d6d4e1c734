"""The paper's claims re-measured for robots with a heading: cone sensors and unicycles.

Run::

    python benchmarks/heading_claims.py                    # 10 seeds, six kinds of robot (~10 min on 2 cores)
    python benchmarks/heading_claims.py --seeds 3 --robots omni:holonomic cone:90:holonomic

Each kind of robot is ``SENSOR:KINEMATICS``; the paper's is ``omni:holonomic``. For each, the four
scenes of ``troopers reproduce`` are run with ``leader``, ``field``, ``nearest`` and ``utility`` on
the same seeds (the same deployments), and the claims of figures 2-7 are judged as that command
judges them (:mod:`troopers.claims`). Printed, in markdown: the verdict of every claim per kind of
robot, then per scene the leader's completions and its t_99 against the paper's robots (the mean
of the per-seed ratios; a run that never reached 99 % counts its time limit, so a ratio over such
runs is a lower bound), and the same for ``field``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from troopers.claims import t99_or_limit
from troopers.reproduce import SCENES, reproduce
from troopers.stats import mean_ci

ROBOTS = ("omni:holonomic", "cone:180:holonomic", "cone:90:holonomic", "omni:unicycle", "cone:180:unicycle",
          "cone:90:unicycle")


def kind(spec: str) -> tuple[str, str]:
    sensor, _, kinematics = spec.rpartition(":")
    return sensor, kinematics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    start = time.perf_counter()
    scenes = {}
    for spec in args.robots:
        sensor, kinematics = kind(spec)
        scenes[spec] = {s.name: s for s in reproduce(args.seeds, sensor=sensor, kinematics=kinematics,
                                                     workers=args.workers)}
    print(f"{args.seeds} seeds per scene and strategy; {time.perf_counter() - start:.0f} s on {os.cpu_count()} cores; "
          f"turn rate 90 degrees/s\n")
    print("| claim | " + " | ".join(f"`{r}`" for r in args.robots) + " |")
    print("|---|" + "---|" * len(args.robots))
    claims = {r: [c for s in scenes[r].values() for c in s.claims()] for r in args.robots}
    for k, c in enumerate(claims[args.robots[0]]):
        cells = []
        for r in args.robots:
            ck = claims[r][k]
            cells.append(f"{ck.verdict} ({sum(p.holds is True for p in ck.parts)}/{len(ck.parts)})")
        print(f"| fig. {c.figure} | " + " | ".join(cells) + " |")
    base = args.robots[0]
    for strategy in ("leader", "field"):
        print(f"\n`{strategy}`: runs complete, and mean t_99 over the seeds (the time limit for a run short of 99 %) "
              f"with its ratio to `{base}`'s, paired per seed\n")
        print("| scene | " + " | ".join(f"`{r}`" for r in args.robots) + " |")
        print("|---|" + "---|" * len(args.robots))
        for name in SCENES:
            ref = [t99_or_limit(s) for s, _, _ in scenes[base][name].runs(strategy)]
            cells = []
            for r in args.robots:
                runs = scenes[r][name].runs(strategy)
                t99 = [t99_or_limit(s) for s, _, _ in runs]
                done = sum(s["termination"] == "complete" for s, _, _ in runs)
                m, _ = mean_ci(t99)
                ratio, half = mean_ci(list(np.array(t99) / np.array(ref)))
                cells.append(f"{done}/{len(runs)}, {m:.0f} s" + ("" if r == base else f", {ratio:.2f}x ± {half:.2f}"))
            print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
