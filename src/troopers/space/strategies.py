"""The 3-D implementations of the built-in ``leader``, ``field``, ``utility`` and ``troopers`` (registered with
``dimension=3``, :mod:`troopers.policies.registry`): the city's field defaults
(:data:`~troopers.space.field.SPACE_FIELD_DEFAULTS`) and kernel, and the utility's discount with
line of sight through the flight band. Like every strategy they read a
:class:`~troopers.view.TeamView` of the run and return an :class:`~troopers.policies.Action`;
``nearest`` and ``random`` need no 3-D form of their own (their planned MAVs turn their cones at
a target not yet resolved: :class:`~troopers.policies.planned.FrontierChaser`).

``leader``
    Renzaglia & Martinelli (SSRR 2010): roles by the fixed hierarchy of section III-C
    (:func:`troopers.policies.leader.assign_roles` with ``r_lead``, on 3-D positions); leaders
    fly shortest paths to their closest frontier voxel (:mod:`.planning`), troopers follow the
    3-D potential field (:mod:`.field`).
``field``
    every MAV a trooper in the field, no leader (the paper's comparison, after its ref. [5]).

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010.
B. Yamauchi, "Frontier-based exploration using multiple robots", Proc. Agents 1998.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ScenarioError
from ..policies.field import PotentialField
from ..policies.leader import assign_roles, team_idle
from ..policies.planned import FrontierChaser
from ..policies.random_frontier import check_spacing
from ..policies.registry import register_strategy
from ..policies.utility import CoordinatedUtility, UtilityChaser, check_beta
from ..protocol import LEADER, TROOPER, Action
from .field import space_field_params
from .planning import discount3

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["LeaderMAVs", "FieldMAVs", "UtilityMAVs", "CoordinatedMAVs", "STRATEGIES", "R_LEAD_3D",
           "R_COORDINATED_3D"]

R_LEAD_3D = 8.0  # m: default leader detection radius in a city (above rho0_rob = 6 m, eq. 8; docs/3d.md)
R_COORDINATED_3D = 12.0  # m: the default of ``troopers`` in a city: twice rho0_rob


class LeaderMAVs:
    """The paper's strategy in 3-D: leaders on planned paths, troopers in the potential field.

    Parameters
    ----------
    r_lead
        Leader detection radius [m] (default :data:`R_LEAD_3D`); must exceed ``rho0_rob``
        (eq. 8) and not exceed the communication range (eq. 9).
    single_leader
        Turn local leaders off: the highest-ranked active MAV is the only leader.
    **field
        The potential field's parameters (:class:`~troopers.params.FieldParams`; the defaults
        are :data:`~troopers.space.field.SPACE_FIELD_DEFAULTS`).
    """

    name = "leader"

    def __init__(self, r_lead: float = R_LEAD_3D, single_leader: bool = False, **field: float):
        self.params = space_field_params(**field)
        if not (isinstance(r_lead, (int, float)) and not isinstance(r_lead, bool) and math.isfinite(r_lead)
                and r_lead > 0):
            raise ScenarioError(f"r_lead = {r_lead!r}: must be a finite number > 0 (metres)")
        if r_lead <= self.params.rho0_rob:
            raise ScenarioError(f"r_lead = {r_lead} m must exceed rho0_rob = {self.params.rho0_rob} m "
                                "(the paper's condition (8))")
        if not isinstance(single_leader, bool):
            raise ScenarioError(f"single_leader = {single_leader!r}: must be true or false")
        self.r_lead = float(r_lead)
        self.single_leader = single_leader

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        if self.r_lead > view.comm_range:
            raise ScenarioError(f"r_lead = {self.r_lead} m exceeds comm_range = {view.comm_range} m "
                                "(the paper's condition (9): R_com >= r_lead)")
        n = view.n_robots
        self._chaser = FrontierChaser(n)
        self._force = np.zeros((n, 3))
        self.roles = np.zeros(n, dtype=np.int64)

    def act(self, view: "TeamView") -> Action:
        active = view.active
        roles = assign_roles(view.xy, active, view.radio_team, self.roles, self.r_lead, not self.single_leader)
        self._chaser.forget(np.flatnonzero(roles != self.roles))
        self.roles = roles
        leaders = np.flatnonzero((roles == LEADER) & active)
        chaser = self._chaser
        paths, idle = chaser.update(view, leaders)
        troopers = np.flatnonzero((roles == TROOPER) & active)
        self._force[:] = 0.0
        view.field_forces(self.params, troopers, self._force)
        return Action(follow=(roles == LEADER) & active & ~idle & ~chaser.turning, force=self._force, paths=paths,
                      idle=team_idle(view, leaders, idle), roles=roles.copy(), damping=self.params.damping,
                      guarded=self.params.guarded_move, **chaser.heading(view, idle))


class FieldMAVs(PotentialField):
    """``field`` (:class:`~troopers.policies.field.PotentialField`) in a voxel scene: every MAV a
    trooper in the 3-D potential field, with the city's defaults.

    Parameters
    ----------
    **field
        :class:`~troopers.params.FieldParams` (defaults :data:`~troopers.space.field.SPACE_FIELD_DEFAULTS`).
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


class CoordinatedMAVs(LeaderMAVs):
    """``troopers`` (:class:`~troopers.policies.team.CoordinatedLeaders`) in a voxel scene: the 3-D
    leaders and troopers of :class:`LeaderMAVs`, whose leaders share out the frontier by cost and
    discounted utility (:class:`UtilityMAVs`' discount).

    Parameters
    ----------
    r_lead
        Leader detection radius [m] (default :data:`R_COORDINATED_3D`: twice the city's
        ``rho0_rob``, as the planar ``troopers`` takes twice the plane's).
    beta, target_spacing
        The assignment's weight of path length [1/m] and the size [m] of a piece of frontier.
    single_leader, **field
        As :class:`LeaderMAVs`.
    """

    name = "troopers"

    def __init__(self, r_lead: float = R_COORDINATED_3D, beta: float = 0.2, target_spacing: float = 1.0,
                 single_leader: bool = False, **field: float):
        super().__init__(r_lead=r_lead, single_leader=single_leader, **field)
        self.beta = check_beta(beta)
        self.target_spacing = check_spacing(target_spacing)

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        super().reset(view, rng)
        self._chaser = _UtilityChaser3(view.n_robots, self.beta, int(round(self.target_spacing / view.resolution)))


#: The 3-D implementations of the built-in strategies: name -> class.
STRATEGIES: dict[str, type] = {"leader": LeaderMAVs, "field": FieldMAVs, "utility": UtilityMAVs,
                               "troopers": CoordinatedMAVs}
for _name, _cls in STRATEGIES.items():
    register_strategy(_name, dimension=3)(_cls)
