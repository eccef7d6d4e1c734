"""The 3-D implementations of the built-in ``leader``, ``field``, ``utility`` and ``troopers`` (registered with
``dimension=3``, :mod:`troopers.policies.registry`): the city's field defaults
(:data:`SPACE_FIELD_DEFAULTS`), and the utility's discount with
line of sight through the flight band. Like every strategy they read a
:class:`~troopers.view.TeamView` of the run and return an :class:`~troopers.policies.Action`;
``nearest`` and ``random`` need no 3-D form of their own (their planned MAVs turn their cones at
a target not yet resolved: :class:`~troopers.policies.planned.FrontierChaser`).

``leader``
    Renzaglia & Martinelli (SSRR 2010): roles by the fixed hierarchy of section III-C
    (:func:`troopers.policies.leader.assign_roles` with ``r_lead``, on 3-D positions); leaders
    fly shortest paths to their closest frontier voxel (:mod:`.planning`), troopers follow the
    potential field with 3-D distances (:func:`troopers.fields.trooper_forces`).
``field``
    every MAV a trooper in the field, no leader (the paper's comparison, after its ref. [5]).

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010.
B. Yamauchi, "Frontier-based exploration using multiple robots", Proc. Agents 1998.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..params import FieldParams
from ..policies.field import PotentialField
from ..policies.leader import LeaderTroopers
from ..policies.planned import FrontierChaser
from ..policies.registry import register_strategy
from ..policies.team import CoordinatedLeaders
from ..policies.utility import CoordinatedUtility, UtilityChaser
from .planning import discount3

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["LeaderMAVs", "FieldMAVs", "UtilityMAVs", "CoordinatedMAVs", "STRATEGIES", "R_LEAD_3D",
           "R_COORDINATED_3D", "SPACE_FIELD_DEFAULTS", "space_field_params"]

R_LEAD_3D = 8.0  # m: default leader detection radius in a city (above rho0_rob = 6 m, eq. 8; docs/3d.md)
R_COORDINATED_3D = 12.0  # m: the default of ``troopers`` in a city: twice rho0_rob

#: Field defaults for MAVs in a city (the planar defaults, made for 10 m rooms, scaled up): a
#: repulsion range of 6 m between MAVs and 1 m from obstacles, with the gains scaled by the
#: cube of the length scale so that attraction and repulsion balance at the same fraction of the
#: ranges as in the plane (a force of eq. (2) or (6) scales with the cube of a length).
SPACE_FIELD_DEFAULTS: dict[str, float] = {
    "k_att": 1.0 / 64.0, "k_rep_rob": 64.0, "rho0_rob": 6.0, "k_rep_obs": 4.7, "rho0_obs": 1.0,
}


def space_field_params(**overrides: float) -> FieldParams:
    """:class:`~troopers.params.FieldParams` with the 3-D defaults :data:`SPACE_FIELD_DEFAULTS`,
    overridden by ``overrides`` (validated as in the plane: e.g. ``rho0_obs < rho0_rob``)."""
    return FieldParams(**{**SPACE_FIELD_DEFAULTS, **overrides})


class LeaderMAVs(LeaderTroopers):
    """``leader`` (:class:`~troopers.policies.leader.LeaderTroopers`) in a voxel scene: the
    paper's leaders on planned paths and troopers in the 3-D potential field, with the city's
    defaults.

    Parameters
    ----------
    r_lead
        Leader detection radius [m] (default :data:`R_LEAD_3D`); must exceed ``rho0_rob``
        (eq. 8) and not exceed the communication range (eq. 9).
    **rest
        As in the plane (:class:`~troopers.policies.leader.LeaderTroopers`); the potential
        field's defaults are :data:`SPACE_FIELD_DEFAULTS`.
    """

    field_params = staticmethod(space_field_params)

    def __init__(self, r_lead: float = R_LEAD_3D, **rest: Any):
        super().__init__(r_lead=r_lead, **rest)


class FieldMAVs(PotentialField):
    """``field`` (:class:`~troopers.policies.field.PotentialField`) in a voxel scene: every MAV a
    trooper in the 3-D potential field, with the city's defaults.

    Parameters
    ----------
    **field
        :class:`~troopers.params.FieldParams` (defaults :data:`SPACE_FIELD_DEFAULTS`).
    """

    def __init__(self, **field: float):
        self.params = space_field_params(**field)


class _UtilityChaser3(UtilityChaser):
    def discount(self, view: "TeamView", known: np.ndarray, targets: np.ndarray, utility: np.ndarray, assigned: int,
                 r: float) -> None:
        discount3(known, *view.band, targets, utility, assigned, r)


class UtilityMAVs(CoordinatedUtility):
    """``utility`` (:class:`~troopers.policies.utility.CoordinatedUtility`) in a voxel scene: a
    target's utility falls where the assigned target sees it through known-free band voxels."""

    def chaser(self, view: "TeamView", rng: np.random.Generator) -> FrontierChaser:
        return _UtilityChaser3(view.n_robots, self.beta, int(round(self.target_spacing / view.resolution)), self.paths)


class CoordinatedMAVs(CoordinatedLeaders):
    """``troopers`` (:class:`~troopers.policies.team.CoordinatedLeaders`) in a voxel scene: the 3-D
    leaders and troopers of :class:`LeaderMAVs`, whose leaders share out the frontier by cost and
    discounted utility (:class:`UtilityMAVs`' discount).

    Parameters
    ----------
    r_lead
        Leader detection radius [m] (default :data:`R_COORDINATED_3D`: twice the city's
        ``rho0_rob``, as the planar ``troopers`` takes twice the plane's).
    **rest
        As in the plane.
    """

    field_params = staticmethod(space_field_params)

    def __init__(self, r_lead: float = R_COORDINATED_3D, **rest: Any):
        super().__init__(r_lead=r_lead, **rest)

    def chaser(self, view: "TeamView") -> FrontierChaser:
        return _UtilityChaser3(view.n_robots, self.beta, int(round(self.target_spacing / view.resolution)), self.paths)


#: The 3-D implementations of the built-in strategies: name -> class.
STRATEGIES: dict[str, type] = {"leader": LeaderMAVs, "field": FieldMAVs, "utility": UtilityMAVs,
                               "troopers": CoordinatedMAVs}
for _name, _cls in STRATEGIES.items():
    register_strategy(_name, dimension=3)(_cls)
