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
from .segment import as_layers

__all__ = ["FieldParams", "trooper_forces", "closest_obstacle_point", "wall_clearance", "RHO_MIN"]

RHO_MIN = 1e-3  # m: distances below this are treated as this (singularity guard)


@njit(cache=True)
def _repulse(k: float, rho0: float, rho: float, dx: float, dy: float, dz: float,
             f_max: float) -> tuple[float, float, float]:
    r = max(rho, RHO_MIN)
    mag = k * (1.0 / r - 1.0 / rho0) / (r * r)  # |(q - q_i) / rho^3| = 1 / rho^2
    mag = min(mag, f_max)
    if rho < RHO_MIN:
        return mag, 0.0, 0.0  # coincident points: push along +x, deterministically
    return mag * dx / rho, mag * dy / rho, mag * dz / rho


@njit(cache=True)
def closest_obstacle_point(occ: np.ndarray, k_lo: int, k_hi: int, x: float, y: float, z: float, win: int,
                           win_z: int, resolution: float) -> tuple[float, float, float, float]:
    """The closest point of a blocking cell to the point ``(x, y, z)`` (cell coordinates) among
    the cells within ``win`` cells of its own (``win_z`` across layers): a cell of ``occ``
    (``[z, y, x]``; a planar map is one layer deep, ``win_z`` 0) that is occupied (``== 1``),
    outside the map, or outside the layers ``k_lo..k_hi`` (a flight band's floor and ceiling).
    Returns the squared distance and the point, in metres (``inf`` when there is none)."""
    nz, ny, nx = occ.shape
    qx = x * resolution
    qy = y * resolution
    qz = z * resolution
    cx = int(math.floor(x))
    cy = int(math.floor(y))
    cz = int(math.floor(z))
    best = np.inf
    bx = 0.0
    by = 0.0
    bz = 0.0
    for k in range(cz - win_z, cz + win_z + 1):
        band_out = k < k_lo or k > k_hi or k < 0 or k >= nz
        pz = min(max(qz, k * resolution), (k + 1) * resolution)
        dz2 = (qz - pz) ** 2
        if dz2 >= best:
            continue
        for j in range(cy - win, cy + win + 1):
            py = min(max(qy, j * resolution), (j + 1) * resolution)
            dyz2 = dz2 + (qy - py) ** 2
            if dyz2 >= best:
                continue
            for i in range(cx - win, cx + win + 1):
                if not (band_out or i < 0 or j < 0 or i >= nx or j >= ny) and occ[k, j, i] != 1:
                    continue
                px = min(max(qx, i * resolution), (i + 1) * resolution)
                d2 = dyz2 + (qx - px) ** 2
                if d2 < best:
                    best = d2
                    bx = px
                    by = py
                    bz = pz
    return best, bx, by, bz


def wall_clearance(truth: np.ndarray, points: np.ndarray, resolution: float, cap: float,
                   band: tuple[int, int] | None = None) -> float:
    """The smallest distance [m] from any of ``points`` (``(k, d)`` cell coordinates) to an
    occupied cell (or in space the flight ``band``'s limits), capped at ``cap`` [m]."""
    occ, layers = as_layers(truth)
    k_lo, k_hi = band if band is not None else (0, occ.shape[0] - 1)
    return float(_clearance(occ, k_lo, k_hi, np.ascontiguousarray(points, dtype=np.float64), layers, resolution, cap))


@njit(cache=True)
def _clearance(occ: np.ndarray, k_lo: int, k_hi: int, points: np.ndarray, layers: int, resolution: float,
               cap: float) -> float:
    win = int(math.ceil(cap / resolution)) + 1
    best = cap * cap
    for k in range(points.shape[0]):
        z = points[k, 2] if points.shape[1] == 3 else 0.5
        best = min(best, closest_obstacle_point(occ, k_lo, k_hi, points[k, 0], points[k, 1], z, win, win * layers,
                                                resolution)[0])
    return math.sqrt(best)


@njit(cache=True)
def trooper_forces(
    known: np.ndarray,
    k_lo: int,
    k_hi: int,
    layers: int,
    fr_bits: np.ndarray,
    fr_list: np.ndarray,
    n_list: int,
    fr_counts: np.ndarray,
    pos: np.ndarray,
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
    """Write the field force [m/s^2] on each robot of ``troopers`` into ``out`` (``(n, d)``), in
    the plane or in space.

    ``known`` (``[z, y, x]``: a planar map one layer deep, :func:`as_layers`; ``layers`` 0 there,
    1 in space) and its frontier set (``fr_bits``, ``fr_list[:n_list]``, ``fr_counts``: see
    :attr:`~troopers.belief.BeliefMap.frontier_set`) are the troopers' sub-team map, with the
    flight band ``k_lo..k_hi``; ``pos`` are all robots' positions in cell coordinates (``(n, d)``)
    and ``active`` says which can be sensed. With ``use_sight``, robot ``j`` repels trooper ``i``
    only where ``sight[i, j]`` (the trooper's sensor sees it).
    """
    nz, ny, nx = known.shape
    n, d = pos.shape
    win = int(math.ceil(rho0_obs / resolution)) + 1
    for k in range(troopers.shape[0]):
        i = troopers[k]
        z = pos[i, 2] if d == 3 else 0.5  # (a planar robot stands in its one layer's middle)
        qx = pos[i, 0] * resolution
        qy = pos[i, 1] * resolution
        qz = z * resolution
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for j in range(n):
            if j == i or not active[j]:
                continue
            dx = qx - pos[j, 0] * resolution
            dy = qy - pos[j, 1] * resolution
            dz = qz - (pos[j, 2] if d == 3 else 0.5) * resolution
            rho = math.sqrt(dx * dx + dy * dy + dz * dz)
            if rho <= rho0_rob and (not use_sight or sight[i, j]):
                ax, ay, az = _repulse(k_rep_rob, rho0_rob, rho, dx, dy, dz, f_max)
                fx += ax
                fy += ay
                fz += az
        best, bx, by, bz = closest_obstacle_point(known, k_lo, k_hi, pos[i, 0], pos[i, 1], z, win, win * layers,
                                                  resolution)
        rho = math.sqrt(best)
        if rho <= rho0_obs:
            ax, ay, az = _repulse(k_rep_obs, rho0_obs, rho, qx - bx, qy - by, qz - bz, f_max)
            fx += ax
            fy += ay
            fz += az
        # attraction to the closest frontier cell (Euclidean), eq. (6), capped at f_att_max
        f = nearest_frontier(fr_bits, fr_list, n_list, fr_counts, nx, ny, nz, qx, qy, qz, resolution)
        if f >= 0:
            cz = f // (nx * ny)
            cy = (f - cz * nx * ny) // nx
            gx = (f - cz * nx * ny - cy * nx + 0.5) * resolution - qx
            gy = (cy + 0.5) * resolution - qy
            gz = (cz + 0.5) * resolution - qz
            best = gx * gx + gy * gy + gz * gz
            rho = math.sqrt(best)
            scale = min(k_att * best, f_att_max / rho) if rho > 0 else 0.0
            fx += scale * gx
            fy += scale * gy
            fz += scale * gz
        out[i, 0] = fx
        out[i, 1] = fy
        if d == 3:
            out[i, 2] = fz
