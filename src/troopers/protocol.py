"""The small protocol every strategy implements, in the plane and in space.

A policy reads a read-only :class:`~troopers.view.TeamView` of the run and returns an
:class:`Action` for the step; only :mod:`troopers.sim` changes the state. A robot is either driven
by a force (the damped double integrator of :mod:`troopers.motion`), or follows its way points at
``v_max``, or stands still. ``docs/strategies.md`` shows how to write one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from .view import Route, TeamView

__all__ = ["Action", "Policy", "TROOPER", "LEADER"]

TROOPER = 0
LEADER = 1


@dataclass
class Action:
    """What the team does in one step.

    Attributes
    ----------
    follow
        ``bool (n,)``: robots that travel along their way points this step.
    force
        ``float (n, d)`` in m/s^2 (``d`` = :attr:`~troopers.view.TeamView.dimension`), or None:
        the force on each robot not in ``follow`` (robots with a zero force still coast and are
        damped). None: robots not in ``follow`` stand still.
    paths
        New way points replacing a robot's current ones: a :class:`~troopers.view.Route` of the
        planner service, or a ``(k, d)`` array in world metres (empty: stop).
    idle
        ``bool (n,)``: robots that found no reachable frontier. When every active robot of the
        team is idle the simulator checks, by its own search, whether a reachable frontier is
        left, and ends the run ``complete`` if none is.
    roles
        ``int (n,)`` of :data:`LEADER` / :data:`TROOPER`, or None when the strategy has no roles.
    damping
        Viscous coefficient ``nu`` (1/s) of the force-driven robots: ``dv/dt = force - nu v``.
    guarded
        Whether the force-driven robots' moves stop short of cells their map does not know free
        (:func:`troopers.motion.integrate_forces`).
    hover
        ``bool (n,)``, or None: robots that hold their position this step whatever ``force``
        says (turning on the spot, or idle).
    face_yaw, face_pitch
        ``float (n,)`` [rad], or None: in 3-D, a heading for each MAV's sensor to turn to (NaN:
        the direction of flight, and a level pitch); a hovering MAV may tilt its sensor up to
        straight up or down. A planar run refuses them (its heading follows the motion).
    """

    follow: np.ndarray
    force: np.ndarray | None = None
    paths: "dict[int, Route | np.ndarray]" = field(default_factory=dict)
    idle: np.ndarray | None = None
    roles: np.ndarray | None = None
    damping: float = 0.0
    guarded: bool = True
    hover: np.ndarray | None = None
    face_yaw: np.ndarray | None = None
    face_pitch: np.ndarray | None = None


@runtime_checkable
class Policy(Protocol):
    """A multi-robot exploration strategy."""

    name: str

    def reset(self, view: "TeamView", rng: np.random.Generator) -> None:
        """Prepare for a new episode (called after the first scan); ``rng`` is the episode's own."""

    def act(self, view: "TeamView") -> Action:
        """Decide the team's motion for the next step."""
