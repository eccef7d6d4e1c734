"""MAV motion in 3-D: the damped double integrator with speed cap, a path follower, and heading.

MAVs are points in voxel coordinates. Troopers obey eq. (7) of Renzaglia & Martinelli (SSRR 2010)
with unit mass, ``dv/dt = F - nu v``, ``|v| <= v_max``, integrated by semi-implicit Euler as in
the plane (:mod:`troopers.motion`); leaders (and the ``nearest`` baseline) fly their way points
at ``v_max``. Every move is clipped against the ground truth and the flight band by the exact
segment test :func:`~troopers.space.planning.segment_hit3`: a move that would enter an occupied
voxel, or leave the band or the scene, stops just inside the last free voxel, the velocity along
the crossed boundary is zeroed and the contact is counted. Field-driven MAVs also have the
guarded move of the plane: a step is cut :data:`~troopers.motion.GUARD_M` short of the first
voxel the sub-team does not know free.

Each MAV has a heading, yaw (about z, from +x towards +y) and pitch (up positive), since its
sensor is a cone (section V of the paper: "a cone of visibility for each robot ... the
orientation of each robot has to be considered"). The heading turns towards the direction of
flight at most ``yaw_rate`` (default :data:`YAW_RATE_DEG`, 90 deg/s) and ``pitch_rate``; a MAV
that stands still keeps its heading, unless it is given a direction to face (a leader that has
reached its frontier target faces the unknown beyond it). By default the pitch stays level
(``track_pitch`` False), as a camera on a stabilised gimbal: a level cone sees the facades and
streets a MAV flies along; with ``track_pitch`` the pitch follows the climb angle, up to
``pitch_max``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from ..motion import GUARD_M
from .planning import EPS_MOVE, NO_HIT, segment_hit3

__all__ = ["move_clipped3", "integrate_forces3", "follow_paths3", "turn_heading", "MAVMotion",
           "YAW_RATE_DEG", "PITCH_MAX_DEG"]

YAW_RATE_DEG = 90.0  # deg/s: default turn-rate limit of the heading
PITCH_MAX_DEG = 45.0  # deg: the largest pitch a tracking camera takes
_EPS = 1e-6  # how far inside its last free voxel a clipped MAV stops (voxels)
_MOVING = 1e-3  # m/s: below this speed a MAV has no direction of flight


@njit(cache=True)
def move_clipped3(truth: np.ndarray, k_lo: int, k_hi: int, x0: float, y0: float, z0: float,
                  x1: float, y1: float, z1: float) -> tuple[float, float, float, int]:
    """Move from ``(x0, y0, z0)`` towards ``(x1, y1, z1)`` (voxel coordinates); stop before the
    first voxel that is occupied or outside the band ``k_lo..k_hi``. Returns the reached point and
    the blocked axes as bits (1 x, 2 y, 4 z; 0: no contact)."""
    t, axes, cx, cy, cz = segment_hit3(truth, k_lo, k_hi, x0, y0, z0, x1, y1, z1, EPS_MOVE)
    if t == NO_HIT:
        return x1, y1, z1, 0
    x = min(max(x0 + t * (x1 - x0), cx + _EPS), cx + 1 - _EPS)
    y = min(max(y0 + t * (y1 - y0), cy + _EPS), cy + 1 - _EPS)
    z = min(max(z0 + t * (z1 - z0), cz + _EPS), cz + 1 - _EPS)
    return x, y, z, axes if axes != 0 else 7


@njit(cache=True)
def integrate_forces3(
    truth: np.ndarray, known: np.ndarray, k_lo: int, k_hi: int,
    pos: np.ndarray, vel: np.ndarray, force: np.ndarray, robots: np.ndarray,
    nu: float, guarded: bool, v_max: float, dt: float, resolution: float,
    contacts: np.ndarray, travelled: np.ndarray,
) -> None:
    """One semi-implicit Euler step of ``dv/dt = F - nu v``, ``|v| <= v_max``, for ``robots``.

    ``known`` is the MAVs' sub-team belief (the guard's; ``guarded`` False turns it off). Updates
    ``pos`` (voxel coordinates), ``vel`` (m/s), ``contacts`` and ``travelled`` (metres) in place.
    """
    guard = GUARD_M / resolution
    for k in range(robots.shape[0]):
        i = robots[k]
        vx = vel[i, 0] + dt * (force[i, 0] - nu * vel[i, 0])
        vy = vel[i, 1] + dt * (force[i, 1] - nu * vel[i, 1])
        vz = vel[i, 2] + dt * (force[i, 2] - nu * vel[i, 2])
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(vz)):
            vx = vy = vz = 0.0
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed > v_max:
            vx *= v_max / speed
            vy *= v_max / speed
            vz *= v_max / speed
        x0, y0, z0 = pos[i, 0], pos[i, 1], pos[i, 2]
        x1 = x0 + vx * dt / resolution
        y1 = y0 + vy * dt / resolution
        z1 = z0 + vz * dt / resolution
        if guarded:
            t, axes, _, _, _ = segment_hit3(known, k_lo, k_hi, x0, y0, z0, x1, y1, z1, EPS_MOVE)
            if t != NO_HIT:  # stop short of what is not known free, with the velocity into it zeroed
                length = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2)
                ts = max(0.0, t - guard / length) if length > 0 else 0.0
                x1 = x0 + ts * (x1 - x0)
                y1 = y0 + ts * (y1 - y0)
                z1 = z0 + ts * (z1 - z0)
                vx = 0.0 if axes & 1 else vx
                vy = 0.0 if axes & 2 else vy
                vz = 0.0 if axes & 4 else vz
        x, y, z, axes = move_clipped3(truth, k_lo, k_hi, x0, y0, z0, x1, y1, z1)
        if axes != 0:
            contacts[i] += 1
            vx = 0.0 if axes & 1 else vx
            vy = 0.0 if axes & 2 else vy
            vz = 0.0 if axes & 4 else vz
        travelled[i] += math.sqrt((x - x0) ** 2 + (y - y0) ** 2 + (z - z0) ** 2) * resolution
        pos[i, 0] = x
        pos[i, 1] = y
        pos[i, 2] = z
        vel[i, 0] = vx
        vel[i, 1] = vy
        vel[i, 2] = vz


@njit(cache=True)
def follow_paths3(
    truth: np.ndarray, k_lo: int, k_hi: int, pos: np.ndarray, vel: np.ndarray,
    wp: np.ndarray, wp_next: np.ndarray, wp_end: np.ndarray, robots: np.ndarray,
    v_max: float, dt: float, resolution: float, contacts: np.ndarray, travelled: np.ndarray,
) -> None:
    """Fly ``robots`` along their way points ``wp[wp_next[i]:wp_end[i]]`` (voxel coordinates) by
    ``v_max * dt``.

    Every way point reached is dropped (``wp_next`` advances), so a MAV never aims behind itself.
    A blocked move (impossible on a path planned over known-free voxels, but checked) stops the
    MAV, drops its remaining way points and counts a contact. ``vel`` is set to the velocity
    flown (m/s), zero when the MAV has no way point left.
    """
    for k in range(robots.shape[0]):
        i = robots[k]
        budget = v_max * dt / resolution
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        vx = 0.0
        vy = 0.0
        vz = 0.0
        while budget > 1e-12 and wp_next[i] < wp_end[i]:
            tx, ty, tz = wp[wp_next[i], 0], wp[wp_next[i], 1], wp[wp_next[i], 2]
            d = math.sqrt((tx - x) ** 2 + (ty - y) ** 2 + (tz - z) ** 2)
            if d <= budget:
                nx, ny, nz = tx, ty, tz
            else:
                nx = x + (tx - x) * budget / d
                ny = y + (ty - y) * budget / d
                nz = z + (tz - z) * budget / d
            if d > 0:
                vx = (tx - x) / d * v_max
                vy = (ty - y) / d * v_max
                vz = (tz - z) / d * v_max
            cx, cy, cz, axes = move_clipped3(truth, k_lo, k_hi, x, y, z, nx, ny, nz)
            travelled[i] += math.sqrt((cx - x) ** 2 + (cy - y) ** 2 + (cz - z) ** 2) * resolution
            x, y, z = cx, cy, cz
            if axes != 0:
                contacts[i] += 1
                wp_next[i] = wp_end[i]
                vx = 0.0
                vy = 0.0
                vz = 0.0
                break
            if d <= budget:
                wp_next[i] += 1
                budget -= d
            else:
                budget = 0.0
        pos[i, 0] = x
        pos[i, 1] = y
        pos[i, 2] = z
        vel[i, 0] = vx
        vel[i, 1] = vy
        vel[i, 2] = vz


@njit(cache=True)
def _wrap(a: float) -> float:
    """An angle in ``(-pi, pi]``."""
    a = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))  # in [-pi, pi)
    return a + 2.0 * math.pi if a <= -math.pi else a


@njit(cache=True)
def turn_heading(
    yaw: np.ndarray, pitch: np.ndarray, vel: np.ndarray, face_yaw: np.ndarray, face_pitch: np.ndarray,
    robots: np.ndarray, yaw_rate: float, pitch_rate: float, dt: float, track_pitch: bool, pitch_max: float,
) -> None:
    """Turn the heading of ``robots`` (radians, in place) by at most ``yaw_rate * dt`` and
    ``pitch_rate * dt`` towards its goal: the direction to face where ``face_yaw`` (``face_pitch``,
    within ``+-pi/2``) is finite, else the direction of flight ``vel`` (the pitch goal is level
    unless ``track_pitch``, then the climb angle within ``+-pitch_max``); a MAV slower than 1 mm/s with
    nothing to face keeps its heading."""
    for k in range(robots.shape[0]):
        i = robots[k]
        hs = math.hypot(vel[i, 0], vel[i, 1])
        goal_yaw = yaw[i]
        goal_pitch = pitch[i]
        if math.isfinite(face_yaw[i]):
            goal_yaw = face_yaw[i]
        elif hs > _MOVING:
            goal_yaw = math.atan2(vel[i, 1], vel[i, 0])
        if math.isfinite(face_pitch[i]):
            goal_pitch = face_pitch[i]
        elif track_pitch:
            if math.hypot(hs, vel[i, 2]) > _MOVING:
                goal_pitch = math.atan2(vel[i, 2], hs)
        else:
            goal_pitch = 0.0
        if math.isfinite(face_pitch[i]):  # hovering: the sensor may look straight up or down
            goal_pitch = min(max(goal_pitch, -0.5 * math.pi), 0.5 * math.pi)
        elif track_pitch:
            goal_pitch = min(max(goal_pitch, -pitch_max), pitch_max)
        d = _wrap(goal_yaw - yaw[i])
        step = yaw_rate * dt
        yaw[i] = _wrap(yaw[i] + min(max(d, -step), step))
        d = goal_pitch - pitch[i]
        step = pitch_rate * dt
        pitch[i] = pitch[i] + min(max(d, -step), step)


class MAVMotion:
    """How the MAVs of a 3-D run move, chosen once per run: points in the flight band with a
    heading (yaw and pitch) that turns at most ``yaw_rate`` [rad/s] and a pitch that follows the
    climb when ``track_pitch``. The step of :class:`~troopers.loop.TeamLoop` calls it with the
    simulation (positions ``pos`` in voxels, ``yaw``, ``pitch``, the way points, the counters)."""

    def __init__(self, yaw_rate: float, track_pitch: bool):
        self.yaw_rate = float(yaw_rate)
        self.track_pitch = bool(track_pitch)

    def follow(self, sim: Any, robots: np.ndarray) -> None:
        """Fly ``robots`` along their way points."""
        cfg = sim.config
        follow_paths3(sim.truth, *sim.band, sim.pos, sim.vel, sim._wp, sim._wp_next, sim._wp_end, robots, cfg.v_max,
                      cfg.dt, sim.resolution, sim.contacts, sim.travelled)

    def push(self, sim: Any, known: np.ndarray, force: np.ndarray, robots: np.ndarray, damping: float,
             guarded: bool) -> None:
        """Integrate ``force`` for ``robots`` of the map ``known``."""
        cfg = sim.config
        integrate_forces3(sim.truth, known, *sim.band, sim.pos, sim.vel, force, robots, damping, guarded, cfg.v_max,
                          cfg.dt, sim.resolution, sim.contacts, sim.travelled)

    def turn(self, sim: Any, action: Any, force: np.ndarray | None) -> None:
        """Turn every active MAV's heading towards what ``action`` asks it to face, or its flight."""
        nan = np.full(sim.n_robots, math.nan)
        face = nan if action.face_yaw is None else np.asarray(action.face_yaw, dtype=np.float64)
        face_pitch = nan if action.face_pitch is None else np.asarray(action.face_pitch, dtype=np.float64)
        turn_heading(sim.yaw, sim.pitch, sim.vel, face, face_pitch, np.flatnonzero(sim.active), self.yaw_rate,
                     self.yaw_rate, sim.config.dt, self.track_pitch, math.radians(PITCH_MAX_DEG))
