"""``field``: every robot a trooper in the potential field, no leader at all.

The baseline of Renzaglia & Martinelli (SSRR 2010, figures 3-7), after their reference [5]: each
robot is repelled by the other robots and the closest obstacle and attracted by the closest
frontier cell. It spreads a team well but can stall in local minima of the field.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..fields import FieldParams, trooper_forces
from .base import Action

if TYPE_CHECKING:
    from ..sim import Simulation

__all__ = ["PotentialField", "field_forces"]


def field_forces(sim: "Simulation", params: FieldParams, troopers: np.ndarray, out: np.ndarray) -> None:
    """Field force on ``troopers``, each from its own sub-team's map (one kernel call per sub-team)."""
    teams = sim.team_of[troopers]
    sight = sim.config.sensor_range if params.sensed_robots_only else np.inf
    for team in np.unique(teams):
        b = sim.beliefs[team]
        trooper_forces(b.known, *b.frontier_set, sim.xy, sim.active, troopers[teams == team], sim.resolution,
                       params.k_att, params.k_rep_rob, params.rho0_rob, params.k_rep_obs, params.rho0_obs,
                       params.f_max, params.f_att_max, sim.truth, sight, out)


class PotentialField:
    """All robots follow the potential field (equations (1)-(7)); see :class:`FieldParams`."""

    name = "field"

    def __init__(self, **params: float):
        self.params = FieldParams(**params)

    def reset(self, sim: "Simulation", rng: np.random.Generator) -> None:
        self._force = np.zeros((sim.n_robots, 2))

    def act(self, sim: "Simulation") -> Action:
        self._force[:] = 0.0
        field_forces(sim, self.params, np.flatnonzero(sim.active), self._force)
        return Action(follow=np.zeros(sim.n_robots, dtype=bool), force=self._force, damping=self.params.damping,
                      guarded=self.params.guarded_move)
