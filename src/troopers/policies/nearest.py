"""``nearest``: every robot drives to its own closest frontier by path length, uncoordinated.

References
----------
B. Yamauchi, "Frontier-based exploration using multiple robots", Proc. Agents 1998.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Action
from .planned import FrontierChaser

if TYPE_CHECKING:
    from ..sim import Simulation

__all__ = ["NearestFrontier"]


class NearestFrontier:
    """Each robot follows a shortest path to its nearest frontier cell, replanning only when its
    target stops being a frontier, it arrives, or it has no path (Yamauchi 1998)."""

    name = "nearest"

    def reset(self, sim: "Simulation", rng: np.random.Generator) -> None:
        self._chaser = FrontierChaser(sim.n_robots)

    def act(self, sim: "Simulation") -> Action:
        follow = sim.active.copy()
        paths, idle = self._chaser.update(sim, np.flatnonzero(follow))
        return Action(follow=follow & ~idle, paths=paths, idle=idle)
