"""``random``: each robot drives to a frontier target drawn uniformly among the reachable ones.

The uninformed baseline of frontier exploration: it uses the frontier and the shortest paths of
the other planned strategies but no cost, utility or coordination, so a comparison with it
shows what choosing targets well is worth. Renzaglia & Martinelli (SSRR 2010, section I) cite a
random selection mechanism as their ref. [8]; this is not a reimplementation of that paper (its
reference list is not in our copy of the text) but the customary random-frontier baseline.

A robot that needs a target (none yet, its target stopped being a frontier, it arrived, or it has
no path) draws one of the frontier targets of its map (:func:`~troopers.policies.planned.
frontier_targets`) uniformly with the episode's random generator, and searches towards it only;
when the drawn target cannot be reached that search has covered everything the robot can reach,
and it draws again among the reachable targets, so the choice is uniform over the reachable ones.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ScenarioError
from .planned import Choice, FrontierChaser, PathOptions, PlannedTeam, frontier_targets, nearest_plan
from .reconnect import check_reconnect_after

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["RandomFrontier", "RandomChaser", "check_spacing"]


def check_spacing(target_spacing: float) -> float:
    """``target_spacing`` [m] validated: a finite number > 0."""
    if (not isinstance(target_spacing, (int, float)) or isinstance(target_spacing, bool)
            or not math.isfinite(target_spacing) or target_spacing <= 0):
        raise ScenarioError(f"target_spacing = {target_spacing!r}: must be a finite number > 0 (metres)")
    return float(target_spacing)


class RandomChaser(FrontierChaser):
    """Uniformly random reachable frontier targets, drawn with ``rng``."""

    def __init__(self, n_robots: int, rng: np.random.Generator, spacing_cells: int,
                 options: PathOptions | None = None):
        super().__init__(n_robots, options)
        self.rng = rng
        self.spacing = spacing_cells

    def choose(self, view: "TeamView", robots: np.ndarray) -> dict[int, Choice]:
        out: dict[int, Choice] = {}
        targets: dict[int, np.ndarray] = {}
        planning = view.planning
        for i in (int(i) for i in robots):
            team = int(view.team[i])
            if team not in targets:
                targets[team] = frontier_targets(view.belief(team), self.spacing)
            cands, skip = targets[team], self.skip_of(i)
            if skip is not None:
                cands = cands[~np.isin(cands, skip)]
            if len(cands) == 0:
                out[i] = nearest_plan(view, i, self.cost, skip)
                continue
            route = planning.route_to(i, int(cands[int(self.rng.integers(len(cands)))]), self.cost)
            if route is None:
                reachable = cands[np.isfinite(planning.distances(i, cands, cost=self.cost))]
                if len(reachable) == 0:  # a frontier cell may still be reachable: take the nearest
                    out[i] = nearest_plan(view, i, self.cost, skip)
                    continue
                route = planning.route_to(i, int(reachable[int(self.rng.integers(len(reachable)))]), self.cost)
            out[i] = (route.target, route)
        return out


class RandomFrontier(PlannedTeam):
    """Every robot to a uniformly random reachable frontier target, along a shortest path.

    Parameters
    ----------
    target_spacing
        Size [m] of the squares that split the frontier into pieces, one target each (default
        1 m: a few targets along each wall of a 10 m room, below the paper's sensor ranges of
        1.5-2.5 m, so a target's scan resolves its whole piece).
    clearance, clearance_weight, view_poses, view_margin
        Path options (:class:`~troopers.policies.planned.PathOptions`, ``docs/parameters.md``).
    reconnect_after
        Seconds out of contact after which a robot returns to where it last had a teammate in
        reach (:mod:`troopers.policies.reconnect`); ``inf`` (the default): never.
    """

    name = "random"

    def __init__(self, target_spacing: float = 1.0, clearance: float = 0.0, clearance_weight: float = 10.0,
                 view_poses: bool = False, view_margin: float = 0.25, reconnect_after: float = math.inf):
        self.target_spacing = check_spacing(target_spacing)
        self.paths = PathOptions(clearance, clearance_weight, view_poses, view_margin)
        self.reconnect_after = check_reconnect_after(reconnect_after)

    def chaser(self, view: "TeamView", rng: np.random.Generator) -> FrontierChaser:
        return RandomChaser(view.n_robots, rng, int(round(self.target_spacing / view.resolution)), self.paths)
