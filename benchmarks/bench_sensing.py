"""The sensing kernel alone, per robot per step, replayed along recorded trajectories.

Run::

    python benchmarks/bench_sensing.py                 # rooms (3 robots) and the store (50 robots)
    python benchmarks/bench_sensing.py --scenes rooms  # the small map only (a few seconds)
    python benchmarks/bench_sensing.py --store-steps 200

Scenes:

``rooms``  the generated map ``gen:rooms:1:width_m=25:height_m=25:resolution=0.1`` (250 x 250
           cells), 3 ``leader`` robots with a 3.5 m sensor (35 cells), ``--rooms-steps`` steps;
``store``  ``../shared/maps/big-retail.yaml`` (3912 x 2354 cells of 0.05 m), 50 ``leader``
           robots from the maps' documented start point, 2.5 m sensor (50 cells), the first
           ``--store-steps`` steps.

Each scene is simulated once to record every robot's position at every step; then the scans alone
are replayed from fresh state (empty beliefs and sensed-cell sets), all robots as one sub-team per
step, as the simulator calls :func:`troopers.sensing.sense`. Reported per robot per step:

* ``sense``: the kernel, microseconds (the least of ``--repeats`` replays: CPU time of this
  process, ``time.process_time``, so that other jobs on a shared machine count as little as they can;
  the kernel runs on one thread);
* ``reference``: every cell of the disc tested by tracing its lines of sight, nothing skipped or
  remembered (:func:`troopers.sensing.traced_cells`), in the same process, and the ratio;
* ``visited`` / ``traced`` / ``hidden``: cells the kernel looked at, traced, and traced but found
  hidden (:func:`troopers.sensing.scan_counts`), against the disc's size;
* the map-size check: the same scene embedded (padded with occupied cells) in a map 2 x 2 times
  larger, and in one of 4000 x 4000 cells for the rooms, and the ratio of the kernel's times.

With an older troopers on ``PYTHONPATH`` (no ``traced_cells`` / ``scan_counts``) only the kernel's
times are reported, so that old and new can be compared in alternating runs. The load average is
printed; compare ratios, not absolute figures.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from troopers import sensing
from troopers.scenario import DEFAULT_SCENARIO, build_simulation

ROOMS = "gen:rooms:1:width_m=25:height_m=25:resolution=0.1"
STORE = Path(__file__).resolve().parents[2] / "shared" / "maps" / "big-retail.yaml"
STORE_START = (97.83, 58.83)


def record(map_spec: str, robots: int, sensor_m: float, steps: int, starts=()) -> tuple[np.ndarray, np.ndarray, float]:
    """Ground truth, positions ``[step, robot, 2]`` (cell coordinates) and the sensor radius in cells."""
    sc = DEFAULT_SCENARIO.replace(map=map_spec, starts=starts, robots=robots, sensor_range=sensor_m,
                                  strategy="leader", params=(), t_max=3600.0)
    sim = build_simulation(sc)
    sim.reset(0)
    path = [sim.xy.copy()]
    for _ in range(steps - 1):
        if sim.step():
            break
        path.append(sim.xy.copy())
    return sim.truth.copy(), np.array(path), float(sim.sensor_cells)


def embed(truth: np.ndarray, path: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The scene in the middle of a larger map of occupied cells."""
    h, w = truth.shape
    big = np.ones(shape, np.int8)
    r0, c0 = (shape[0] - h) // 2, (shape[1] - w) // 2
    big[r0:r0 + h, c0:c0 + w] = truth
    return big, path + np.array([c0, r0], float)


def replay(truth: np.ndarray, path: np.ndarray, radius: float, counts: bool = False):
    """Seconds per robot per step of the scans along ``path`` (and the kernel's counts, summed)."""
    h, w = truth.shape
    n = path.shape[1]
    belief = np.full((h, w), -1, np.int8)
    seen = np.zeros((h, w), np.uint8)
    reach = truth == 0
    own = np.zeros((n, h, (w + 7) // 8), np.uint8)
    count = np.zeros(n, np.int64)
    old = (sensing.blocker_cache(n, radius, (h, w)),) if hasattr(sensing, "blocker_cache") else ()  # an older kernel's
    buf = np.empty(n * sensing.disc_cell_count(radius, (h, w)), np.int64)
    robots = np.arange(n)
    total = {}
    t0 = time.process_time()
    for xy in path:
        if counts:
            for k, v in sensing.scan_counts(truth, belief, seen, reach, own, count, xy, robots, radius, buf).items():
                total[k] = total.get(k, 0) + v
        else:
            sensing.sense(truth, belief, seen, reach, own, count, *old, xy, robots, radius, buf)
    dt = time.process_time() - t0
    return dt / (len(path) * n), total


def reference(truth: np.ndarray, path: np.ndarray, radius: float) -> float:
    """Seconds per robot per step of full rescans (every disc cell traced)."""
    buf = np.empty(sensing.disc_cell_count(radius), np.int64)
    t0 = time.process_time()
    for xy in path:
        for x, y in xy:
            sensing.traced_cells(truth, x, y, radius, buf)
    return (time.process_time() - t0) / (len(path) * path.shape[1])


def best_time(truth, path, radius, repeats: int) -> float:
    return min(replay(truth, path, radius)[0] for _ in range(repeats))


def report(name: str, truth: np.ndarray, path: np.ndarray, radius: float, repeats: int, bigger) -> None:
    new = hasattr(sensing, "traced_cells")
    replay(truth, path[:2], radius)  # compile or load
    t = best_time(truth, path, radius, repeats)
    disc = int(np.pi * radius * radius)
    print(f"{name}: {truth.shape[0]} x {truth.shape[1]} cells, {path.shape[1]} robots, {len(path)} steps, "
          f"radius {radius:g} cells (disc ~{disc} cells)")
    print(f"  sense        {1e6 * t:9.2f} us per robot per step")
    if new:
        reference(truth, path[:1], radius)
        ref = min(reference(truth, path, radius) for _ in range(max(1, repeats // 2)))
        print(f"  reference    {1e6 * ref:9.2f} us per robot per step (every disc cell traced); "
              f"sense / reference = {t / ref:.4f} ({ref / t:.0f}x faster)")
        _, c = replay(truth, path, radius, counts=True)
        scans = len(path) * path.shape[1]
        print(f"  per scan     visited {c['visited'] / scans:8.1f}  traced {c['traced'] / scans:7.1f}  "
              f"traced but hidden {c['traced_hidden'] / scans:7.1f}  new to the robot "
              f"{(c['traced'] - c['traced_hidden']) / scans:7.1f} cells")
    for shape in bigger:
        big, bpath = embed(truth, path, shape)
        replay(big, bpath[:2], radius)
        tb = t = np.inf
        for _ in range(repeats):  # alternating with the original map
            tb = min(tb, replay(big, bpath, radius)[0])
            t = min(t, replay(truth, path, radius)[0])
        print(f"  embedded in {shape[0]} x {shape[1]}: {1e6 * tb:9.2f} us per robot per step, "
              f"{tb / t:.2f}x the original map's")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", choices=("rooms", "store"), default=["rooms", "store"])
    ap.add_argument("--rooms-steps", type=int, default=400)
    ap.add_argument("--store-steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-embed", action="store_true", help="skip the map-size check")
    args = ap.parse_args(argv)
    print(f"troopers.sensing from {Path(sensing.__file__).parent}; load average {os.getloadavg()[0]:.2f}\n")
    if "rooms" in args.scenes:
        truth, path, radius = record(ROOMS, 3, 3.5, args.rooms_steps)
        h, w = truth.shape
        report("rooms", truth, path, radius, args.repeats, [] if args.no_embed else [(2 * h, 2 * w), (4000, 4000)])
    if "store" in args.scenes:
        if not STORE.exists():
            print(f"store: {STORE} missing, skipped")
        else:
            truth, path, radius = record(str(STORE), 50, 2.5, args.store_steps, starts=(STORE_START,))
            h, w = truth.shape
            report("store", truth, path, radius, max(1, args.repeats // 2), [] if args.no_embed else [(2 * h, 2 * w)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
