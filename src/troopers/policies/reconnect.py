"""A reconnection rule for intermittent radio: back to where a teammate was last in reach.

A robot that has had no teammate in its sub-team (no radio path to any other active robot) for
longer than ``after`` seconds drives back, along a shortest known-free path, to the cell where it
last had one; on the way it drops its frontier target. It explores again as soon as it is back in
contact (its map then merges with the others'), or once it has arrived and is still alone, with
the clock restarted, so a robot whose teammates moved on is not kept waiting. A robot never in
contact since the start has no place to return to and explores on.

This is the simplest of the rendezvous behaviours for teams with a limited radio (robots that
leave the radio's reach come back to share what they found, as the explorers of de Hoog et al.
do at their relays), given to the planned baselines (``nearest``, ``utility``, ``random``) as the
option ``reconnect_after``, so that the paper's answer to a split team, local leaders that keep
each part exploring (section III-C), can be compared with one that regroups it under the same
radio (docs/communication.md).

References
----------
J. de Hoog, S. Cameron, A. Visser, "Role-based autonomous multi-robot exploration",
Future Computing, Service Computation, Cognitive, Adaptive, Content, Patterns (ComputationWorld)
2009.
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010, section III-C.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ScenarioError

if TYPE_CHECKING:
    from ..view import Route, TeamView
    from .planned import FrontierChaser

__all__ = ["Reconnection", "check_reconnect_after"]


def check_reconnect_after(value: float) -> float:
    """``reconnect_after`` [s] validated: a number > 0, ``inf`` (never return) allowed."""
    if not isinstance(value, (int, float)) or isinstance(value, bool) or math.isnan(value) or value <= 0:
        raise ScenarioError(f"reconnect_after = {value!r}: must be a number of seconds > 0 (inf: never return)")
    return float(value)


class Reconnection:
    """The state of the rule for one episode of ``n`` robots (see the module docstring)."""

    def __init__(self, n: int, after: float):
        self.after = after
        self.alone_since = np.full(n, math.nan)  # when each robot lost its last teammate
        self.contact = np.full(n, -1, dtype=np.int64)  # the flat cell of its last contact
        self.returning = np.zeros(n, dtype=bool)

    def update(self, view: "TeamView", chaser: "FrontierChaser") -> dict[int, "Route"]:
        """Advance the rule by one decision: the routes back of the robots that start returning
        now. :attr:`returning` then marks the robots on their way back (the chaser leaves them
        alone); those that start or stop returning lose their chaser's target."""
        active = view.active
        team = np.where(active, view.radio_team, 0)  # (the radio's sub-teams: maps may be sent, not shared)
        counts = np.bincount(team[active], minlength=view.n_robots)
        alone = active & (counts[team] == 1) & (active.sum() > 1)
        mates = active & ~alone
        cells = np.floor(view.xy_cells).astype(np.int64)[:, ::-1]  # (row, col) or (layer, row, col)
        here = np.ravel_multi_index(tuple(cells.T), view.shape, mode="clip")
        resume = mates & self.returning
        self.contact[mates] = here[mates]
        self.alone_since[mates] = math.nan
        self.alone_since[alone & np.isnan(self.alone_since)] = view.t
        back = self.returning & alone & (view.path_remaining == 0)  # arrived, still alone: explore again
        self.alone_since[back] = view.t
        resume |= back
        self.returning &= ~resume
        routes: dict[int, Route] = {}
        due = alone & ~self.returning & (self.contact >= 0) & (view.t - self.alone_since >= self.after)
        for i in np.flatnonzero(due).tolist():
            route = view.planning.route_to(i, int(self.contact[i]))
            if route is None or len(route.waypoints) == 0:  # no way back known, or already there
                self.alone_since[i] = view.t
                continue
            self.returning[i] = True
            routes[i] = route
        changed = np.flatnonzero(resume | due & self.returning)
        if len(changed):
            chaser.forget(changed)
        return routes
