"""``gain``: every robot drives to the frontier target with the most unknown cells around it per
metre of path (after Gonzalez-Banos and Latombe, IJRR 2002). An example of a strategy written
on troopers' view and planner service (docs/strategies.md); it uses nothing of the plane, so it
runs on a planar map and in a voxel scene alike."""

import numpy as np

import troopers
from troopers.policies import frontier_targets


@troopers.register_strategy("gain")
class GainPerMetre:
    name = "gain"

    def __init__(self, spacing: float = 1.0):
        if not spacing > 0:
            raise troopers.ScenarioError(f"spacing = {spacing!r}: must be > 0 (metres)")
        self.spacing = spacing

    def reset(self, view, rng):
        self.target = np.full(view.n_robots, -1)

    def act(self, view):
        paths, idle = {}, np.zeros(view.n_robots, bool)
        r = int(view.sensor_range / view.resolution)
        for i in np.flatnonzero(view.active):
            belief, t = view.belief_of(i), self.target[i]
            if t >= 0 and view.path_remaining[i] > 0 and belief.frontier_at(t):
                continue  # on its way to a target that is still a frontier
            targets = frontier_targets(belief, round(self.spacing / view.resolution))
            d = view.planning.distances(i, targets)
            gain = np.array([unknown_around(belief.known, c, r) for c in targets], dtype=float)
            score = np.where(np.isfinite(d), gain / (d + 1.0), -1.0)
            route = view.planning.route_to(i, int(targets[np.argmax(score)])) if (score >= 0).any() else None
            route = route or view.planning.closest_frontier(i)  # a frontier cell may still be reachable
            self.target[i] = -1 if route is None else route.target
            idle[i] = route is None
            paths[i] = np.empty((0, view.dimension)) if route is None else route
        return troopers.Action(follow=view.active & ~idle, paths=paths, idle=idle)


def unknown_around(known, cell, r):
    """Unknown cells within ``r`` cells of the flat ``cell`` along every axis."""
    box = tuple(slice(max(0, c - r), c + r + 1) for c in np.unravel_index(cell, known.shape))
    return int(np.count_nonzero(known[box] < 0))
