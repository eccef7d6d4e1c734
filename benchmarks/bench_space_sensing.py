"""Milliseconds per step of the 3-D cone sensor and the voxel frontier, for 10 MAVs on cities of
400 x 400 x 60 and 800 x 800 x 60 voxels (0.5 m), and on the 400 city tiled 2 x 2 (so the walk
sees the same streets in a scene four times larger), against a full-recompute reference.

Each MAV flies a seeded random walk through the flyable voxels (0.1 m a step, the yaw along its
velocity, the pitch wandering in [-0.3, 0.3] rad) and scans with a 10 m range and a frustum of
45 x 30 degrees half-widths. A step of the incremental code is :func:`~troopers.space.sensing.sense3d`
for the team plus :meth:`~troopers.belief.BeliefMap.mark_changed`; a step of the reference
traces every voxel of each cone box (:func:`~troopers.space.sensing.traced_voxels3d`, nothing
remembered) and recomputes the whole frontier (:func:`~troopers.belief.frontier_mask`).
The two run in the same process on the same poses; the first steps (compilation) are not timed,
and the arrays are written once before the steps (no first page faults in the timings).

    python benchmarks/bench_space_sensing.py [--steps 300] [--ref-steps 20]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from troopers.belief import BeliefMap, frontier_mask
from troopers.space import VoxelWorld, city, deploy3d, reachable_flyable
from troopers.space.sensing import own_bits3d, scan_capacity, sense3d, traced_voxels3d

RANGE_M = 10.0
H_HALF = math.radians(45)
V_HALF = math.radians(30)
N = 10


def poses(world, steps: int, seed: int):
    """Random-walk poses ``(pos [voxels], yaw, pitch)`` per step."""
    rng = np.random.default_rng(seed)
    pos = world.to_cell_coords(deploy3d(world, N, rng))
    yaw = rng.uniform(0, 2 * math.pi, N)
    climb = np.zeros(N)
    step = 0.1 / world.resolution
    fly = world.flyable
    out = []
    for _ in range(steps):
        yaw += rng.normal(0, 0.15, N)
        climb = np.clip(climb + rng.normal(0, 0.05, N), -0.3, 0.3)
        for r in range(N):
            for _ in range(8):
                d = np.array([math.cos(yaw[r]), math.sin(yaw[r]), math.sin(climb[r])]) * step
                q = pos[r] + d
                i, j, k = np.floor(q).astype(int)
                if world.inside(i, j, k) and fly[k, j, i]:
                    pos[r] = q
                    break
                yaw[r] += rng.uniform(1, 3)
                climb[r] = -climb[r]
        out.append((pos.copy(), yaw.copy(), climb.copy()))
    return out


def run(world, walk, reference: bool):
    truth = world.truth
    shape = world.shape
    radius = RANGE_M / world.resolution
    belief = BeliefMap.for_world(world)
    seen = np.zeros(shape, np.uint8)
    start = np.floor(walk[0][0]).astype(np.int64)
    reach = reachable_flyable(world, start)
    own = own_bits3d(N, shape)
    count = np.zeros(N, np.int64)
    buf = np.empty(N * scan_capacity(radius, shape), np.int64)
    robots = np.arange(N)
    seen[...] = 0  # touch the pages now: the steps then time the scans, not the first page faults
    own[...] = 0
    times = []
    sense_times = []
    flat_known = belief.known.reshape(-1)
    flat_truth = truth.reshape(-1)
    for s, (pos, yaw, pitch) in enumerate(walk):
        t0 = time.perf_counter()
        if reference:
            for r in range(N):
                n = traced_voxels3d(truth, pos[r, 0], pos[r, 1], pos[r, 2], yaw[r], pitch[r], radius, H_HALF, V_HALF,
                                    buf)
                cells = buf[:n]
                new = cells[flat_known[cells] < 0]
                flat_known[new] = flat_truth[new]
            t1 = time.perf_counter()
            frontier = frontier_mask(belief.known, belief.band)
            n_frontier = int(frontier.sum())
        else:
            n, _, _ = sense3d(truth, belief.known, seen, reach, own, count, pos, yaw, pitch, robots, radius, H_HALF,
                              V_HALF, buf)
            t1 = time.perf_counter()
            belief.mark_changed(buf, n)
            n_frontier = belief.n_frontier
        times.append(time.perf_counter() - t0)
        sense_times.append(t1 - t0)
    return np.array(times), np.array(sense_times), int((belief.known >= 0).sum()), n_frontier


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--ref-steps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    warm = 3
    rows = []
    small = None
    for n in (400, 800, "tiled"):
        t0 = time.perf_counter()
        if n == "tiled":  # the 400 city four times: the same streets around the start, 4 x the voxels
            world = VoxelWorld(np.ascontiguousarray(np.tile(small.occupied, (1, 2, 2))), small.resolution,
                               "tiled", floor=small.floor, ceiling=small.ceiling)
        else:
            world = city(args.seed, nx=n, ny=n, nz=60)
        small = world if small is None else small
        t_city = time.perf_counter() - t0
        walk = poses(world, args.steps + warm, args.seed)
        inc, inc_s, known, fr = run(world, walk, False)
        ref, ref_s, known_ref, fr_ref = run(world, walk[: args.ref_steps + warm], True)
        _, _, known_same, fr_same = run(world, walk[: args.ref_steps + warm], False)
        assert (known_same, fr_same) == (known_ref, fr_ref), "incremental and reference disagree"
        rows.append((n, t_city, np.median(inc[warm:]) * 1e3, np.mean(inc[warm:]) * 1e3, np.mean(inc_s[warm:]) * 1e3,
                     np.mean(ref[warm:]) * 1e3, np.mean(ref_s[warm:]) * 1e3, known, fr))
    print(f"10 MAVs, range {RANGE_M:g} m, half-widths 45 x 30 deg, {args.steps} steps "
          f"(reference: {args.ref_steps}), voxels 0.5 m")
    print("step = sense + frontier update; 'sense' columns: the sensor alone; ref: full recompute")
    print(f"{'scene':>13} {'city s':>7} {'median ms':>10} {'mean ms':>8} {'sense ms':>9} {'ref ms':>8} "
          f"{'ref sense':>10} {'ref/inc':>8} {'known':>7} {'frontier':>9}")
    for n, tc, med, mean, sen, ref, ref_s, known, fr in rows:
        label = "400 tiled 2x2" if n == "tiled" else f"{n}x{n}x60"
        print(f"{label:>13} {tc:7.2f} {med:10.3f} {mean:8.3f} {sen:9.3f} {ref:8.1f} {ref_s:10.2f} "
              f"{ref / mean:8.0f} {known:7d} {fr:9d}")
    print(f"median step, 800 / 400: {rows[1][2] / rows[0][2]:.2f}; 400 tiled 2x2 / 400: {rows[2][2] / rows[0][2]:.2f} "
          "(the means are noisier: the steps that trace most cost up to about 2 ms, and other jobs interfere)")
    print(f"load average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
