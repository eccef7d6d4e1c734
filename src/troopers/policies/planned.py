"""Shared machinery of planned robots: chase the closest frontier along a shortest path.

Used by the ``nearest`` baseline for every robot and by the paper's leaders (Renzaglia &
Martinelli 2010, section III-A). A robot replans only when it has no target, its target stops
being a frontier, or it has reached the end of its path; so a robot never waits on a frontier.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..sim import Simulation

__all__ = ["FrontierChaser"]


class FrontierChaser:
    """Per-robot frontier targets and the decision of when to replan."""

    def __init__(self, n_robots: int):
        self.target = np.full(n_robots, -1, dtype=np.int64)

    def forget(self, robots: np.ndarray) -> None:
        """Drop the targets of ``robots`` (their next update replans)."""
        self.target[robots] = -1

    def update(self, sim: "Simulation", robots: np.ndarray) -> tuple[dict[int, np.ndarray], np.ndarray]:
        """Replan where needed for ``robots``; return new way points and the idle mask."""
        idle = np.zeros(sim.n_robots, dtype=bool)
        paths: dict[int, np.ndarray] = {}
        for i in robots[self._needs_plan(sim, robots)]:
            belief = sim.belief_of(int(i))
            target, wps = sim.planner.plan(belief.known, belief.frontier_index, (sim.xy[i, 0], sim.xy[i, 1]))
            self.target[i] = target
            if target < 0:
                idle[i] = True
                paths[int(i)] = np.empty((0, 2))
            else:
                paths[int(i)] = wps
        return paths, idle

    def _needs_plan(self, sim: "Simulation", robots: np.ndarray) -> np.ndarray:
        tgt = self.target[robots]
        w = sim.grid.shape[1]
        still = np.zeros(len(robots), dtype=bool)
        has = tgt >= 0
        for team in np.unique(sim.team_of[robots[has]]):
            sel = has & (sim.team_of[robots] == team)
            fr = sim.beliefs[team].frontier_index
            still[sel] = fr[tgt[sel] // w, tgt[sel] % w] >= 0
        return ~still | (sim.path_remaining[robots] == 0)
