"""Exploration strategies for the MAV team: the paper's ``leader`` method and its two baselines.

These are the 3-D implementations of the built-in names ``leader``, ``field`` and ``nearest``
(registered with ``dimension=3``, :mod:`troopers.policies.registry`). Like every strategy they
read a :class:`~troopers.view.TeamView` of the run and return an :class:`~troopers.policies.Action`
for the step; they also steer the MAVs' cones (``face_yaw``, ``face_pitch``, ``hover``):

``leader``
    Renzaglia & Martinelli (SSRR 2010): roles by the fixed hierarchy of section III-C
    (:func:`troopers.policies.leader.assign_roles` with ``r_lead``, on 3-D positions); leaders
    fly shortest paths to their closest frontier voxel (:mod:`.planning`), troopers follow the
    3-D potential field (:mod:`.field`).
``field``
    every MAV a trooper in the field, no leader (the paper's comparison, after its ref. [5]).
``nearest``
    every MAV flies its own shortest path to its own closest frontier voxel, uncoordinated (the
    classic greedy baseline, Yamauchi 1998).

A planned MAV keeps its target until the target stops being a frontier or its path ends. When it
arrives and the target is still a frontier (the cone looked elsewhere), it turns on the spot to
face each unknown face neighbour of the target in turn (yaw and pitch; a hovering MAV may tilt
its sensor straight up or down) until the target is resolved, and otherwise replans; a target still a frontier after that is passed over by that MAV's later
searches, so no MAV waits on a frontier forever.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010.
B. Yamauchi, "Frontier-based exploration using multiple robots", Proc. Agents 1998.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ScenarioError
from ..params import FieldParams
from ..policies.base import LEADER, TROOPER, Action
from ..policies.leader import assign_roles
from ..policies.registry import register_strategy
from ..team import by_team
from .field import space_field_params, trooper_forces3

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["LeaderMAVs", "FieldMAVs", "NearestMAVs", "STRATEGIES", "R_LEAD_3D"]

R_LEAD_3D = 8.0  # m: default leader detection radius in a city (above rho0_rob = 6 m, eq. 8; docs/3d.md)
_FACED = math.radians(2.0)  # a heading within this of the direction to face has turned


def _unknown_directions(known: np.ndarray, v: int) -> list[tuple[float, float]]:
    """Yaw and pitch [rad] from the centre of voxel ``v`` towards each of its unknown face
    neighbours (the yaw NaN for one straight above or below)."""
    nz, ny, nx = known.shape
    z, rem = divmod(int(v), nx * ny)
    y, x = divmod(rem, nx)
    out = []
    for dx, dy, dz in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)):
        i, j, k = x + dx, y + dy, z + dz
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz and known[k, j, i] < 0:
            out.append((math.atan2(dy, dx) if dz == 0 else math.nan, 0.5 * math.pi * dz))
    return out


class _Chaser:
    """Targets, routes and replanning of planned MAVs (the leaders, or every ``nearest`` MAV)."""

    def __init__(self, n: int):
        self.target = np.full(n, -1, dtype=np.int64)
        self.facing = np.full((n, 2), math.nan)  # the yaw and pitch a MAV turns to at its reached target
        self.faced = np.zeros(n, dtype=np.int64)  # unknown neighbours of the reached target faced so far
        self.skip: list[set[int]] = [set() for _ in range(n)]

    def forget(self, robots: np.ndarray) -> None:
        self.target[robots] = -1
        self.facing[robots] = math.nan
        self.faced[robots] = 0

    def update(self, view: "TeamView", robots: np.ndarray, face_yaw: np.ndarray, face_pitch: np.ndarray
               ) -> tuple[dict[int, Any], np.ndarray, np.ndarray]:
        """New routes for ``robots`` where needed; returns the routes, the idle mask (no reachable
        frontier) and the mask of MAVs turning on the spot (their headings to face written into
        ``face_yaw``, ``face_pitch``)."""
        n = view.n_robots
        idle = np.zeros(n, dtype=bool)
        turning = np.zeros(n, dtype=bool)
        paths: dict[int, Any] = {}
        remaining, yaw, pitch = view.path_remaining, view.yaw, view.pitch
        for i in robots.tolist():
            belief = view.belief_of(i)
            t = int(self.target[i])
            still = t >= 0 and bool(belief.frontier_at(t))
            if still and remaining[i] > 0:
                continue  # on its way
            if still:  # arrived, the target still a frontier: face its unknown neighbours in turn
                if math.isnan(self.facing[i, 1]):
                    where = _unknown_directions(belief.known, t)
                    if where and self.faced[i] < 6:
                        to_yaw, to_pitch = where[self.faced[i] % len(where)]
                        self.facing[i] = (yaw[i] if math.isnan(to_yaw) else to_yaw), to_pitch
                if not math.isnan(self.facing[i, 1]):
                    dy = abs((yaw[i] - self.facing[i, 0] + math.pi) % (2 * math.pi) - math.pi)
                    if max(dy, abs(pitch[i] - self.facing[i, 1])) > _FACED:
                        face_yaw[i], face_pitch[i] = self.facing[i]
                        turning[i] = True
                        continue
                    self.facing[i] = math.nan  # turned: sensed this way; the next unknown neighbour, if any
                    self.faced[i] += 1
                    turning[i] = True
                    continue
                self.skip[i].add(t)  # faced every unknown neighbour: pass the target over
            self.facing[i] = math.nan
            self.faced[i] = 0
            skip = np.fromiter(self.skip[i], dtype=np.int64, count=len(self.skip[i])) if self.skip[i] else None
            route = view.planning.closest_frontier(i, skip=skip)
            if route is None:
                self.target[i] = -1
                idle[i] = True
                paths[i] = np.empty((0, 3))
            else:
                self.target[i] = route.target
                paths[i] = route
        return paths, idle, turning


def _field(view: "TeamView", params: FieldParams, troopers: np.ndarray, out: np.ndarray) -> None:
    """Field force on ``troopers``, each from its own sub-team's belief (one kernel call per sub-team)."""
    k_lo, k_hi = view.band
    for t, members in by_team(view.team, troopers, view.n_teams):
        b = view.belief(t)
        trooper_forces3(b.known, k_lo, k_hi, *b.frontier_set, view.xy_cells, view.active, members,
                        view.resolution, params.k_att, params.k_rep_rob, params.rho0_rob, params.k_rep_obs,
                        params.rho0_obs, params.f_max, params.f_att_max, out)


def _team_idle(view: "TeamView", planned: np.ndarray, idle: np.ndarray) -> np.ndarray:
    """Every active MAV of a sub-team whose planned MAVs all found no reachable frontier."""
    out = np.zeros(view.n_robots, dtype=bool)
    for t, mine in by_team(view.team, planned, view.n_teams):
        if idle[mine].all():
            out |= (view.team == t) & view.active
    return out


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
        self._chaser = _Chaser(n)
        self._force = np.zeros((n, 3))
        self.roles = np.zeros(n, dtype=np.int64)

    def act(self, view: "TeamView") -> Action:
        n, active = view.n_robots, view.active
        roles = assign_roles(view.xy, active, view.team, self.roles, self.r_lead, not self.single_leader)
        self._chaser.forget(np.flatnonzero(roles != self.roles))
        self.roles = roles
        leaders = np.flatnonzero((roles == LEADER) & active)
        face, face_pitch = np.full(n, math.nan), np.full(n, math.nan)
        paths, idle, turning = self._chaser.update(view, leaders, face, face_pitch)
        troopers = np.flatnonzero((roles == TROOPER) & active)
        self._force[:] = 0.0
        _field(view, self.params, troopers, self._force)
        return Action(follow=(roles == LEADER) & active & ~idle & ~turning, force=self._force, paths=paths,
                      idle=_team_idle(view, leaders, idle), roles=roles.copy(), damping=self.params.damping,
                      guarded=self.params.guarded_move, face_yaw=face, face_pitch=face_pitch, hover=turning | idle)


class FieldMAVs:
    """Every MAV a trooper in the 3-D potential field, no leader (:mod:`.field`).

    Parameters
    ----------
    **field
        :class:`~troopers.params.FieldParams` (defaults :data:`~troopers.space.field.SPACE_FIELD_DEFAULTS`).
    """

    name = "field"

    def __init__(self, **field: float):
        self.params = space_field_params(**field)

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        self._force = np.zeros((view.n_robots, 3))

    def act(self, view: "TeamView") -> Action:
        self._force[:] = 0.0
        _field(view, self.params, np.flatnonzero(view.active), self._force)
        return Action(follow=np.zeros(view.n_robots, dtype=bool), force=self._force, damping=self.params.damping,
                      guarded=self.params.guarded_move)


class NearestMAVs:
    """Every MAV flies a shortest path to its own closest frontier voxel (Yamauchi 1998), replanning
    only when its target stops being a frontier, it arrives, or it has no path."""

    name = "nearest"

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        self._chaser = _Chaser(view.n_robots)

    def act(self, view: "TeamView") -> Action:
        active = view.active
        robots = np.flatnonzero(active)
        face, face_pitch = np.full(view.n_robots, math.nan), np.full(view.n_robots, math.nan)
        paths, idle, turning = self._chaser.update(view, robots, face, face_pitch)
        return Action(follow=active & ~idle & ~turning, paths=paths, idle=_team_idle(view, robots, idle),
                      face_yaw=face, face_pitch=face_pitch, hover=turning | idle)


#: The 3-D implementations of the built-in strategies: name -> class.
STRATEGIES: dict[str, type] = {"leader": LeaderMAVs, "field": FieldMAVs, "nearest": NearestMAVs}
for _name, _cls in STRATEGIES.items():
    register_strategy(_name, dimension=3)(_cls)
