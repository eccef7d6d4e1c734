"""What each departure from the paper's text changes: paired runs with and without it.

For every switch that turns one of troopers' choices back into the paper's words (see
``docs/deviations.md``), run the paper's four scenes with the default and with the switch on the
same seeds, for the strategies it concerns, and report the completion counts, the paired
difference of ``t_99`` (switch minus default; a run that never reached 99 % counts as its time
limit), the smallest clearance to a wall of a robot the potential field moved, and the wall
contacts. Also re-checks the leadership
rule of section III-C on held-out maps (no trooper takes the lead beside a leader).

Run::

    python benchmarks/deviations.py                 # 20 seeds, every deviation (about 10 min on 2 cores)
    python benchmarks/deviations.py --seeds 5 --only f_att_max,guard
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from troopers import Scenario, load_scenario, run_scenario
from troopers.claims import t99_or_limit
from troopers.scenario import build_simulation
from troopers.stats import paired_difference

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("paper-fig2", "paper-fig3", "paper-fig4", "paper-fig6")
FIELD_STRATEGIES = ("leader", "field")


@dataclass(frozen=True)
class Deviation:
    """A switch: its key, what it restores, the strategies it concerns and the changes it makes
    to a scenario (strategy parameters, or scenario fields), applied to ``base`` too when given."""

    key: str
    title: str
    strategies: tuple[str, ...]
    params: tuple[tuple[str, Any], ...] = ()
    fields: tuple[tuple[str, Any], ...] = ()
    base_fields: tuple[tuple[str, Any], ...] = ()


DEVIATIONS = [
    Deviation("f_att_max", "attraction uncapped (`f_att_max = inf`, eq. 6 as written)", FIELD_STRATEGIES,
              params=(("f_att_max", float("inf")),)),
    Deviation("guard", "no guarded move (`guarded_move = false`)", FIELD_STRATEGIES,
              params=(("guarded_move", False),)),
    Deviation("f_att_max+guard", "attraction uncapped and no guarded move together", FIELD_STRATEGIES,
              params=(("f_att_max", float("inf")), ("guarded_move", False))),
    Deviation("damping", "eq. (7)'s printed sign (`damping_as_printed = true`: dv/dt = F + nu v)", FIELD_STRATEGIES,
              params=(("damping_as_printed", True),)),
    Deviation("sensed", "robots repel only when sensed (`sensed_robots_only = true`)", FIELD_STRATEGIES,
              params=(("sensed_robots_only", True),)),
    Deviation("retarget", "leaders re-select the closest frontier every step (`always_closest = true`)", ("leader",),
              params=(("always_closest", True),)),
    Deviation("detection", "leaders detected by range, not through the sub-team (`detection = \"range\"`), "
              "with walls blocking the radio", ("leader",), params=(("detection", "range"),),
              fields=(("walls_block_links", True),), base_fields=(("walls_block_links", True),)),
    Deviation("detection_open", "the same with links by range alone (the paper's base case)", ("leader",),
              params=(("detection", "range"),)),
    Deviation("r_lead", "r_lead = 3 m instead of 6 m", ("leader",), params=(("r_lead", 3.0),)),
    Deviation("rho0_rob", "rho0_rob = 1.0 m instead of 1.5 m", FIELD_STRATEGIES, params=(("rho0_rob", 1.0),)),
    Deviation("rho0_obs", "rho0_obs = 0.3 m instead of 0.4 m", FIELD_STRATEGIES, params=(("rho0_obs", 0.3),)),
    Deviation("nu", "nu = 1 /s instead of 2 /s", FIELD_STRATEGIES, params=(("nu", 1.0),)),
    Deviation("start", "the start point read off the figure 0.5 m further right (x + 0.5 m)", FIELD_STRATEGIES,
              fields=(("start_dx", 0.5),)),
]


def _scenario(scene: str, strategy: str, seed: int, params: tuple, fields: tuple) -> Scenario:
    sc = load_scenario(ROOT / "scenarios" / f"{scene}.toml")
    changes = dict(fields)
    dx = changes.pop("start_dx", 0.0)
    if dx:
        changes["starts"] = tuple((x + dx, y) for x, y in sc.starts)
    return sc.replace(strategy=strategy, seed=seed, params=params or sc.params, **changes)


def _run(job: tuple) -> dict:
    return run_scenario(_scenario(*job)).summary


def _row(deviation: Deviation, scene: str, strategy: str, base: list[dict], variant: list[dict]) -> str:
    d = paired_difference([t99_or_limit(s) for s in variant], [t99_or_limit(s) for s in base])
    done = lambda rs: sum(s["termination"] == "complete" for s in rs)  # noqa: E731
    clear = lambda rs: min(s["min_clearance"] for s in rs if s["min_clearance"] is not None)  # noqa: E731
    contacts = lambda rs: sum(s["wall_contacts"] for s in rs)  # noqa: E731
    return (f"| {scene} | `{strategy}` | {done(base)} → {done(variant)} | {d.text(' s')} | "
            f"{100 * clear(base):.0f} → {100 * clear(variant):.0f} | {contacts(base)} → {contacts(variant)} |")


def measure(deviations: list[Deviation], seeds: int, workers: int) -> list[str]:
    """Markdown tables, one per deviation."""
    jobs: dict[tuple, None] = {}
    for dev in deviations:
        for scene in SCENES:
            for strategy in dev.strategies:
                for seed in range(seeds):
                    jobs[(scene, strategy, seed, (), dev.base_fields)] = None
                    jobs[(scene, strategy, seed, dev.params, dev.fields)] = None
    keys = list(jobs)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = dict(zip(keys, pool.map(_run, keys, chunksize=4)))
    out = []
    for dev in deviations:
        out += [f"### {dev.key}: {dev.title}", "",
                "| scene | strategy | complete (default → switch) | t_99 switch − default, paired | "
                "min clearance (cm) | wall contacts |", "|---|---|---|---|---|---|"]
        for scene in SCENES:
            for strategy in dev.strategies:
                base = [results[(scene, strategy, s, (), dev.base_fields)] for s in range(seeds)]
                variant = [results[(scene, strategy, s, dev.params, dev.fields)] for s in range(seeds)]
                out.append(_row(dev, scene, strategy, base, variant))
        out.append("")
    return out


def hierarchy_check(seeds: int) -> list[str]:
    """Trooper-to-leader switches, and those beside a leader (as the step began) of the same
    sub-team within r_lead, on held-out maps (the DungeonMaps in ../shared/maps), 5 robots, r_lead 2 m, full communication."""
    maps = sorted((ROOT.parent / "shared" / "maps").glob("dungeon-*.yaml"))
    if not maps:
        return ["(hierarchy check skipped: ../shared/maps not found)", ""]
    switches = beside = 0
    for path in maps:
        for seed in range(seeds):
            sc = Scenario(map=str(path), starts=(), robots=5, seed=seed, t_max=120.0, sensor_range=2.5,
                          params=(("r_lead", 2.0),))
            sim = build_simulation(sc)
            sim.reset(seed)
            done = False
            while not done:
                previous, xy, team = sim.roles.copy(), sim.xy_world, sim.team_of.copy()  # what the step decides on
                done = sim.step()
                now = sim.roles
                for i in np.flatnonzero((previous == 0) & (now == 1) & sim.active):
                    switches += 1  # beside a robot that was a leader when the step decided
                    others = (previous == 1) & (team == team[i]) & (np.arange(len(now)) != i)
                    beside += int((np.hypot(*(xy[others] - xy[i]).T) <= 2.0).any())
    return [f"Leadership rule on {len(maps)} held-out maps x {seeds} seeds (5 robots, r_lead 2 m, full "
            f"communication, 120 s): {switches} trooper-to-leader switches, {beside} of them beside a leader "
            "of the same sub-team within r_lead.", ""]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", default="", help="comma-separated deviation keys (default: all)")
    parser.add_argument("--no-hierarchy", action="store_true", help="skip the leadership-rule check")
    args = parser.parse_args(argv)
    chosen = [d for d in DEVIATIONS if not args.only or d.key in args.only.split(",")]
    if args.only and len(chosen) != len(args.only.split(",")):
        parser.error(f"--only: known keys are {', '.join(d.key for d in DEVIATIONS)}")
    start = time.perf_counter()
    lines = [f"Paired runs over seeds 0-{args.seeds - 1} on the paper's scenes (scenario files in scenarios/).", ""]
    lines += measure(chosen, args.seeds, args.workers)
    if not args.no_hierarchy:
        lines += hierarchy_check(max(1, args.seeds // 4))
    lines.append(f"({time.perf_counter() - start:.0f} s of wall-clock time)")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
