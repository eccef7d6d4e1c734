"""``nearest``: every robot drives to its own closest frontier by path length, uncoordinated.

References
----------
B. Yamauchi, "Frontier-based exploration using multiple robots", Proc. Agents 1998.
"""

from __future__ import annotations

from .planned import PathOptions, PlannedTeam

__all__ = ["NearestFrontier"]


class NearestFrontier(PlannedTeam):
    """Each robot follows a shortest path to its nearest frontier cell, replanning only when its
    target stops being a frontier, it arrives, or it has no path (Yamauchi 1998).

    By default "shortest" and "nearest" are by the clearance cost (``clearance`` 0.4 m, weight
    10: paths keep off walls where there is room), which reached 90 % and 99 % of the map 16-18 %
    sooner than plain shortest paths in a paired measurement (``docs/parameters.md``);
    ``clearance=0`` gives Yamauchi's plain shortest paths.

    Parameters
    ----------
    clearance, clearance_weight, view_poses, view_margin
        Path options (:class:`~troopers.policies.planned.PathOptions`, ``docs/parameters.md``).
    """

    name = "nearest"

    def __init__(self, clearance: float = 0.4, clearance_weight: float = 10.0, view_poses: bool = False,
                 view_margin: float = 0.25):
        self.paths = PathOptions(clearance, clearance_weight, view_poses, view_margin)
