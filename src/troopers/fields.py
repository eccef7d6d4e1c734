"""Potential-field forces on troopers, equations (1)-(7) of Renzaglia & Martinelli (SSRR 2010).

For a trooper at ``q`` (metres)::

    F_rep(q, q_i) = k_rep (1/rho - 1/rho0) (q - q_i) / rho^3     if rho <= rho0, else 0   (2)
    F_rep(q)      = sum over the other robots + the closest known obstacle point          (3)
    F_att(q)      = k_att (q_goal - q) rho_goal^2                                         (6)

with separate ``k_rep``, ``rho0`` for robots and for obstacles (``rho0_obs << rho0_rob``, eq. 4),
``q_goal`` the closest frontier cell (Euclidean) of the trooper's own sub-team map, and the
viscous term ``-nu v`` of eq. (7) applied by the integrator (:mod:`troopers.motion`). Robots are
repelled by every other active robot, leaders included, and by the closest point of any known
occupied cell (or the map's edge) within ``rho0_obs``. The singularity at ``rho -> 0`` is guarded:
distances are floored at :data:`RHO_MIN` and every repulsive term is capped at ``f_max``, so no
NaN or infinity can arise. The attraction keeps the direction and law of eq. (6) but its magnitude
saturates at ``f_att_max``: with the speed cap any force above ``nu v_max`` already saturates the
speed, and a bounded pull lets the obstacle repulsion win near a wall however far the frontier is,
so troopers do not touch walls.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010, section III-B.
O. Khatib, "Real-time obstacle avoidance for manipulators and mobile robots", IJRR 1986.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .belief import nearest_frontier
from .params import FieldParams

__all__ = ["FieldParams", "trooper_forces", "closest_obstacle_point", "wall_clearance", "RHO_MIN"]

RHO_MIN = 1e-3  # m: distances below this are treated as this (singularity guard)


@njit(cache=True)
def _repulse(k: float, rho0: float, rho: float, dx: float, dy: float, f_max: float) -> tuple[float, float]:
    r = max(rho, RHO_MIN)
    mag = k * (1.0 / r - 1.0 / rho0) / (r * r)  # |(q - q_i) / rho^3| = 1 / rho^2
    mag = min(mag, f_max)
    if rho < RHO_MIN:
        return mag, 0.0  # coincident points: push along +x, deterministically
    return mag * dx / rho, mag * dy / rho


@njit(cache=True)
def closest_obstacle_point(occ: np.ndarray, x: float, y: float, win: int, resolution: float) -> tuple[float, float, float]:
    """The closest point of an occupied cell (``occ == 1``; cells outside the map count) to the
    point ``(x, y)`` (cell coordinates) among the cells within ``win`` cells of its own: the
    squared distance and the point, in metres (``inf`` when there is none)."""
    h, w = occ.shape
    qx = x * resolution
    qy = y * resolution
    cx = int(math.floor(x))
    cy = int(math.floor(y))
    best = np.inf
    bx = 0.0
    by = 0.0
    for r in range(cy - win, cy + win + 1):
        for c in range(cx - win, cx + win + 1):
            if 0 <= r < h and 0 <= c < w and occ[r, c] != 1:
                continue
            px = min(max(qx, c * resolution), (c + 1) * resolution)
            py = min(max(qy, r * resolution), (r + 1) * resolution)
            d2 = (qx - px) ** 2 + (qy - py) ** 2
            if d2 < best:
                best = d2
                bx = px
                by = py
    return best, bx, by


@njit(cache=True)
def wall_clearance(truth: np.ndarray, points: np.ndarray, resolution: float, cap: float) -> float:
    """The smallest distance [m] from any of ``points`` (``(k, 2)`` cell coordinates) to an
    occupied cell, capped at ``cap`` [m]."""
    win = int(math.ceil(cap / resolution)) + 1
    out = cap
    for k in range(points.shape[0]):
        out = min(out, math.sqrt(closest_obstacle_point(truth, points[k, 0], points[k, 1], win, resolution)[0]))
    return out


@njit(cache=True)
def trooper_forces(
    known: np.ndarray,
    fr_bits: np.ndarray,
    fr_list: np.ndarray,
    n_list: int,
    fr_counts: np.ndarray,
    xy: np.ndarray,
    active: np.ndarray,
    troopers: np.ndarray,
    resolution: float,
    k_att: float,
    k_rep_rob: float,
    rho0_rob: float,
    k_rep_obs: float,
    rho0_obs: float,
    f_max: float,
    f_att_max: float,
    sight: np.ndarray,
    use_sight: bool,
    out: np.ndarray,
) -> None:
    """Write the field force [m/s^2] on each robot of ``troopers`` into ``out``.

    ``known`` and its frontier set (``fr_bits``, ``fr_list[:n_list]``, ``fr_counts``: see
    :attr:`~troopers.belief.BeliefMap.frontier_set`) are the troopers' sub-team map; ``xy`` are all robots'
    positions in cell coordinates and ``active`` says which can be sensed. With ``use_sight``, robot
    ``j`` repels trooper ``i`` only where ``sight[i, j]`` (the trooper's sensor sees it).
    """
    h, w = known.shape
    n = xy.shape[0]
    win = int(math.ceil(rho0_obs / resolution)) + 1
    for k in range(troopers.shape[0]):
        i = troopers[k]
        qx = xy[i, 0] * resolution
        qy = xy[i, 1] * resolution
        fx = 0.0
        fy = 0.0
        for j in range(n):
            if j == i or not active[j]:
                continue
            dx = qx - xy[j, 0] * resolution
            dy = qy - xy[j, 1] * resolution
            rho = math.sqrt(dx * dx + dy * dy)
            if rho <= rho0_rob and (not use_sight or sight[i, j]):
                ax, ay = _repulse(k_rep_rob, rho0_rob, rho, dx, dy, f_max)
                fx += ax
                fy += ay
        best, bx, by = closest_obstacle_point(known, xy[i, 0], xy[i, 1], win, resolution)
        rho = math.sqrt(best)
        if rho <= rho0_obs:
            ax, ay = _repulse(k_rep_obs, rho0_obs, rho, qx - bx, qy - by, f_max)
            fx += ax
            fy += ay
        # attraction to the closest frontier cell (Euclidean), eq. (6)
        f = nearest_frontier(fr_bits, fr_list, n_list, fr_counts, h, w, qx, qy, resolution)
        if f >= 0:
            gx = (f % w + 0.5) * resolution
            gy = (f // w + 0.5) * resolution
            best = (gx - qx) ** 2 + (gy - qy) ** 2
            rho = math.sqrt(best)
            scale = min(k_att * best, f_att_max / rho) if rho > 0 else 0.0
            fx += scale * (gx - qx)
            fy += scale * (gy - qy)
        out[i, 0] = fx
        out[i, 1] = fy
