"""Robot motion: the damped double integrator with speed cap, and a path follower.

Troopers (Renzaglia & Martinelli 2010, eq. 7, unit mass) obey ``dv/dt = F - nu * v`` with
``|v| <= v_max``; planned robots (the leader, the ``nearest`` baseline) travel along a polyline of
way points at ``v_max``. Both are integrated for all robots in one compiled kernel per step, in
the plane and in space (a planar map is read as one layer, :func:`~troopers.segment.as_layers`;
a voxel scene with its flight band), and both clip every move with the exact segment test
:func:`~troopers.segment.segment_hit3` against the ground truth: a move that would enter an occupied cell stops at the last free point, the velocity into
the wall is zeroed, and the contact is counted. Force-driven robots also have a guarded move, as a
robot's low-level controller would: a step is cut :data:`GUARD_M` short of the first cell that is
not known free in the robot's map (a known wall or unknown space), with the velocity into it
zeroed. The paper's singular repulsion keeps a trooper off walls in continuous time; with a
finite step a stiff repulsion can bounce a trooper across a narrow gap, and the guard is what
keeps it from touching the other side. Positions are in cell coordinates, velocities in m/s,
forces in m/s^2.

Every robot has a heading (radians, from +x towards +y), which aims a cone sensor and turns at
most ``turn_rate`` (rad/s). The paper's robots are holonomic: they move in any direction and the
heading only turns towards the motion asked for (:func:`turn_headings`). A *unicycle* (a
differential-drive robot) moves only along its heading: a force-driven one turns towards its
force and accelerates along its heading by the force's component on it, ``dv/dt = F . h - nu v``
with ``0 <= v <= v_max`` (it does not reverse); a path follower turns in place until it faces
its next way point, then drives to it (the time spent turning is time not spent driving), so it
stays on its planned, collision-free polyline.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from .segment import EPS_MOVE, NO_HIT, as_layers, segment_hit3

__all__ = ["integrate_forces", "follow_paths", "move_clipped", "stalled_robots", "turn_headings", "PlanarMotion",
           "GUARD_M", "LOOK_SPEED"]

_EPS = 1e-6  # how far inside its last free cell a clipped robot stops (cells)
GUARD_M = 0.02  # m: how far short of a cell not known free a guarded move stops


@njit(cache=True)
def move_clipped(truth: np.ndarray, k_lo: int, k_hi: int, x0: float, y0: float, z0: float,
                 x1: float, y1: float, z1: float) -> tuple[float, float, float, int]:
    """Move from ``(x0, y0, z0)`` towards ``(x1, y1, z1)`` over the layers ``truth`` (``[z, y, x]``,
    :func:`~troopers.segment.as_layers`; a planar robot at ``z = 0.5`` of its one layer); stop
    before the first cell that is occupied or outside the band ``k_lo..k_hi``.

    Returns the reached point and the blocked axes as bits (1 x, 2 y, 4 z; 0: no contact).
    """
    t, axes, cx, cy, cz = segment_hit3(truth, k_lo, k_hi, x0, y0, z0, x1, y1, z1, EPS_MOVE)
    if t == NO_HIT:
        return x1, y1, z1, 0
    x = min(max(x0 + t * (x1 - x0), cx + _EPS), cx + 1 - _EPS)
    y = min(max(y0 + t * (y1 - y0), cy + _EPS), cy + 1 - _EPS)
    z = min(max(z0 + t * (z1 - z0), cz + _EPS), cz + 1 - _EPS)
    return x, y, z, axes if axes != 0 else 7


@njit(cache=True)
def _stopped(vx: float, vy: float, vz: float, axes: int) -> tuple[float, float, float]:
    """The velocity with its components along the blocked ``axes`` (bits 1 x, 2 y, 4 z) zeroed."""
    return 0.0 if axes & 1 else vx, 0.0 if axes & 2 else vy, 0.0 if axes & 4 else vz


@njit(cache=True)
def _store(pos: np.ndarray, vel: np.ndarray, i: int, x: float, y: float, z: float, vx: float, vy: float,
           vz: float) -> None:
    """Write robot ``i``'s position and velocity (their first ``d`` components)."""
    pos[i, 0] = x
    pos[i, 1] = y
    vel[i, 0] = vx
    vel[i, 1] = vy
    if pos.shape[1] == 3:
        pos[i, 2] = z
        vel[i, 2] = vz


@njit(cache=True)
def _norm(dx: float, dy: float, dz: float, d: int) -> float:
    """The length of a move in ``d`` dimensions: ``hypot`` in the plane, the root of the sum of
    squares in space (each world's own rounding, kept so that its runs stay as they were)."""
    return math.hypot(dx, dy) if d == 2 else math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def _turned(heading: float, target: float, max_turn: float) -> float:
    """``heading`` turned towards ``target`` by at most ``max_turn`` (radians), in ``(-pi, pi]``."""
    err = math.atan2(math.sin(target - heading), math.cos(target - heading))
    if abs(err) <= max_turn:
        return math.atan2(math.sin(target), math.cos(target))
    turned = heading + (max_turn if err > 0 else -max_turn)
    return math.atan2(math.sin(turned), math.cos(turned))


LOOK_SPEED = 0.05  # m/s: a force-driven holonomic robot slower than this looks around (turn_headings)


@njit(cache=True)
def turn_headings(known: np.ndarray, xy: np.ndarray, vel: np.ndarray, heading: np.ndarray, follow: np.ndarray,
                  force: np.ndarray, wp_next: np.ndarray, wp_end: np.ndarray, robots: np.ndarray, unicycle: bool,
                  max_turn: float) -> None:
    """After a step's motion, turn the headings of ``robots`` (of one sub-team, whose map is
    ``known``) by at most ``max_turn`` (radians).

    A holonomic path follower (``follow``) turns towards its velocity, a force-driven one
    (``force``: ``(n, 2)``, or ``(0, 2)`` when no robot is force-driven) towards its force; a
    robot that stands still, a path follower whose way points are done, and a force-driven robot
    slower than :data:`LOOK_SPEED` *look around* instead: they turn towards the closest cell
    unknown in ``known`` among the 8 touching their own, if any (the frontier they reached: a robot
    turns to see it). A unicycle's motion turned it already (:func:`integrate_forces`,
    :func:`follow_paths`); it only looks around when it stands still."""
    h, w = known.shape
    forced = force.shape[0] > 0
    for k in range(robots.shape[0]):
        i = robots[k]
        ax = 0.0
        ay = 0.0
        look = True
        if follow[i]:
            done = wp_next[i] >= wp_end[i]
            if unicycle and not (done and vel[i, 0] == 0.0 and vel[i, 1] == 0.0):
                continue
            ax = vel[i, 0]
            ay = vel[i, 1]
            look = done
        elif forced:
            if unicycle:
                continue
            ax = force[i, 0]
            ay = force[i, 1]
            look = math.hypot(vel[i, 0], vel[i, 1]) < LOOK_SPEED
        if look:
            x = xy[i, 0]
            y = xy[i, 1]
            cx = int(math.floor(x))
            cy = int(math.floor(y))
            best = math.inf
            for r in range(max(0, cy - 1), min(h - 1, cy + 1) + 1):
                for c in range(max(0, cx - 1), min(w - 1, cx + 1) + 1):
                    if known[r, c] < 0:
                        d = (c + 0.5 - x) ** 2 + (r + 0.5 - y) ** 2
                        if d < best:
                            best = d
                            ax = c + 0.5 - x
                            ay = r + 0.5 - y
        if ax != 0.0 or ay != 0.0:
            heading[i] = _turned(heading[i], math.atan2(ay, ax), max_turn)


@njit(cache=True)
def integrate_forces(
    truth: np.ndarray,
    known: np.ndarray,
    k_lo: int,
    k_hi: int,
    pos: np.ndarray,
    vel: np.ndarray,
    force: np.ndarray,
    robots: np.ndarray,
    nu: float,
    guarded: bool,
    v_max: float,
    dt: float,
    resolution: float,
    contacts: np.ndarray,
    travelled: np.ndarray,
    heading: np.ndarray,
    unicycle: bool,
    max_turn: float,
) -> None:
    """One semi-implicit Euler step of ``dv/dt = F - nu v``, ``|v| <= v_max``, for ``robots``, in
    the plane or in space.

    ``truth`` and ``known`` (the robots' belief map, the guard's; ``guarded`` False turns the guard
    off) are layers (:func:`~troopers.segment.as_layers`) with the band ``k_lo..k_hi``; updates
    ``pos`` (cells, ``(n, d)``), ``vel`` (m/s), ``contacts`` and ``travelled`` (metres) in place.
    A planar ``unicycle`` first turns its ``heading`` towards the force by at most ``max_turn``
    (radians), then moves along it (the module docstring); a holonomic robot's heading is left as
    it is.
    """
    d = pos.shape[1]
    guard = GUARD_M / resolution
    for k in range(robots.shape[0]):
        i = robots[k]
        vz = 0.0
        if unicycle:
            if force[i, 0] != 0.0 or force[i, 1] != 0.0:
                heading[i] = _turned(heading[i], math.atan2(force[i, 1], force[i, 0]), max_turn)
            hx = math.cos(heading[i])
            hy = math.sin(heading[i])
            v = vel[i, 0] * hx + vel[i, 1] * hy
            v += dt * (force[i, 0] * hx + force[i, 1] * hy - nu * v)
            v = min(max(v, 0.0), v_max) if math.isfinite(v) else 0.0
            vx = v * hx
            vy = v * hy
        else:
            vx = vel[i, 0] + dt * (force[i, 0] - nu * vel[i, 0])
            vy = vel[i, 1] + dt * (force[i, 1] - nu * vel[i, 1])
            if d == 3:
                vz = vel[i, 2] + dt * (force[i, 2] - nu * vel[i, 2])
            if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(vz)):
                vx = 0.0
                vy = 0.0
                vz = 0.0
            speed = _norm(vx, vy, vz, d)
            if speed > v_max:
                vx *= v_max / speed
                vy *= v_max / speed
                vz *= v_max / speed
        x0 = pos[i, 0]
        y0 = pos[i, 1]
        z0 = pos[i, 2] if d == 3 else 0.5
        x1 = x0 + vx * dt / resolution
        y1 = y0 + vy * dt / resolution
        z1 = z0 + vz * dt / resolution
        if guarded:
            t, axes, _, _, _ = segment_hit3(known, k_lo, k_hi, x0, y0, z0, x1, y1, z1, EPS_MOVE)
            if t != NO_HIT:  # the guarded move: stop short of what is not known free
                length = _norm(x1 - x0, y1 - y0, z1 - z0, d)
                ts = max(0.0, t - guard / length) if length > 0 else 0.0  # a point of the free part
                x1 = x0 + ts * (x1 - x0)
                y1 = y0 + ts * (y1 - y0)
                z1 = z0 + ts * (z1 - z0)
                vx, vy, vz = _stopped(vx, vy, vz, axes)
        x, y, z, axes = move_clipped(truth, k_lo, k_hi, x0, y0, z0, x1, y1, z1)
        if axes != 0:
            contacts[i] += 1
            vx, vy, vz = _stopped(vx, vy, vz, axes)
        travelled[i] += _norm(x - x0, y - y0, z - z0, d) * resolution
        _store(pos, vel, i, x, y, z, vx, vy, vz)


@njit(cache=True)
def follow_paths(
    truth: np.ndarray,
    k_lo: int,
    k_hi: int,
    pos: np.ndarray,
    vel: np.ndarray,
    wp: np.ndarray,
    wp_next: np.ndarray,
    wp_end: np.ndarray,
    robots: np.ndarray,
    v_max: float,
    dt: float,
    resolution: float,
    contacts: np.ndarray,
    travelled: np.ndarray,
    heading: np.ndarray,
    unicycle: bool,
    turn_rate: float,
) -> None:
    """Move ``robots`` along their way points ``wp[wp_next[i]:wp_end[i]]`` (cells, ``(k, d)``) by
    ``v_max * dt``, over the layers ``truth`` with the band ``k_lo..k_hi`` (:func:`move_clipped`).

    Every way point reached is dropped (``wp_next`` advances), so a robot never aims behind
    itself. A blocked move (impossible on a path planned over known-free cells, but checked) stops
    the robot, drops its remaining way points and counts a contact. ``vel`` is set to the velocity
    moved (m/s), zero when the robot has no way point left. A planar ``unicycle`` turns its
    ``heading`` in place (at ``turn_rate``, rad/s) to face each way point before it drives there,
    from the same time budget.
    """
    d = pos.shape[1]
    for k in range(robots.shape[0]):
        i = robots[k]
        budget = v_max * dt / resolution
        x = pos[i, 0]
        y = pos[i, 1]
        z = pos[i, 2] if d == 3 else 0.5
        vx = 0.0
        vy = 0.0
        vz = 0.0
        while budget > 1e-12 and wp_next[i] < wp_end[i]:
            tx = wp[wp_next[i], 0]
            ty = wp[wp_next[i], 1]
            tz = wp[wp_next[i], 2] if d == 3 else 0.5
            dist = _norm(tx - x, ty - y, tz - z, d)
            if unicycle and dist > 0:
                target = math.atan2(ty - y, tx - x)
                err = abs(math.atan2(math.sin(target - heading[i]), math.cos(target - heading[i])))
                turn_budget = budget * resolution / v_max * turn_rate  # radians left in this step
                heading[i] = _turned(heading[i], target, turn_budget)
                if err > turn_budget:
                    budget = 0.0
                    break
                budget -= err / turn_rate * v_max / resolution
            if dist <= budget:
                nx, ny, nz = tx, ty, tz
            else:
                nx = x + (tx - x) * budget / dist
                ny = y + (ty - y) * budget / dist
                nz = z + (tz - z) * budget / dist
            if dist > 0:
                vx = (tx - x) / dist * v_max
                vy = (ty - y) / dist * v_max
                vz = (tz - z) / dist * v_max
            cx, cy, cz, axes = move_clipped(truth, k_lo, k_hi, x, y, z, nx, ny, nz)
            travelled[i] += _norm(cx - x, cy - y, cz - z, d) * resolution
            x, y, z = cx, cy, cz
            if axes != 0:
                contacts[i] += 1
                wp_next[i] = wp_end[i]
                vx = 0.0
                vy = 0.0
                vz = 0.0
                break
            if dist <= budget:
                wp_next[i] += 1
                budget -= dist
            else:
                budget = 0.0
        _store(pos, vel, i, x, y, z, vx, vy, vz)


@njit(cache=True)
def stalled_robots(
    xy: np.ndarray, past: np.ndarray, active: np.ndarray, team: np.ndarray, team_has_frontier: np.ndarray,
    resolution: float, stall_distance: float, before: np.ndarray, now: np.ndarray,
) -> bool:
    """Write into ``now`` which robots are stalled (docs/model.md): active, with a frontier left
    in their sub-team's map, and closer than ``stall_distance`` [m] to where they were at ``past``
    (positions ``(n, d)`` in cells, or voxels). Returns whether that differs from ``before``."""
    changed = False
    for i in range(xy.shape[0]):
        moved = 0.0
        for k in range(xy.shape[1]):  # (hypot(0, a) = |a|: the plane's distance exactly)
            moved = math.hypot(moved, xy[i, k] - past[i, k])
        moved *= resolution
        now[i] = active[i] and team_has_frontier[team[i]] and moved < stall_distance
        changed |= now[i] != before[i]
    return changed


class PlanarMotion:
    """How the robots of a planar run move, chosen once per run: holonomic (the paper's) or a
    unicycle, with the heading's turn-rate limit ``turn_rate`` [rad/s]. The step of
    :class:`~troopers.loop.TeamLoop` calls it with the simulation (positions ``xy`` in cells,
    ``heading``, the way points, the counters) for the kernels above."""

    def __init__(self, unicycle: bool, turn_rate: float):
        self.unicycle = bool(unicycle)
        self.turn_rate = float(turn_rate)

    def follow(self, sim: Any, robots: np.ndarray) -> None:
        """Move ``robots`` along their way points."""
        cfg = sim.config
        follow_paths(as_layers(sim.truth)[0], 0, 0, sim.xy, sim.vel, sim._wp, sim._wp_next, sim._wp_end, robots,
                     cfg.v_max, cfg.dt, sim.resolution, sim.contacts, sim.travelled, sim.heading, self.unicycle,
                     self.turn_rate)

    def push(self, sim: Any, known: np.ndarray, force: np.ndarray, robots: np.ndarray, damping: float,
             guarded: bool) -> None:
        """Integrate ``force`` for ``robots`` of the map ``known``."""
        cfg = sim.config
        integrate_forces(as_layers(sim.truth)[0], as_layers(known)[0], 0, 0, sim.xy, sim.vel, force, robots, damping,
                         guarded, cfg.v_max, cfg.dt, sim.resolution, sim.contacts, sim.travelled, sim.heading,
                         self.unicycle, self.turn_rate * cfg.dt)

    def turn(self, sim: Any, action: Any, force: np.ndarray | None) -> None:
        """Turn the headings towards the motion asked for (``action``'s ``face_*`` are refused in
        the plane by the step's check)."""
        force = _NO_FORCE if force is None else force
        for team, belief in enumerate(sim.beliefs):
            if len(sim._members[team]):
                turn_headings(belief.known, sim.xy, sim.vel, sim.heading, action.follow, force, sim._wp_next,
                              sim._wp_end, sim._members[team], self.unicycle, self.turn_rate * sim.config.dt)


_NO_FORCE = np.zeros((0, 2))  # no robot is force-driven this step
