"""``utility``: coordinated frontier assignment by cost and discounted utility.

Burgard et al. (2005) trade the cost ``V`` of reaching a target against its
utility ``U``: every target starts with ``U = 1``; the robot-target pair maximising
``U - beta V`` is assigned, and the utility of every target ``t'`` that the assigned target ``t``
sees within the sensor range ``r`` drops by ``P(d) = 1 - d / r`` (``d = |t - t'| < r``), so the
next robots prefer targets that the first will not see; and so on until every robot has a
target. Here:

- **targets** are frontier targets, one representative cell per piece of frontier
  (:func:`~troopers.policies.planned.frontier_targets`), not every frontier cell;
- **cost** ``V`` is the path length [m] over the known-free cells of the robot's map (Dijkstra,
  as the paper's value iteration on a deterministic map), or with ``clearance`` (for example
  0.4 m) under the clearance cost: metres of path, dearer near walls; ``beta`` is in 1/m and is
  not normalised per decision, so that a decision does not depend on how far the farthest
  target is;
- **discount**: ``d`` is the Euclidean distance, and the discount applies only where ``t'`` is in
  line of sight of ``t`` through known-free cells (the paper's "visible from t"; a target behind
  a wall keeps its utility). Utilities never fall below 0;
- **when**: a robot is (re)assigned only when it needs a target (none, its target stopped being
  a frontier, it arrived, no path), given the targets the other robots of its sub-team hold;
  several robots that need one in the same step are assigned greedily as in the paper.

Because ``0 <= U <= 1``, a target more than ``1 / beta`` metres farther than the robot's nearest
target can never be chosen; each robot's search stops there, so its cost is bounded by that
radius, not by the map.

References
----------
W. Burgard, M. Moors, C. Stachniss, F. E. Schneider, "Coordinated multi-robot exploration",
IEEE Transactions on Robotics 21(3), pp. 376-386, 2005.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from ..errors import ScenarioError
from ..segment import EPS_PLAN, segment_free
from .planned import Choice, FrontierChaser, PathOptions, PlannedTeam, frontier_targets, nearest_plan
from .random_frontier import check_spacing
from .reconnect import check_reconnect_after

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["CoordinatedUtility", "UtilityChaser", "discount", "check_beta"]


@njit(cache=True)
def discount(known: np.ndarray, targets: np.ndarray, utility: np.ndarray, assigned: int, r: float) -> None:
    """``utility[k] -= P(d)`` (floored at 0) for each of ``targets`` (flat cells) that the cell
    ``assigned`` sees within ``r`` cells; ``P(d) = 1 - d / r`` (Burgard et al. 2005)."""
    w = known.shape[1]
    ax = assigned % w + 0.5
    ay = assigned // w + 0.5
    for k in range(targets.shape[0]):
        x = targets[k] % w + 0.5
        y = targets[k] // w + 0.5
        d = math.hypot(x - ax, y - ay)
        if d < r and utility[k] > 0.0 and segment_free(known, ax, ay, x, y, EPS_PLAN):
            utility[k] = max(0.0, utility[k] - (1.0 - d / r))


def check_beta(beta: float) -> float:
    """``beta`` [1/m] validated: a finite number > 0."""
    if not isinstance(beta, (int, float)) or isinstance(beta, bool) or not math.isfinite(beta) or beta <= 0:
        raise ScenarioError(f"beta = {beta!r}: must be a finite number > 0 (1/m)")
    return float(beta)


class UtilityChaser(FrontierChaser):
    """Targets by the greedy cost-utility assignment of Burgard et al. (2005)."""

    def __init__(self, n_robots: int, beta: float, spacing_cells: int, options: PathOptions | None = None):
        super().__init__(n_robots, options)
        self.beta = beta
        self.spacing = spacing_cells

    def discount(self, view: "TeamView", known: np.ndarray, targets: np.ndarray, utility: np.ndarray, assigned: int,
                 r: float) -> None:
        """:func:`discount` (a voxel scene's chaser has its own, :mod:`troopers.space.strategies`)."""
        discount(known, targets, utility, assigned, r)

    def choose(self, view: "TeamView", robots: np.ndarray) -> dict[int, Choice]:
        out: dict[int, Choice] = {}
        radio = view.radio_team
        for team in np.unique(radio[robots]):
            out.update(self._assign(view, int(team), robots[radio[robots] == team]))
        return out

    def _assign(self, view: "TeamView", team: int, robots: np.ndarray) -> dict[int, Choice]:
        """The greedy assignment among ``robots`` of the radio's sub-team ``team``. Its robots
        share one map unless maps are sent by messages: then each robot's targets and their
        utilities are those of its own map, and an assigned target (a small message) discounts
        the utilities of every map of the sub-team."""
        planning = view.planning
        sensor_cells = view.sensor_range / view.resolution
        held = self.target[view.active & (view.radio_team == team) & (self.target >= 0)]
        maps: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # map -> (known, targets, utility)
        for m in np.unique(view.team[robots]).tolist():
            belief = view.belief(m)
            cands = frontier_targets(belief, self.spacing)
            utility = np.ones(len(cands))
            for t in held:  # what the other robots of the sub-team are already heading for
                self.discount(view, belief.known, cands, utility, int(t), sensor_cells)
            maps[m] = (belief.known, cands, utility)
        out: dict[int, Choice] = {}
        cost: dict[int, np.ndarray] = {}  # metres, inf beyond the robot's search radius
        slack = 1.0 / self.beta  # metres: the farthest detour U can pay for
        for i in (int(i) for i in robots):
            cands = maps[int(view.team[i])][1]
            skip = self.skip_of(i)
            banned = None if skip is None else np.isin(cands, skip)
            pool = cands if banned is None else cands[~banned]
            nearest = planning.closest_of(i, pool, self.cost) if len(pool) else None
            if nearest is None:  # no target reachable (a frontier cell may still be): take the nearest
                out[i] = nearest_plan(view, i, self.cost, skip)
                continue
            cost[i] = planning.distances(i, cands, nearest.distance + slack, self.cost)
            if banned is not None:
                cost[i][banned] = math.inf
        while cost:
            best = (-math.inf, 0, 0)
            for i, v in cost.items():  # robots in index order: ties go to the lower index
                score = maps[int(view.team[i])][2] - self.beta * v
                k = int(np.argmax(score))
                if score[k] > best[0]:
                    best = (float(score[k]), i, k)
            _, i, k = best
            del cost[i]
            target = int(maps[int(view.team[i])][1][k])
            for known, cands, utility in maps.values():
                self.discount(view, known, cands, utility, target, sensor_cells)
            out[i] = (target, planning.route_to(i, target, self.cost))
        return out


class CoordinatedUtility(PlannedTeam):
    """Frontier targets assigned by cost and discounted utility (Burgard et al. 2005).

    Parameters
    ----------
    beta
        Weight of the cost [1/m] against the utility (1 for a target nobody else will see):
        a robot takes a target no other robot will see over one fully covered by another's
        target up to ``1 / beta`` metres farther (default 0.2: 5 m, half the paper's 10 m scenes,
        so the team spreads across a room but does not cross the map for a small gain).
    target_spacing
        Size [m] of the squares that split the frontier into pieces, one target each (default
        1 m; see :class:`~troopers.policies.random_frontier.RandomFrontier`).
    clearance, clearance_weight, view_poses, view_margin
        Path options (:class:`~troopers.policies.planned.PathOptions`, ``docs/parameters.md``);
        under a clearance cost, ``V`` is that cost (metres of plain path, at least the length).
    reconnect_after
        Seconds out of contact after which a robot returns to where it last had a teammate in
        reach (:mod:`troopers.policies.reconnect`); ``inf`` (the default): never.
    """

    name = "utility"

    def __init__(self, beta: float = 0.2, target_spacing: float = 1.0, clearance: float = 0.0,
                 clearance_weight: float = 10.0, view_poses: bool = False, view_margin: float = 0.25,
                 reconnect_after: float = math.inf):
        self.beta = check_beta(beta)
        self.target_spacing = check_spacing(target_spacing)
        self.paths = PathOptions(clearance, clearance_weight, view_poses, view_margin)
        self.reconnect_after = check_reconnect_after(reconnect_after)

    def chaser(self, view: "TeamView", rng: np.random.Generator) -> FrontierChaser:
        return UtilityChaser(view.n_robots, self.beta, int(round(self.target_spacing / view.resolution)), self.paths)
