"""MAV motion in 3-D: the heading, and the run's kinematics.

MAVs are points in voxel coordinates, moved by the kernels of the plane
(:func:`troopers.motion.integrate_forces`, :func:`troopers.motion.follow_paths`), which take a
map as layers with a flight band: troopers obey eq. (7) of Renzaglia & Martinelli (SSRR 2010),
leaders fly their way points at ``v_max``, and every move is clipped against the ground truth and
the flight band by the exact segment test :func:`~troopers.segment.segment_hit3` (a move that
would enter an occupied voxel, or leave the band or the scene, stops just inside the last free
voxel, the velocity along the crossed boundary is zeroed and the contact is counted), with the
guarded move of field-driven MAVs.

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

from ..motion import follow_paths, integrate_forces

__all__ = ["turn_heading", "MAVMotion", "YAW_RATE_DEG", "PITCH_MAX_DEG"]

YAW_RATE_DEG = 90.0  # deg/s: default turn-rate limit of the heading
PITCH_MAX_DEG = 45.0  # deg: the largest pitch a tracking camera takes
_MOVING = 1e-3  # m/s: below this speed a MAV has no direction of flight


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
        follow_paths(sim.truth, *sim.band, sim.pos, sim.vel, sim._wp, sim._wp_next, sim._wp_end, robots, cfg.v_max,
                     cfg.dt, sim.resolution, sim.contacts, sim.travelled, sim.yaw, False, 0.0)

    def push(self, sim: Any, known: np.ndarray, force: np.ndarray, robots: np.ndarray, damping: float,
             guarded: bool) -> None:
        """Integrate ``force`` for ``robots`` of the map ``known``."""
        cfg = sim.config
        integrate_forces(sim.truth, known, *sim.band, sim.pos, sim.vel, force, robots, damping, guarded, cfg.v_max,
                         cfg.dt, sim.resolution, sim.contacts, sim.travelled, sim.yaw, False, 0.0)

    def turn(self, sim: Any, action: Any, force: np.ndarray | None) -> None:
        """Turn every active MAV's heading towards what ``action`` asks it to face, or its flight."""
        nan = np.full(sim.n_robots, math.nan)
        face = nan if action.face_yaw is None else np.asarray(action.face_yaw, dtype=np.float64)
        face_pitch = nan if action.face_pitch is None else np.asarray(action.face_pitch, dtype=np.float64)
        turn_heading(sim.yaw, sim.pitch, sim.vel, face, face_pitch, np.flatnonzero(sim.active), self.yaw_rate,
                     self.yaw_rate, sim.config.dt, self.track_pitch, math.radians(PITCH_MAX_DEG))
