"""``nearest``: every robot drives to its own closest frontier by path length, uncoordinated.

References
----------
B. Yamauchi, "Frontier-based exploration using multiple robots", Proc. Agents 1998.
"""

from __future__ import annotations

import math

from .planned import PathOptions, PlannedTeam
from .reconnect import check_reconnect_after

__all__ = ["NearestFrontier"]


class NearestFrontier(PlannedTeam):
    """Each robot follows a shortest path to its nearest frontier cell, replanning only when its
    target stops being a frontier, it arrives, or it has no path (Yamauchi 1998).

    By default paths are Yamauchi's plain shortest paths. ``clearance=0.4`` (weight 10: paths keep
    off walls where there is room) reached 90 % and 99 % of the map 16-18 % sooner in a paired
    measurement, at 3.7 times the cost of a small team's step and 11 times that of 50 robots'
    (``docs/parameters.md``).

    Parameters
    ----------
    clearance, clearance_weight, view_poses, view_margin
        Path options (:class:`~troopers.policies.planned.PathOptions`, ``docs/parameters.md``).
    reconnect_after
        Seconds out of contact after which a robot returns to where it last had a teammate in
        reach (:mod:`troopers.policies.reconnect`); ``inf`` (the default): never.
    """

    name = "nearest"

    def __init__(self, clearance: float = 0.0, clearance_weight: float = 10.0, view_poses: bool = False,
                 view_margin: float = 0.25, reconnect_after: float = math.inf):
        self.paths = PathOptions(clearance, clearance_weight, view_poses, view_margin)
        self.reconnect_after = check_reconnect_after(reconnect_after)
