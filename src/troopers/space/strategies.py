"""Exploration strategies for the MAV team: the paper's ``leader`` method and its two baselines.

A strategy reads the running :class:`~troopers.space.sim.SpaceSimulation` (positions, beliefs,
sub-teams, the planner; it changes none of them) and returns an :class:`Action3` for the step:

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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..errors import ScenarioError
from ..params import FieldParams
from ..policies.leader import assign_roles
from ..team import by_team
from .field import space_field_params, trooper_forces3

if TYPE_CHECKING:
    from .sim import SpaceSimulation

__all__ = ["Action3", "SpaceStrategy", "LeaderMAVs", "FieldMAVs", "NearestMAVs", "STRATEGIES", "make_strategy",
           "R_LEAD_3D", "LEADER", "TROOPER"]

TROOPER = 0
LEADER = 1
R_LEAD_3D = 8.0  # m: default leader detection radius in a city (above rho0_rob = 6 m, eq. 8; docs/3d.md)
_FACED = math.radians(2.0)  # a heading within this of the direction to face has turned


@dataclass
class Action3:
    """What the MAV team does in one step.

    Attributes
    ----------
    follow
        ``bool (n,)``: MAVs that fly along their way points this step.
    force
        ``float (n, 3)`` [m/s^2] on each MAV not in ``follow``, or None (they hover in place).
    paths
        New way points ``(k, 3)`` in voxel coordinates replacing a MAV's current ones (empty: stop).
    idle
        ``bool (n,)``: MAVs whose sub-team found no reachable frontier; when all active MAVs are
        idle the simulator checks by its own search whether one is left.
    roles
        ``int (n,)`` of :data:`LEADER` / :data:`TROOPER`, or None.
    damping
        ``nu`` [1/s] of the force-driven MAVs.
    guarded
        Whether the force-driven MAVs stop short of voxels not known free.
    face_yaw, face_pitch
        ``float (n,)`` [rad]: a heading to turn to (NaN: the direction of flight, and a level
        pitch), or None. A MAV hovering may tilt its sensor up to straight up or down.
    hover
        ``bool (n,)``: MAVs that hold their position this step (turning on the spot, or idle
        leaders), whatever ``force`` says; None: none.
    """

    follow: np.ndarray
    force: np.ndarray | None = None
    paths: dict[int, np.ndarray] = field(default_factory=dict)
    idle: np.ndarray | None = None
    roles: np.ndarray | None = None
    damping: float = 0.0
    guarded: bool = True
    face_yaw: np.ndarray | None = None
    face_pitch: np.ndarray | None = None
    hover: np.ndarray | None = None


class SpaceStrategy(Protocol):
    """A MAV exploration strategy."""

    name: str

    def reset(self, sim: "SpaceSimulation", rng: np.random.Generator) -> None:
        """Prepare for a new episode (called after the first scan)."""

    def act(self, sim: "SpaceSimulation") -> Action3:
        """Decide the team's motion for the next step."""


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

    def update(self, sim: "SpaceSimulation", robots: np.ndarray, face_yaw: np.ndarray, face_pitch: np.ndarray
               ) -> tuple[dict[int, np.ndarray], np.ndarray, np.ndarray]:
        """New routes for ``robots`` where needed; returns the routes, the idle mask (no reachable
        frontier) and the mask of MAVs turning on the spot (their headings to face written into
        ``face_yaw``, ``face_pitch``)."""
        n = sim.n_robots
        idle = np.zeros(n, dtype=bool)
        turning = np.zeros(n, dtype=bool)
        paths: dict[int, np.ndarray] = {}
        remaining = sim.path_remaining
        for i in robots.tolist():
            belief = sim.belief_of(i)
            t = int(self.target[i])
            still = t >= 0 and sim.is_frontier(belief, t)
            if still and remaining[i] > 0:
                continue  # on its way
            if still:  # arrived, the target still a frontier: face its unknown neighbours in turn
                if math.isnan(self.facing[i, 1]):
                    where = _unknown_directions(belief.known, t)
                    if where and self.faced[i] < 6:
                        yaw, pitch = where[self.faced[i] % len(where)]
                        self.facing[i] = (sim.yaw[i] if math.isnan(yaw) else yaw), pitch
                if not math.isnan(self.facing[i, 1]):
                    dy = abs((sim.yaw[i] - self.facing[i, 0] + math.pi) % (2 * math.pi) - math.pi)
                    if max(dy, abs(sim.pitch[i] - self.facing[i, 1])) > _FACED:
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
            route = sim.planner.closest_frontier(belief.known, sim.band, sim.pos[i], skip)
            if route is None:
                self.target[i] = -1
                idle[i] = True
                paths[i] = np.empty((0, 3))
            else:
                self.target[i] = route.target
                paths[i] = route.waypoints
        return paths, idle, turning


def _field(sim: "SpaceSimulation", params: FieldParams, troopers: np.ndarray, out: np.ndarray) -> None:
    """Field force on ``troopers``, each from its own sub-team's belief (one kernel call per sub-team)."""
    k_lo, k_hi = sim.band
    for t, members in by_team(sim.team_of, troopers, len(sim.beliefs)):
        b = sim.beliefs[t]
        idx = sim.frontier_index(t)
        trooper_forces3(b.known, k_lo, k_hi, idx.items, idx.n, idx.starts, idx.bshape, sim.pos, sim.active, members,
                        sim.resolution, params.k_att, params.k_rep_rob, params.rho0_rob, params.k_rep_obs,
                        params.rho0_obs, params.f_max, params.f_att_max, out)


def _team_idle(sim: "SpaceSimulation", planned: np.ndarray, idle: np.ndarray) -> np.ndarray:
    """Every active MAV of a sub-team whose planned MAVs all found no reachable frontier."""
    out = np.zeros(sim.n_robots, dtype=bool)
    for t, mine in by_team(sim.team_of, planned, len(sim.beliefs)):
        if idle[mine].all():
            out |= (sim.team_of == t) & sim.active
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

    def reset(self, sim: "SpaceSimulation", rng: np.random.Generator) -> None:
        if self.r_lead > sim.config.comm_range:
            raise ScenarioError(f"r_lead = {self.r_lead} m exceeds comm_range = {sim.config.comm_range} m "
                                "(the paper's condition (9): R_com >= r_lead)")
        n = sim.n_robots
        self._chaser = _Chaser(n)
        self._force = np.zeros((n, 3))
        self.roles = np.zeros(n, dtype=np.int64)

    def act(self, sim: "SpaceSimulation") -> Action3:
        n = sim.n_robots
        roles = assign_roles(sim.pos_m, sim.active, sim.team_of, self.roles, self.r_lead, not self.single_leader)
        self._chaser.forget(np.flatnonzero(roles != self.roles))
        self.roles = roles
        leaders = np.flatnonzero((roles == LEADER) & sim.active)
        face, face_pitch = np.full(n, math.nan), np.full(n, math.nan)
        paths, idle, turning = self._chaser.update(sim, leaders, face, face_pitch)
        troopers = np.flatnonzero((roles == TROOPER) & sim.active)
        self._force[:] = 0.0
        _field(sim, self.params, troopers, self._force)
        return Action3(follow=(roles == LEADER) & sim.active & ~idle & ~turning, force=self._force, paths=paths,
                       idle=_team_idle(sim, leaders, idle), roles=roles.copy(), damping=self.params.damping,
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

    def reset(self, sim: "SpaceSimulation", rng: np.random.Generator) -> None:
        self._force = np.zeros((sim.n_robots, 3))

    def act(self, sim: "SpaceSimulation") -> Action3:
        self._force[:] = 0.0
        _field(sim, self.params, np.flatnonzero(sim.active), self._force)
        return Action3(follow=np.zeros(sim.n_robots, dtype=bool), force=self._force, damping=self.params.damping,
                       guarded=self.params.guarded_move)


class NearestMAVs:
    """Every MAV flies a shortest path to its own closest frontier voxel (Yamauchi 1998), replanning
    only when its target stops being a frontier, it arrives, or it has no path."""

    name = "nearest"

    def reset(self, sim: "SpaceSimulation", rng: np.random.Generator) -> None:
        self._chaser = _Chaser(sim.n_robots)

    def act(self, sim: "SpaceSimulation") -> Action3:
        robots = np.flatnonzero(sim.active)
        face, face_pitch = np.full(sim.n_robots, math.nan), np.full(sim.n_robots, math.nan)
        paths, idle, turning = self._chaser.update(sim, robots, face, face_pitch)
        return Action3(follow=sim.active & ~idle & ~turning, paths=paths, idle=_team_idle(sim, robots, idle),
                       face_yaw=face, face_pitch=face_pitch, hover=turning | idle)


#: Strategy name -> class.
STRATEGIES: dict[str, type] = {"leader": LeaderMAVs, "field": FieldMAVs, "nearest": NearestMAVs}


def make_strategy(name: str, **params: Any) -> SpaceStrategy:
    """The strategy ``name`` (:data:`STRATEGIES`) built with ``params``.

    Raises
    ------
    ScenarioError
        For an unknown name or parameter.

    Examples
    --------
    >>> make_strategy("leader", r_lead=25.0).r_lead
    25.0
    """
    cls = STRATEGIES.get(name)
    if cls is None:
        raise ScenarioError(f"strategy {name!r} is not a 3-D strategy; choose one of {', '.join(STRATEGIES)}")
    try:
        return cls(**params)
    except TypeError as exc:
        raise ScenarioError(f"strategy {name!r}: {exc}") from None
