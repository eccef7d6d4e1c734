"""Scale properties: what a step allocates and what per-robot state costs, on a mid-sized map."""

from __future__ import annotations

import tracemalloc

import numpy as np

from troopers.grid import Grid
from troopers.policies import make_policy
from troopers.sim import SimConfig, Simulation
from troopers.team import Deployment


def open_world(size: int) -> Grid:
    occ = np.zeros((size, size), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[size // 3, 10 : size - 10] = True  # a long wall, so that paths bend
    return Grid(occ, 0.05, name=f"open-{size}")


def test_steps_allocate_nothing_the_size_of_the_map():
    """After the first scans, a step of 12 robots allocates far less than one byte per map cell
    (no copy or reduction of a whole map per step)."""
    size = 700
    sim = Simulation(open_world(size), Deployment(((17.0, 5.0),), robots=12, spread=1.0),
                     make_policy("leader"), SimConfig(sensor_range=2.0, t_max=1e6))
    sim.reset(1)
    for _ in range(5):
        sim.step()
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(40):
            sim.step()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak - base < size * size // 8


def test_per_robot_state_is_at_most_a_bit_per_cell():
    size, n = 1000, 40
    sim = Simulation(open_world(size), Deployment(((7.0, 3.0),), robots=n, spread=1.5), make_policy("nearest"))
    sim.reset(0)
    per_robot = sum(a.nbytes for a in (sim._own_bits,)) / n
    assert per_robot <= size * (size + 7) // 8
    assert len(sim.beliefs) == 1  # one map for the one sub-team, not one per robot
    b = sim.beliefs[0]
    assert b.known.nbytes + b.frontier_bits.nbytes <= size * (size + (size + 7) // 8)  # a byte and a bit per cell
    known_cells = int((b.known >= 0).sum())
    assert b.frontier_set[1].nbytes <= 4 * max(9 * known_cells, 4096)  # the list grows with what is known
