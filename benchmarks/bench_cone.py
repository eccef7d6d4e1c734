"""The cone sensor's cost per robot per step, against the omnidirectional one and a full rescan.

Run::

    python benchmarks/bench_cone.py              # rooms, 3 robots, cones of 90 and 180 degrees
    python benchmarks/bench_cone.py --steps 200 --fov 60 120

A ``leader`` team (3 robots, 3.5 m sensor) explores ``gen:rooms:1`` (250 x 250 cells of 0.1 m)
with each cone; its poses (positions and headings) at every step are recorded, then the scans
alone are replayed from fresh state: the cone kernel (:func:`troopers.sensing.sense` with the
headings), the omnidirectional kernel at the same positions, and the full-recompute reference
(every cell of the disc traced and tested against the cone, :func:`troopers.sensing.traced_cells`).
The scene is also embedded in a map 16 x 16 times larger to show that the cost does not follow
the map's size. CPU time of this process (``time.process_time``), the least of ``--repeats``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from troopers import sensing
from troopers.scenario import DEFAULT_SCENARIO, build_simulation

ROOMS = "gen:rooms:1:width_m=25:height_m=25:resolution=0.1"


def record(fov: float, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Ground truth, positions ``[step, robot, 2]`` (cells), headings ``[step, robot]`` and the radius."""
    sc = DEFAULT_SCENARIO.replace(map=ROOMS, starts=(), robots=3, sensor_range=3.5, strategy="leader", params=(),
                                  t_max=3600.0, sensor=f"cone:{fov:g}")
    sim = build_simulation(sc)
    sim.reset(0)
    xy, heading = [sim.xy.copy()], [sim.heading.copy()]
    for _ in range(steps - 1):
        if sim.step():
            break
        xy.append(sim.xy.copy())
        heading.append(sim.heading.copy())
    return sim.truth.copy(), np.array(xy), np.array(heading), float(sim.sensor_cells)


def replay(truth, xy, heading, radius, half) -> float:
    h, w = truth.shape
    n = xy.shape[1]
    state = (np.full((h, w), -1, np.int8), np.zeros((h, w), np.uint8), truth == 0,
             np.zeros((n, h, (w + 7) // 8), np.uint8), np.zeros(n, np.int64))
    buf = np.empty(n * sensing.disc_cell_count(radius, (h, w)), np.int64)
    robots = np.arange(n)
    t0 = time.process_time()
    for p, hd in zip(xy, heading):
        sensing.sense(truth, *state, p, robots, radius, buf, hd, half)
    return (time.process_time() - t0) / (len(xy) * n)


def reference(truth, xy, heading, radius, half) -> float:
    buf = np.empty(sensing.disc_cell_count(radius), np.int64)
    t0 = time.process_time()
    for p, hd in zip(xy, heading):
        for (x, y), a in zip(p, hd):
            sensing.traced_cells(truth, x, y, radius, buf, a, half)
    return (time.process_time() - t0) / (len(xy) * xy.shape[1])


def embedded(truth, xy, factor: int):
    h, w = truth.shape
    big = np.ones((h * factor, w * factor), np.int8)
    r0, c0 = (big.shape[0] - h) // 2, (big.shape[1] - w) // 2
    big[r0:r0 + h, c0:c0 + w] = truth
    return big, xy + np.array([c0, r0], float)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--fov", type=float, nargs="+", default=[90.0, 180.0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; microseconds per robot per step")
    print("| field of view | cone | omni, same positions | cone / omni | full rescan | rescan / cone | map 16 x 16 larger |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for fov in args.fov:
        truth, xy, heading, radius = record(fov, args.steps)
        half = math.radians(fov) / 2
        replay(truth, xy[:2], heading[:2], radius, half)
        replay(truth, xy[:2], heading[:2], radius, math.pi)
        reference(truth, xy[:1], heading[:1], radius, half)
        cone = min(replay(truth, xy, heading, radius, half) for _ in range(args.repeats))
        omni = min(replay(truth, xy, heading, radius, math.pi) for _ in range(args.repeats))
        ref = min(reference(truth, xy, heading, radius, half) for _ in range(max(1, args.repeats // 2)))
        big, bxy = embedded(truth, xy, 16)
        replay(big, bxy[:2], heading[:2], radius, half)
        large = min(replay(big, bxy, heading, radius, half) for _ in range(args.repeats))
        print(f"| {fov:g} deg | {1e6 * cone:.1f} | {1e6 * omni:.1f} | {cone / omni:.2f} | {1e6 * ref:.1f} | "
              f"{ref / cone:.0f}x | {1e6 * large:.1f} ({large / cone:.2f}x) |")


if __name__ == "__main__":
    main()
