"""``leader``: the method of Renzaglia & Martinelli (SSRR 2010).

One robot, the leader, always drives to its closest frontier by path length along a shortest
collision-free path (section III-A), so local minima cannot stop the exploration; the others are
troopers in the potential field (section III-B, :mod:`troopers.fields`). With local leaders
(section III-C), a fixed hierarchy ranks the robots by index (0 highest): a trooper that detects
no leader within ``r_lead`` becomes a local leader, and when a leader detects a higher-ranked
leader within ``r_lead`` it loses its leadership (:func:`assign_roles`). Detecting a leader takes
communication: only leaders of the robot's own sub-team count. The highest-ranked active robot is
the permanent leader (robot 0 unless it is lost, in which case the hierarchy elects the next).
The constraints ``rho0_rob < r_lead <= comm_range`` (eqs. 8, 9) are enforced.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from ..errors import ScenarioError
from ..params import R_LEAD, FieldParams
from ..protocol import LEADER, TROOPER, Action
from ..team import by_team
from .planned import FrontierChaser, PathOptions

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["LeaderTroopers", "assign_roles"]


@njit(cache=True)
def _leader_within(xy: np.ndarray, team: np.ndarray, leaders: np.ndarray, i: int, r_lead: float, before: int) -> bool:
    """Whether a robot ``j < before``, ``j != i``, with ``leaders[j] == 1`` of ``i``'s sub-team lies
    within ``r_lead`` of ``i``."""
    for j in range(before):
        if j != i and leaders[j] == 1 and team[j] == team[i]:
            d = 0.0
            for k in range(xy.shape[1]):  # (any dimension; hypot(0, a) = |a|: the plane's distance exactly)
                d = math.hypot(d, xy[i, k] - xy[j, k])
            if d <= r_lead:
                return True
    return False


@njit(cache=True)
def assign_roles(
    xy: np.ndarray, active: np.ndarray, team: np.ndarray, roles: np.ndarray, r_lead: float, local: bool
) -> np.ndarray:
    """The leadership rule of section III-C: the new roles from the previous ``roles``.

    The highest-ranked active robot (rank = index, 0 highest) is the permanent leader. With
    ``local`` leaders, the rule is applied in two passes, each in rank order:

    1. only leaders compare ranks: a leader with a higher-ranked leader of its sub-team within
       ``r_lead`` loses its leadership;
    2. a trooper that detects no leader of its sub-team within ``r_lead`` becomes a leader; a
       trooper that detects one, of any rank, stays a trooper. A leader that gave up in pass 1
       is still detected in this step (robots decide on what they detected as the step began),
       and a trooper promoted earlier in pass 2 is detected by the lower-ranked ones.

    So no two leaders of one sub-team end within ``r_lead`` of each other, and every active
    robot is a leader or within ``r_lead`` of a robot that is a leader or was one as the step
    began. Detecting a leader takes communication: ``team`` labels the sub-teams. ``xy`` (``(n, 2)``
    or ``(n, 3)``) and ``r_lead`` share a unit. Inactive robots are troopers and are not detected.

    Examples
    --------
    >>> xy = np.array([[0.0, 0.0], [10.0, 0.0], [11.0, 0.0]])
    >>> on, one_team = np.ones(3, np.bool_), np.zeros(3, np.int64)
    >>> assign_roles(xy, on, one_team, np.array([1, 0, 0]), 6.0, True).tolist()  # 1 is alone: it leads
    [1, 1, 0]
    >>> assign_roles(xy, on, one_team, np.array([1, 0, 1]), 6.0, True).tolist()  # 1 beside leader 2: trooper
    [1, 0, 1]

    References
    ----------
    A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration
    with a multi-robot team", IEEE SSRR 2010, section III-C.
    """
    n = xy.shape[0]
    out = np.zeros(n, dtype=np.int64)
    first = -1
    for i in range(n):
        if active[i]:
            first = i
            break
    if first < 0:
        return out
    out[first] = 1
    if not local:
        return out
    detected = out.copy()  # the leaders as the step began, and those promoted in pass 2
    for i in range(first + 1, n):
        if active[i] and roles[i] == 1:
            detected[i] = 1
            if not _leader_within(xy, team, out, i, r_lead, i):
                out[i] = 1
    for i in range(first + 1, n):
        if active[i] and detected[i] == 0 and not _leader_within(xy, team, detected, i, r_lead, n):
            out[i] = 1
            detected[i] = 1
    return out


def team_idle(view: "TeamView", planned: np.ndarray, idle: np.ndarray) -> np.ndarray:
    """Every active robot of a sub-team whose ``planned`` robots (its leaders) all found no
    reachable frontier (``idle``): the sub-team may be done, and the simulator checks."""
    out = np.zeros(view.n_robots, dtype=bool)
    team, active = view.team, view.active
    for t, mine in by_team(team, planned, view.n_teams):
        if idle[mine].all():
            out |= (team == t) & active
    return out


class LeaderTroopers:
    """The paper's strategy; the field parameters are those of :class:`~troopers.fields.FieldParams`.

    Parameters
    ----------
    r_lead
        Leader detection radius [m] (default 6 m: well above ``rho0_rob``, eq. 8, and within a
        10 m scene so that a spread-out team forms sub-teams).
    single_leader
        Turn local leaders off: robot 0 (or its successor) is the only leader.
    always_closest
        Re-select every leader's closest frontier at every step, the paper's words taken
        literally. Off by default: a leader keeps its target until the target stops being a
        frontier or its path ends (``docs/deviations.md``).
    detection
        How a robot detects a leader within ``r_lead``: ``"sub-team"`` (default: only leaders it
        can talk to, directly or through its sub-team) or ``"range"`` (any leader within
        ``r_lead``, links or not). With links by range alone and ``r_lead <= comm_range`` the two
        agree; they differ when walls or link losses cut links.
    clearance, clearance_weight, view_poses, view_margin
        The leaders' path options (:class:`~troopers.policies.planned.PathOptions`); off by
        default, so that a leader takes the paper's closest frontier by a shortest path. With
        them, its target is the frontier of least cost and its path may end at a view pose.
    **field
        The potential field's parameters (:class:`~troopers.fields.FieldParams`).
    """

    name = "leader"
    field_params = staticmethod(FieldParams)  # the field's parameters from the keyword arguments (and defaults)

    def __init__(self, r_lead: float = R_LEAD, single_leader: bool = False, always_closest: bool = False,
                 detection: str = "sub-team", clearance: float = 0.0, clearance_weight: float = 10.0,
                 view_poses: bool = False, view_margin: float = 0.25, **field: float):
        self.params = self.field_params(**field)
        if not (isinstance(r_lead, (int, float)) and not isinstance(r_lead, bool) and math.isfinite(r_lead)
                and r_lead > 0):
            raise ScenarioError(f"r_lead = {r_lead!r}: must be a finite number > 0 (metres)")
        if r_lead <= self.params.rho0_rob:
            raise ScenarioError(
                f"r_lead = {r_lead} m must exceed rho0_rob = {self.params.rho0_rob} m (the paper's condition (8))"
            )
        for key, flag in (("single_leader", single_leader), ("always_closest", always_closest)):
            if not isinstance(flag, bool):
                raise ScenarioError(f"{key} = {flag!r}: must be true or false")
        if detection not in ("sub-team", "range"):
            raise ScenarioError(f"detection = {detection!r}: must be 'sub-team' or 'range'")
        self.r_lead = float(r_lead)
        self.single_leader = single_leader
        self.always_closest = always_closest
        self.detection = detection
        self.paths = PathOptions(clearance, clearance_weight, view_poses, view_margin)

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        if self.r_lead > view.comm_range:
            raise ScenarioError(
                f"r_lead = {self.r_lead} m exceeds comm_range = {view.comm_range} m "
                "(the paper's condition (9): R_com >= r_lead)"
            )
        self.paths.cost(view)  # a view margin beyond the sensor range fails here, before the first step
        self._chaser = self.chaser(view)
        self._force = np.zeros((view.n_robots, view.dimension))
        self.roles = np.zeros(view.n_robots, dtype=np.int64)

    def chaser(self, view: "TeamView") -> FrontierChaser:
        """The leaders' chaser of a new episode: each takes its closest frontier."""
        return FrontierChaser(view.n_robots, self.paths)

    def act(self, view: "TeamView") -> Action:
        team, active = view.radio_team, view.active
        heard = team if self.detection == "sub-team" else np.zeros_like(team)
        roles = assign_roles(view.xy, active, heard, self.roles, self.r_lead, not self.single_leader)
        leaders = np.flatnonzero(roles == LEADER)
        self._chaser.forget(leaders if self.always_closest else np.flatnonzero(roles != self.roles))
        self.roles = roles
        troopers = np.flatnonzero((roles == TROOPER) & active)
        paths, idle = self._chaser.update(view, leaders)
        self._force[:] = 0.0
        view.field_forces(self.params, troopers, self._force)
        chaser = self._chaser  # (in space a leader may turn on the spot to face its target's unknown side)
        return Action(follow=(roles == LEADER) & ~idle & ~chaser.turning, force=self._force, paths=paths,
                      idle=team_idle(view, leaders, idle), roles=roles, damping=self.params.damping,
                      guarded=self.params.guarded_move, **chaser.heading(view, idle))
