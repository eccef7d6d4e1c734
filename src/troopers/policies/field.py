"""``field``: every robot a trooper in the potential field, no leader at all.

The baseline of Renzaglia & Martinelli (SSRR 2010, figures 3-7), after their reference [5]: each
robot is repelled by the other robots and the closest obstacle and attracted by the closest
frontier cell. It spreads a team well but can stall in local minima of the field.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..fields import FieldParams, trooper_forces
from ..protocol import Action
from ..team import by_team

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["PotentialField", "field_forces"]

_ALL_SEEN = np.ones((0, 0), dtype=np.bool_)  # read only when the repulsion needs sight
_ALL_SEEN.flags.writeable = False


def field_forces(view: "TeamView", params: FieldParams, troopers: np.ndarray, out: np.ndarray) -> None:
    """Field force on ``troopers``, each from its own sub-team's map (one kernel call per sub-team)."""
    sight = view.sensed_robots() if params.sensed_robots_only else _ALL_SEEN
    for t, members in by_team(view.team, troopers, view.n_teams):
        b = view.belief(t)
        trooper_forces(b.known, *b.frontier_set, view.xy_cells, view.active, members, view.resolution,
                       params.k_att, params.k_rep_rob, params.rho0_rob, params.k_rep_obs, params.rho0_obs,
                       params.f_max, params.f_att_max, sight, params.sensed_robots_only, out)


class PotentialField:
    """All robots follow the potential field (equations (1)-(7)); see :class:`FieldParams`."""

    name = "field"

    def __init__(self, **params: float):
        self.params = FieldParams(**params)

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        self._force = np.zeros((view.n_robots, 2))

    def act(self, view: "TeamView") -> Action:
        self._force[:] = 0.0
        field_forces(view, self.params, np.flatnonzero(view.active), self._force)
        return Action(follow=np.zeros(view.n_robots, dtype=bool), force=self._force, damping=self.params.damping,
                      guarded=self.params.guarded_move)
