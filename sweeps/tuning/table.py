"""The tables of docs/tuning.md, from the two sweeps' runs.csv:

    troopers sweep sweeps/tuning-test.toml --workers 2
    troopers sweep sweeps/tuning-fig4.toml --workers 2
    python sweeps/tuning/table.py [RUNS_DIR]        # default: runs

Completion with its Wilson 95 % interval; t_99 as the mean over the runs that reached 99 % and as
the mean with t_max for the others, each with the half-width of its 95 % Student-t interval.
"""

from __future__ import annotations

import sys
from pathlib import Path

from troopers.experiments import read_runs
from troopers.stats import paired_difference
from troopers.tune import SUMMARY_HEAD, summary_cells

NAMES = {"field-default": "field, default parameters", "field-tuned": "field, tuned (study `field`)",
         "leader-default": "leader, default parameters", "leader-tuned": "leader, tuned (study `leader`)",
         "leader-field-tuned": "leader, with the field's tuned values"}


def label(row: dict) -> str:
    return Path(str(row["scenario"])).stem


def table(rows: list[dict], title: str) -> str:
    lines = [f"### {title}", "", "| parameters | " + " | ".join(SUMMARY_HEAD) + " |", "|---|" + "---|" * len(SUMMARY_HEAD)]
    for key, name in NAMES.items():
        group = [r for r in rows if label(r) == key]
        if group:
            lines.append(f"| {name} | " + " | ".join(summary_cells(group)) + " |")
    return "\n".join(lines) + "\n"


def per_map(rows: list[dict]) -> str:
    maps = list(dict.fromkeys(Path(str(r["map.source"])).stem for r in rows))
    keys = [k for k in NAMES if any(label(r) == k for r in rows)]
    lines = ["### Completion per test map (of 10 seeds)", "", "| map | " + " | ".join(keys) + " |",
             "|---|" + "---|" * len(keys)]
    for m in maps:
        cells = []
        for k in keys:
            group = [r for r in rows if label(r) == k and Path(str(r["map.source"])).stem == m]
            done = sum(r["status"] == "ok" and r["termination"] == "complete" for r in group)
            cells.append(f"{done}/{len(group)}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def paired(rows: list[dict], pairs: list[tuple[str, str]]) -> str:
    """Tuned minus default on the same map and seed: t_99 (t_max where not reached) and completion."""
    def by_key(name: str) -> dict:
        return {(str(r.get("map.source")), r["seed"]): r for r in rows if label(r) == name}

    lines = ["### Paired differences (same map and seed)", "",
             "| comparison | t_99 with t_max if not reached (s) | completed (runs) |", "|---|---|---|"]
    for a, b in pairs:
        ra, rb = by_key(a), by_key(b)
        keys = sorted(set(ra) & set(rb))
        if not keys:
            continue
        t = lambda r: float(r["t_99"] if r["t_99"] is not None else r["t_max"])  # noqa: E731
        d = paired_difference([t(ra[k]) for k in keys], [t(rb[k]) for k in keys])
        done = lambda r: r["termination"] == "complete"  # noqa: E731
        only_a = sum(done(ra[k]) and not done(rb[k]) for k in keys)
        only_b = sum(done(rb[k]) and not done(ra[k]) for k in keys)
        lines.append(f"| {a} - {b} | {d.text(' s')} | {only_a} only {a}, {only_b} only {b} |")
    return "\n".join(lines) + "\n"


PAIRS = [("field-tuned", "field-default"), ("leader-tuned", "leader-default"),
         ("leader-field-tuned", "leader-default"), ("field-tuned", "leader-default")]


def main(runs_dir: str = "runs") -> None:
    base = Path(runs_dir)
    test = read_runs(base / "sweep-tuning-test" / "runs.csv")
    print(table(test, "Held-out test: the nine DungeonMaps, 3 robots, 2 m sensor, 10 seeds per map, t_max = 300 s"))
    print(per_map(test))
    print(paired(test, PAIRS))
    fig4 = base / "sweep-tuning-fig4" / "runs.csv"
    if fig4.exists():
        rows = read_runs(fig4)
        print(table(rows, "The scene of fig. 4 (scenarios/paper-fig4.toml), 20 seeds"))
        print(paired(rows, PAIRS))


if __name__ == "__main__":
    main(*sys.argv[1:])
