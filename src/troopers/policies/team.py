"""``troopers``: the paper's leaders and troopers, with leaders that coordinate their targets.

The structure is Renzaglia & Martinelli's (SSRR 2010): roles by the fixed hierarchy of section
III-C (:func:`~troopers.policies.leader.assign_roles`), leaders on shortest paths to frontiers
(section III-A), so the team never stalls while a reachable frontier is left, and troopers in the
potential field (section III-B, the paper's repulsions and damping unchanged). What changes is
how the leaders of one sub-team pick their targets: not each its own closest frontier, but by the
cost-utility assignment of Burgard et al. (2005) over pieces of frontier
(:class:`~troopers.policies.utility.UtilityChaser`): a target's utility falls where another
leader's target will see it, and a leader trades path length against it (``beta``). With a
smaller ``r_lead`` than the paper's scenes call for, more robots lead once the team spreads.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010.
W. Burgard, M. Moors, C. Stachniss, F. E. Schneider, "Coordinated multi-robot exploration",
IEEE Transactions on Robotics 21(3), pp. 376-386, 2005.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .leader import LeaderTroopers
from .planned import FrontierChaser
from .random_frontier import check_spacing
from .utility import UtilityChaser, check_beta

if TYPE_CHECKING:
    from ..view import TeamView

__all__ = ["CoordinatedLeaders"]


class CoordinatedLeaders(LeaderTroopers):
    """Leaders and troopers (:class:`~troopers.policies.leader.LeaderTroopers`) whose leaders
    share out the frontier by cost and discounted utility.

    Parameters
    ----------
    r_lead
        Leader detection radius [m] (default 3 m: twice ``rho0_rob``, so that a team spread over a
        room has several leaders).
    beta, target_spacing
        The assignment's weight of path length [1/m] and the size [m] of a piece of frontier
        (:class:`~troopers.policies.utility.CoordinatedUtility`).
    **rest
        The parameters of :class:`~troopers.policies.leader.LeaderTroopers` (the field, path
        options, detection).
    """

    name = "troopers"

    def __init__(self, r_lead: float = 3.0, beta: float = 0.2, target_spacing: float = 1.0, **rest: Any):
        super().__init__(r_lead=r_lead, **rest)
        self.beta = check_beta(beta)
        self.target_spacing = check_spacing(target_spacing)

    def chaser(self, view: "TeamView") -> FrontierChaser:
        return UtilityChaser(view.n_robots, self.beta, int(round(self.target_spacing / view.resolution)), self.paths)
