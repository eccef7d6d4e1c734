"""Fingerprints of fixed runs: the summary and a hash of the trajectories of planar and 3-D
scenarios covering every strategy, sub-teams and losses, cones, unicycles and a city.

A refactor that must not change results (one core for the plane and for space) is checked by
recording the fingerprints before it and checking them after each stage::

    python benchmarks/fingerprints.py --record     # writes benchmarks/fingerprints.json
    python benchmarks/fingerprints.py              # checks against it; exit 1 naming what differs

The hash is the SHA-256 of ``trajectories.csv`` (positions to 0.1 mm, headings, roles, sub-teams)
and ``events.csv``; the summary's keys but the wall clock must match exactly. Numba compiles for
the host CPU, so bit-identical results are expected on the CPU the file was recorded on (its name
is in the file); elsewhere the check reports the differences but says they may come from the CPU.
About 5 s once the kernels are compiled.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

from troopers import Scenario
from troopers.scenario import build_simulation

FILE = Path(__file__).with_name("fingerprints.json")
CITY = "gen:city:2:nx=60:ny=60:nz=12"

#: label -> the scenario's settings and strategy parameters (Scenario.with_overrides)
SCENES: dict[str, dict] = {
    "leader, paper-fig3": {"strategy": "leader"},
    "field, paper-fig3": {"strategy": "field"},
    "nearest, paper-fig3": {"strategy": "nearest"},
    "utility, paper-fig3": {"strategy": "utility"},
    "random, paper-fig3": {"strategy": "random"},
    "leader, sub-teams and a loss": {"strategy": "leader", "robots": 5, "comm_range": 3.0, "r_lead": 2.5,
                                    "losses": ((0, 12.0),), "walls_block_links": True, "link_loss": 0.05},
    "leader, clearance and view poses": {"strategy": "leader", "clearance": 0.3, "view_poses": True},
    "leader, 90-degree cones on unicycles": {"strategy": "leader", "map": "office", "sensor": "cone:90",
                                             "kinematics": "unicycle", "sensor_range": 2.5},
    "nearest, 180-degree cones": {"strategy": "nearest", "sensor": "cone:180"},
    "leader, a city": {"strategy": "leader", "map": CITY, "robots": 4},
    "nearest, a city with cones": {"strategy": "nearest", "map": CITY, "sensor": "cone:90x60"},
    "field, a city": {"strategy": "field", "map": CITY},
}
T_MAX = 25.0


def fingerprint(changes: dict) -> dict:
    """The summary (but the wall clock) and the hash of one run of ``changes`` to the default scenario."""
    sc = Scenario(t_max=T_MAX).with_overrides(changes)
    result = build_simulation(sc).run(seed=sc.seed)
    digest = hashlib.sha256(result.trajectories_csv().encode())
    digest.update(result.events_csv().encode())
    summary = {k: v for k, v in result.summary.items() if k != "wall_clock_s"}
    return {"sha256": digest.hexdigest(), "summary": json.loads(json.dumps(summary))}


def host_cpu() -> str:
    """The CPU numba compiles for."""
    import llvmlite.binding as llvm

    return llvm.get_host_cpu_name()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--record", action="store_true", help=f"write {FILE.name} instead of checking against it")
    args = ap.parse_args(argv)
    now = {label: fingerprint(changes) for label, changes in SCENES.items()}
    if args.record:
        FILE.write_text(json.dumps({"cpu": host_cpu(), "t_max": T_MAX, "runs": now}, indent=1) + "\n")
        print(f"recorded {len(now)} fingerprints on {host_cpu()} into {FILE}")
        return 0
    recorded = json.loads(FILE.read_text())
    differ = []
    for label, fp in now.items():
        before = recorded["runs"].get(label)
        if before is None:
            differ.append(f"{label}: not recorded")
            continue
        keys = sorted(k for k in set(fp["summary"]) | set(before["summary"])
                      if fp["summary"].get(k) != before["summary"].get(k))
        if keys or fp["sha256"] != before["sha256"]:
            differ.append(f"{label}: " + (f"summary keys {', '.join(keys)}" if keys else "trajectories or events"))
    same_cpu = recorded["cpu"] == host_cpu()
    for line in differ:
        print("differs:", line)
    if not differ:
        print(f"all {len(now)} fingerprints match ({'same CPU' if same_cpu else 'recorded on ' + recorded['cpu']})")
    elif not same_cpu:
        print(f"(recorded on {recorded['cpu']}, checked on {host_cpu()}: numba's code differs between CPUs)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
