"""The troopers' potential field in 3-D: equations (1)-(7) of Renzaglia & Martinelli (SSRR 2010)
with 3-D distances, for a MAV team.

For a trooper at ``q`` (metres)::

    F_rep(q, q_i) = k_rep (1/rho - 1/rho0) (q - q_i) / rho^3     if rho <= rho0, else 0   (2)
    F_rep(q)      = sum over the other MAVs + the closest known obstacle point            (3)
    F_att(q)      = k_att (q_goal - q) rho_goal^2                                         (6)

exactly as in the plane (:mod:`troopers.fields`): every other active MAV within ``rho0_rob``
repels; the closest point of the closest known occupied voxel (the closest point of its cube)
within ``rho0_obs`` repels, and so do the flight band's floor and ceiling and the scene's sides,
which act as obstacles (the voxels beyond them block); the closest frontier voxel (Euclidean, to
its centre) of the sub-team's belief attracts, with the magnitude capped at ``f_att_max``; the
same singularity guards (distances floored at :data:`~troopers.fields.RHO_MIN`, each repulsive
term capped at ``f_max``) keep every value finite. The viscous term of eq. (7) is applied by the
integrator (:mod:`troopers.space.motion`).

The closest frontier voxel is found in a coarse bucket grid over the frontier list
(:class:`FrontierIndex`: buckets of :data:`BUCKET` voxels a side, rebuilt from the list when the
belief changed, in time linear in the list), searched shell by shell outward from the trooper's
bucket until no unvisited bucket can hold a closer voxel; a short list is scanned whole. The
answer is that of a scan of the whole list: the closest voxel centre, and of equally close ones
the lowest flat index.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010, section III-B (and section V, the 3-D case as future work).
O. Khatib, "Real-time obstacle avoidance for manipulators and mobile robots", IJRR 1986.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import ScenarioError
from ..fields import RHO_MIN
from ..params import FieldParams

__all__ = ["FrontierIndex", "trooper_forces3", "closest_obstacle_point3", "nearest_frontier3", "space_field_params",
           "BUCKET", "SPACE_FIELD_DEFAULTS"]

BUCKET = 8  # voxels per side of a bucket of the frontier index
_BRUTE_MAX = 256  # frontier lists up to this long are scanned whole

#: Field defaults for MAVs in a city (the planar defaults, made for 10 m rooms, scaled up): a
#: repulsion range of 6 m between MAVs and 1 m from obstacles, with the gains scaled by the
#: cube of the length scale so that attraction and repulsion balance at the same fraction of the
#: ranges as in the plane (a force of eq. (2) or (6) scales with the cube of a length).
SPACE_FIELD_DEFAULTS: dict[str, float] = {
    "k_att": 1.0 / 64.0, "k_rep_rob": 64.0, "rho0_rob": 6.0, "k_rep_obs": 4.7, "rho0_obs": 1.0,
}


def space_field_params(**overrides: float) -> FieldParams:
    """:class:`~troopers.params.FieldParams` with the 3-D defaults :data:`SPACE_FIELD_DEFAULTS`,
    overridden by ``overrides`` (validated as in the plane: e.g. ``rho0_obs < rho0_rob``; the
    repulsion of only the MAVs a sensor sees is planar so far, and refused)."""
    params = FieldParams(**{**SPACE_FIELD_DEFAULTS, **overrides})
    if params.sensed_robots_only:
        raise ScenarioError("sensed_robots_only = true: in 3-D every MAV within rho0_rob repels so far "
                            "(leave it off)")
    return params


@njit(cache=True)
def _repulse3(k: float, rho0: float, rho: float, dx: float, dy: float, dz: float,
              f_max: float) -> tuple[float, float, float]:
    r = max(rho, RHO_MIN)
    mag = min(k * (1.0 / r - 1.0 / rho0) / (r * r), f_max)
    if rho < RHO_MIN:
        return mag, 0.0, 0.0  # coincident points: push along +x, deterministically
    return mag * dx / rho, mag * dy / rho, mag * dz / rho


@njit(cache=True)
def closest_obstacle_point3(known: np.ndarray, k_lo: int, k_hi: int, x: float, y: float, z: float, win: int,
                            resolution: float) -> tuple[float, float, float, float]:
    """The closest point of a blocking voxel to ``(x, y, z)`` (voxel coordinates) among the
    voxels within ``win`` of its own: known occupied (``known == 1``), outside the scene, or
    outside the flight band ``k_lo..k_hi``. Returns the squared distance and the point, in metres
    (``inf`` when there is none)."""
    nz, ny, nx = known.shape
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
    for k in range(cz - win, cz + win + 1):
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
                if not (band_out or i < 0 or j < 0 or i >= nx or j >= ny) and known[k, j, i] != 1:
                    continue
                px = min(max(qx, i * resolution), (i + 1) * resolution)
                d2 = dyz2 + (qx - px) ** 2
                if d2 < best:
                    best = d2
                    bx = px
                    by = py
                    bz = pz
    return best, bx, by, bz


@njit(cache=True)
def _build(cells: np.ndarray, nx: int, ny: int, bnx: int, bny: int, counts: np.ndarray, starts: np.ndarray,
           items: np.ndarray) -> None:
    counts[:] = 0
    plane = nx * ny
    for k in range(cells.shape[0]):
        v = cells[k]
        z = v // plane
        y = (v - z * plane) // nx
        x = v - z * plane - y * nx
        counts[((z // BUCKET) * bny + y // BUCKET) * bnx + x // BUCKET] += 1
    s = 0
    for b in range(counts.shape[0]):
        starts[b] = s
        s += counts[b]
    starts[counts.shape[0]] = s
    fill = starts[:-1].copy()
    for k in range(cells.shape[0]):
        v = cells[k]
        z = v // plane
        y = (v - z * plane) // nx
        x = v - z * plane - y * nx
        b = ((z // BUCKET) * bny + y // BUCKET) * bnx + x // BUCKET
        items[fill[b]] = v
        fill[b] += 1


@njit(cache=True)
def _scan(items: np.ndarray, lo: int, hi: int, nx: int, plane: int, qx: float, qy: float, qz: float,
          best: float, best_v: int) -> tuple[float, int]:
    for k in range(lo, hi):
        v = items[k]
        z = v // plane
        y = (v - z * plane) // nx
        x = v - z * plane - y * nx
        d2 = (x + 0.5 - qx) ** 2 + (y + 0.5 - qy) ** 2 + (z + 0.5 - qz) ** 2
        if d2 < best or (d2 == best and v < best_v):
            best = d2
            best_v = v
    return best, best_v


@njit(cache=True)
def nearest_frontier3(items: np.ndarray, n_items: int, starts: np.ndarray, bshape: np.ndarray, nx: int, ny: int,
                      qx: float, qy: float, qz: float) -> int:
    """The frontier voxel (flat index) whose centre is closest to ``(qx, qy, qz)`` (voxel
    coordinates), of equally close ones the lowest index; -1 when there is none. ``items``,
    ``starts`` and ``bshape`` (buckets along z, y, x) are a :class:`FrontierIndex`'s."""
    plane = nx * ny
    if n_items == 0:
        return -1
    if n_items <= _BRUTE_MAX:
        return _scan(items, 0, n_items, nx, plane, qx, qy, qz, np.inf, -1)[1]
    bnz, bny, bnx = bshape[0], bshape[1], bshape[2]
    bx = min(max(int(math.floor(qx / BUCKET)), 0), bnx - 1)
    by = min(max(int(math.floor(qy / BUCKET)), 0), bny - 1)
    bz = min(max(int(math.floor(qz / BUCKET)), 0), bnz - 1)
    best = np.inf
    best_v = -1
    for ring in range(max(bnx, bny, bnz) + 1):
        if ring > 0 and best_v >= 0:
            gap = min(qx - (bx - ring + 1) * BUCKET, (bx + ring) * BUCKET - qx,
                      qy - (by - ring + 1) * BUCKET, (by + ring) * BUCKET - qy,
                      qz - (bz - ring + 1) * BUCKET, (bz + ring) * BUCKET - qz)
            if gap > 0 and gap * gap > best * (1 + 1e-9) + 1e-12:
                break
        if bx - ring < 0 and by - ring < 0 and bz - ring < 0 and bx + ring >= bnx and by + ring >= bny \
                and bz + ring >= bnz:
            break
        for k in range(max(bz - ring, 0), min(bz + ring, bnz - 1) + 1):
            for j in range(max(by - ring, 0), min(by + ring, bny - 1) + 1):
                face = k == bz - ring or k == bz + ring or j == by - ring or j == by + ring
                step = 1 if face or ring == 0 else 2 * ring
                for i in range(bx - ring, bx + ring + 1, step):
                    if i < 0 or i >= bnx:
                        continue
                    b = (k * bny + j) * bnx + i
                    if starts[b + 1] > starts[b]:
                        best, best_v = _scan(items, starts[b], starts[b + 1], nx, plane, qx, qy, qz, best, best_v)
    return best_v


class FrontierIndex:
    """A bucket grid over a frontier list, for the troopers' closest-frontier queries.

    Parameters
    ----------
    shape
        The scene's ``(nz, ny, nx)``.

    Examples
    --------
    >>> idx = FrontierIndex((4, 20, 20))
    >>> idx.rebuild(np.array([5, 20 * 20 * 3 + 19], dtype=np.int64))
    >>> idx.nearest(np.array([18.0, 0.5, 3.5]))
    1219
    """

    def __init__(self, shape: tuple[int, int, int]):
        nz, ny, nx = (int(s) for s in shape)
        self.shape = (nz, ny, nx)
        self.bshape = np.array([-(-nz // BUCKET), -(-ny // BUCKET), -(-nx // BUCKET)], dtype=np.int64)
        nb = int(np.prod(self.bshape))
        self._counts = np.zeros(nb, dtype=np.int64)
        self.starts = np.zeros(nb + 1, dtype=np.int64)
        self.items = np.empty(1024, dtype=np.int64)
        self.n = 0

    def rebuild(self, cells: np.ndarray) -> None:
        """Index the frontier voxels ``cells`` (flat indices; time linear in their number and in
        the number of buckets, ``1 / 512`` of the scene's voxels)."""
        cells = np.asarray(cells, dtype=np.int64)
        if len(cells) > len(self.items):
            self.items = np.empty(max(2 * len(self.items), len(cells)), dtype=np.int64)
        nz, ny, nx = self.shape
        _build(cells, nx, ny, int(self.bshape[2]), int(self.bshape[1]), self._counts, self.starts, self.items)
        self.n = len(cells)

    def nearest(self, q: np.ndarray) -> int:
        """The frontier voxel closest to the point ``q`` (voxel coordinates), -1 if none."""
        nz, ny, nx = self.shape
        return int(nearest_frontier3(self.items, self.n, self.starts, self.bshape, nx, ny,
                                     float(q[0]), float(q[1]), float(q[2])))


@njit(cache=True)
def trooper_forces3(
    known: np.ndarray, k_lo: int, k_hi: int,
    items: np.ndarray, n_items: int, starts: np.ndarray, bshape: np.ndarray,
    pos: np.ndarray, active: np.ndarray, troopers: np.ndarray, resolution: float,
    k_att: float, k_rep_rob: float, rho0_rob: float, k_rep_obs: float, rho0_obs: float,
    f_max: float, f_att_max: float, out: np.ndarray,
) -> None:
    """Write the field force [m/s^2] on each MAV of ``troopers`` into ``out`` (``(n, 3)``).

    ``known`` and its frontier index (``items``, ``n_items``, ``starts``, ``bshape``: see
    :class:`FrontierIndex`) are the troopers' sub-team belief; ``pos`` are all MAVs' positions in
    voxel coordinates and ``active`` says which can be sensed.

    References
    ----------
    A. Renzaglia and A. Martinelli, SSRR 2010, eqs. (1)-(6).
    """
    nz, ny, nx = known.shape
    n = pos.shape[0]
    win = int(math.ceil(rho0_obs / resolution)) + 1
    for kk in range(troopers.shape[0]):
        i = troopers[kk]
        qx = pos[i, 0] * resolution
        qy = pos[i, 1] * resolution
        qz = pos[i, 2] * resolution
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for j in range(n):
            if j == i or not active[j]:
                continue
            dx = qx - pos[j, 0] * resolution
            dy = qy - pos[j, 1] * resolution
            dz = qz - pos[j, 2] * resolution
            rho = math.sqrt(dx * dx + dy * dy + dz * dz)
            if rho <= rho0_rob:
                ax, ay, az = _repulse3(k_rep_rob, rho0_rob, rho, dx, dy, dz, f_max)
                fx += ax
                fy += ay
                fz += az
        best, bx, by, bz = closest_obstacle_point3(known, k_lo, k_hi, pos[i, 0], pos[i, 1], pos[i, 2], win, resolution)
        rho = math.sqrt(best)
        if rho <= rho0_obs:
            ax, ay, az = _repulse3(k_rep_obs, rho0_obs, rho, qx - bx, qy - by, qz - bz, f_max)
            fx += ax
            fy += ay
            fz += az
        f = nearest_frontier3(items, n_items, starts, bshape, nx, ny, pos[i, 0], pos[i, 1], pos[i, 2])
        if f >= 0:  # attraction to the closest frontier voxel, eq. (6), capped at f_att_max
            z = f // (nx * ny)
            y = (f - z * nx * ny) // nx
            x = f - z * nx * ny - y * nx
            gx = (x + 0.5) * resolution - qx
            gy = (y + 0.5) * resolution - qy
            gz = (z + 0.5) * resolution - qz
            d2 = gx * gx + gy * gy + gz * gz
            rho = math.sqrt(d2)
            scale = min(k_att * d2, f_att_max / rho) if rho > 0 else 0.0
            fx += scale * gx
            fy += scale * gy
            fz += scale * gz
        out[i, 0] = fx
        out[i, 1] = fy
        out[i, 2] = fz
