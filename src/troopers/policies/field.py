"""``field``: every robot a trooper in the potential field, no leader at all.

The baseline of Renzaglia & Martinelli (SSRR 2010, figures 3-7), after their reference [5]: each
robot is repelled by the other robots and the closest obstacle and attracted by the closest
frontier cell. It spreads a team well but can stall in local minima of the field.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..fields import FieldParams
from ..protocol import Action

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["PotentialField"]

class PotentialField:
    """All robots follow the potential field (equations (1)-(7)); see :class:`FieldParams`."""

    name = "field"

    def __init__(self, **params: float):
        self.params = FieldParams(**params)

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        self._force = np.zeros((view.n_robots, view.dimension))

    def act(self, view: "TeamView") -> Action:
        self._force[:] = 0.0
        view.field_forces(self.params, np.flatnonzero(view.active), self._force)
        return Action(follow=np.zeros(view.n_robots, dtype=bool), force=self._force, damping=self.params.damping,
                      guarded=self.params.guarded_move)
