"""Per-step cost of the 3-D MAV loop on seeded cities, against a full-recompute reference.

Run::

    python benchmarks/bench_city.py                      # 400x400x60 and 800x800x60, 300 steps each
    python benchmarks/bench_city.py --steps 100 --ref-steps 30
    python benchmarks/bench_city.py --sizes 400 --no-reference
    python benchmarks/bench_city.py --tiled                 # also the 400 city tiled 2 x 2

What is measured
----------------
For each city size (``--sizes``: voxels along x and y; 60 layers of 0.5 m; the 800 city is four
times the 400 one's volume, built by the same generator :func:`troopers.space.city` with the
same parameters, so the same density of streets and buildings) a team of ``--robots`` MAVs
(default 10) running the paper's ``leader`` strategy starts at the city's default start (a
street crossing at the corner), and each ``sim.step()`` (decide -> move -> turn -> sense ->
share -> measure) is timed with ``time.perf_counter`` for ``--steps`` steps (``reset``, which
labels the reachable volume of the whole scene once, is not timed). The sensor is a 90 x 60
degree cone of ``--sensor-range`` metres (default 10 m), dt 0.1 s. Numba compilation is excluded
by a warm-up episode on a small city first.

The reference (``FullRecomputeSimulation``, in the same process) does each step's work the
naive way: every MAV's cone is rescanned whole, nothing remembered between steps
(``troopers.space.sensing.traced_voxels3d``), the frontier is recomputed from the whole belief
(``BeliefMap.rebuild_frontiers``, i.e. ``frontier_mask`` over the scene), and every search of the
planner starts on fresh buffers of the scene's size, filled before use. Its beliefs, and so its
trajectories, are those of the real loop (checked at the end of each pair of runs), so the two
columns time the same work.

With ``--tiled`` a third scene is the base city tiled 2 x 2 (800 x 800 x 60): the team starts
in the same corner of the same streets, so until it reaches the first tile's far side (100 m
away, beyond 300 steps) it does exactly the base city's work, and only the arrays' size differs.

``ms/step`` is the mean over the timed steps; ``4x / 1x`` divides the large city's figure by the
base city's (the target: at most 1.5 for the real loop, whose cost follows what the MAVs sense,
not the scene).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from troopers.params import SimConfig
from troopers.space import VoxelWorld, city
from troopers.space.planning import Planner3D
from troopers.space.sensing import scan_capacity, traced_voxels3d
from troopers.space.sim import SpaceSimulation


class _FreshPlanner:
    """A planner that starts every search on new buffers of the scene's size, filled first."""

    def __init__(self, shape: tuple[int, int, int], resolution: float):
        self.shape = shape
        self.resolution = resolution

    def _new(self) -> Planner3D:
        p = Planner3D(self.shape, self.resolution)
        p.dist.fill(np.inf)
        p.parent.fill(255)  # (no parent)
        return p

    def closest_frontier(self, *args, **kwargs):
        return self._new().closest_frontier(*args, **kwargs)

    def any_reachable_frontier(self, *args, **kwargs):
        return self._new().any_reachable_frontier(*args, **kwargs)


class FullRecomputeSimulation(SpaceSimulation):
    """The same loop with each step's sensing, frontier and searches recomputed from scratch."""

    def reset(self, seed: int = 0) -> None:
        self.planner = _FreshPlanner(self.world.shape, self.world.resolution)  # type: ignore[assignment]
        self._scan = np.empty(scan_capacity(self.sensor_cells, self.world.shape), dtype=np.int64)
        super().reset(seed)

    def _sense(self) -> int:
        truth = self.truth.reshape(-1)
        seen = self._seen.reshape(-1)
        reach = self._reach.reshape(-1)
        total = 0
        for team, belief in enumerate(self.beliefs):
            known = belief.known.reshape(-1)
            for r in self._members[team]:
                n = traced_voxels3d(self.truth, *self.pos[r], self.yaw[r], self.pitch[r], self.sensor_cells,
                                    self.sensor.h_half, self.sensor.v_half, self._scan)
                f = self._scan[:n]
                new = f[known[f] < 0]
                known[new] = truth[new]
                fresh = f[seen[f] == 0]
                seen[fresh] = 1
                self.n_seen += len(fresh)
                self.n_explored += int(reach[fresh].sum())
                total += len(new)
            belief.rebuild_frontiers()  # the whole scene's frontier
        return total


def _timed(sim: SpaceSimulation, seed: int, steps: int) -> np.ndarray:
    sim.reset(seed)
    out = []
    for _ in range(steps):
        t0 = time.perf_counter()
        done = sim.step()
        out.append(time.perf_counter() - t0)
        if done:
            break
    return np.array(out) * 1e3


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="400,800", help="city sizes along x and y, in voxels (comma-separated)")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--ref-steps", type=int, default=None, help="steps of the reference (default: --steps)")
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1, help="the city's seed (the run's seed is 0)")
    ap.add_argument("--sensor-range", type=float, default=10.0)
    ap.add_argument("--strategy", default="leader")
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--tiled", action="store_true", help="also the first size's city tiled 2 x 2")
    a = ap.parse_args(argv)
    cfg = SimConfig(sensor_range=a.sensor_range, dt=0.1, t_max=10_000.0, stall_time=10.0)
    warm = city(a.seed, nx=64, ny=64, nz=20)
    for cls in (SpaceSimulation, FullRecomputeSimulation):
        _timed(cls(warm, 3, a.strategy, cfg, sensor=(90, 60)), 0, 20)
    rows = []
    sizes = [int(s) for s in a.sizes.split(",")]
    scenes = [(f"{size}x{size}x60", lambda size=size: city(a.seed, nx=size, ny=size, nz=60)) for size in sizes]
    if a.tiled:
        def tiled() -> VoxelWorld:
            w = city(a.seed, nx=sizes[0], ny=sizes[0], nz=60)
            return VoxelWorld(np.tile(w.occupied, (1, 2, 2)), w.resolution, w.name + "-2x2", w.floor, w.ceiling)
        scenes.append((f"{sizes[0]} tiled 2x2", tiled))
    for label, make in scenes:
        world = make()
        sim = SpaceSimulation(world, a.robots, a.strategy, cfg, sensor=(90, 60))
        real = _timed(sim, 0, a.steps)
        row = {"city": label, "voxels": world.occupied.size, "steps": len(real),
               "real": real.mean(), "real_p90": np.percentile(real, 90), "explored_m3": sim.n_explored * 0.125,
               "ref": None}
        if not a.no_reference:
            ref_sim = FullRecomputeSimulation(world, a.robots, a.strategy, cfg, sensor=(90, 60))
            ref = _timed(ref_sim, 0, a.ref_steps or a.steps)
            row["ref"] = ref.mean()
            row["real_same"] = real[: len(ref)].mean()
            if len(ref) == len(real):
                row["same_run"] = bool(np.array_equal(ref_sim.pos, sim.pos))
        rows.append(row)
        del sim
    print(f"{a.robots} MAVs, {a.strategy}, sensor {a.sensor_range:g} m cone 90x60 deg, dt 0.1 s")
    print(f"{'city':>14} {'voxels':>11} {'steps':>5} {'real ms/step':>12} {'p90':>7} {'ref ms/step':>11} "
          f"{'ref/real':>8} {'explored m3':>11} {'same run':>8}")
    for r in rows:
        ref = f"{r['ref']:11.1f}" if r["ref"] is not None else f"{'-':>11}"
        ratio = f"{r['ref'] / r['real_same']:8.1f}" if r["ref"] is not None else f"{'-':>8}"
        print(f"{r['city']:>14} {r['voxels']:>11} {r['steps']:>5} {r['real']:12.2f} {r['real_p90']:7.2f} {ref} {ratio} "
              f"{r['explored_m3']:11.0f} {str(r.get('same_run', '-')):>8}")
    for big in rows[1:]:
        base = rows[0]
        print(f"{big['city']} / {base['city']}: real {big['real'] / base['real']:.2f}x"
              + (f", reference {big['ref'] / base['ref']:.2f}x" if base["ref"] and big["ref"] else ""))
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
