"""How an environment's actions move the robots: through the simulator's own policy interface.

The environment puts a :class:`CommandRelay` into the :class:`~troopers.sim.Simulation` as its
policy; before each ``sim.step()`` it stores the agents' commands there, and the simulator asks
for them in its decide phase like for any strategy, so dynamics, sensing, sharing and termination
are exactly the simulator's.

Velocity commands
    A desired velocity ``v_cmd`` [m/s] (``(vx, vy)``, in 3-D ``(vx, vy, vz)``) is applied as the force ``F = (v_cmd - v) / dt`` with no
    damping (:func:`velocity_force`): the simulator's semi-implicit Euler step
    ``v' = v + dt (F - nu v)`` (:func:`troopers.motion.integrate_forces`) then gives
    ``v' = v_cmd`` (to rounding) in one step, before its speed cap ``|v'| <= v_max`` (a command
    in a corner of the action box keeps its direction at ``v_max``) and its guarded, wall-clipped
    move. The guard stays on: a move stops short of a cell the robot's map does not know free.
Frontier choices
    An agent picks one of the ``k`` frontier targets closest to its robot (straight-line
    distance; one target per piece of frontier, :func:`~troopers.policies.frontier_targets`),
    and its robot travels at ``v_max`` along the planner's shortest path to it
    (the planner service, :meth:`troopers.view.Planning.route_to`; in 3-D
    :class:`~troopers.space.planning.VoxelPlanning`).
    The path is kept while the agent keeps choosing the same cell; a new choice replans.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..policies import frontier_targets
from ..protocol import Action

if TYPE_CHECKING:
    from ..belief import BeliefMap
    from ..view import Planning, Route, TeamView

__all__ = ["CommandRelay", "velocity_force", "candidate_targets", "frontier_path"]


class CommandRelay:
    """The simulation's policy while an environment drives it: it returns the commands the
    environment stored last. This class is the only place that speaks the policy protocol."""

    name = "rl-agents"

    def __init__(self) -> None:
        self._follow: np.ndarray | None = None
        self._force: np.ndarray | None = None
        self._paths: "dict[int, Route | np.ndarray]" = {}
        self._idle: np.ndarray | None = None

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        """Start an episode: every robot stands still until commanded."""
        self._follow = np.zeros(view.n_robots, dtype=bool)
        self._force = None
        self._paths = {}
        self._idle = None

    def command_velocity(self, force: np.ndarray) -> None:
        """Drive every robot by ``force`` [m/s^2] (:func:`velocity_force`) in the next step."""
        self._follow[:] = False
        self._force = force
        self._paths = {}
        self._idle = None

    def command_paths(self, follow: np.ndarray, paths: "dict[int, Route | np.ndarray]", idle: np.ndarray) -> None:
        """In the next step, robots ``follow`` travel along their way points (``paths``, routes
        or world-metre arrays, replace some); the others stand still; ``idle`` robots have no
        reachable target."""
        self._follow = follow
        self._force = None
        self._paths = paths
        self._idle = idle

    def act(self, view: "TeamView") -> Action:
        action = Action(follow=self._follow & np.asarray(view.active, dtype=bool), force=self._force,
                        paths=self._paths, idle=self._idle, damping=0.0, guarded=True)
        self._paths = {}
        return action


def velocity_force(v_cmd: np.ndarray, vel: np.ndarray, dt: float) -> np.ndarray:
    """The force [m/s^2] that brings velocities ``vel`` to ``v_cmd`` [m/s] in one undamped step."""
    return (v_cmd - vel) / dt


def candidate_targets(belief: "BeliefMap", cells: np.ndarray, robots: np.ndarray, k: int,
                      spacing_cells: int) -> list[np.ndarray]:
    """For each of ``robots`` (sharing ``belief``), the flat cells (voxels) of its ``k`` closest
    frontier targets by straight-line distance from its position ``cells`` (cell coordinates,
    ``x`` first), closest first (ties: lower cell)."""
    targets = frontier_targets(belief, spacing_cells)
    if len(targets) == 0:
        return [targets for _ in robots]
    centres = np.stack(np.unravel_index(targets, belief.shape)[::-1], axis=1) + 0.5  # (k, d), x first
    out = []
    for i in robots:
        d2 = ((centres - cells[i]) ** 2).sum(axis=1)
        out.append(targets[np.argsort(d2, kind="stable")[:k]])
    return out


def frontier_path(planning: "Planning", robot: int, target: int) -> "Route | None":
    """The route of ``robot`` to the flat cell ``target`` along a shortest known-free path
    (:meth:`troopers.view.Planning.route_to`: way points in world metres, the cells kept exact),
    or None when it cannot be reached."""
    return planning.route_to(robot, target)
