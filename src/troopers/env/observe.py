"""Ego-centric map crops and the global state, built from a sub-team's belief map.

An agent's crop is the ``crop x crop`` window of its sub-team's map centred on its robot's cell
(cell ``[crop // 2, crop // 2]`` of the window), axis-aligned with the map: row 0 of the crop is
the southmost, column 0 the westmost, as in the map itself (the robots have no heading). In a
3-D scene it is the ``crop x crop x crop`` cube ``[z, y, x]`` about the MAV's voxel, layer 0 the
lowest. It has :data:`N_CHANNELS` channels of 0/1 (``uint8``):

``0`` free
    known free;
``1`` occupied
    known occupied, and everything outside the map (in 3-D also outside the flight band: the
    band's floor and ceiling block as walls do);
``2`` unknown
    not known yet;
``3`` frontier
    a frontier cell of the sub-team's map (:mod:`troopers.belief`, :mod:`troopers.space.belief`);
``4`` robots
    the cells of the other active robots of the agent's sub-team (those it shares a map with).

A crop is written by one compiled loop over its own cells, so it costs ``O(crop^d)`` per agent
and step whatever the map's size.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..belief import union_known

__all__ = ["CHANNELS", "N_CHANNELS", "write_crops", "write_crops3", "global_state"]

#: The names of the channels of a crop, in order.
CHANNELS = ("free", "occupied", "unknown", "frontier", "robots")
N_CHANNELS = len(CHANNELS)


@njit(cache=True)
def write_crops(known: np.ndarray, fr_bits: np.ndarray, xy: np.ndarray, robots: np.ndarray, mates: np.ndarray,
                out: np.ndarray) -> None:
    """Write the crops of ``robots`` (all of one sub-team's map ``known``) into ``out[robot]``.

    Parameters
    ----------
    known
        The sub-team's ``int8`` map (-1 unknown, 0 free, 1 occupied).
    fr_bits
        Its frontier bitmap (:attr:`~troopers.belief.BeliefMap.frontier_bits`).
    xy
        ``float64 (n, 2)`` robot positions in cell coordinates.
    robots
        The robots whose crops are written.
    mates
        The robots drawn in the robots channel (a robot is never drawn in its own crop).
    out
        ``uint8 (n, N_CHANNELS, crop, crop)``, all zero where written.
    """
    h, w = known.shape
    crop = out.shape[2]
    half = crop // 2
    for k in range(robots.shape[0]):
        i = robots[k]
        r0 = int(math.floor(xy[i, 1])) - half
        c0 = int(math.floor(xy[i, 0])) - half
        for a in range(crop):
            r = r0 + a
            if r < 0 or r >= h:
                out[i, 1, a, :] = 1
                continue
            for b in range(crop):
                c = c0 + b
                if c < 0 or c >= w:
                    out[i, 1, a, b] = 1
                    continue
                v = known[r, c]
                if v == 0:
                    out[i, 0, a, b] = 1
                    if (fr_bits[r, c >> 3] >> (c & 7)) & 1:
                        out[i, 3, a, b] = 1
                elif v > 0:
                    out[i, 1, a, b] = 1
                else:
                    out[i, 2, a, b] = 1
        for m in range(mates.shape[0]):
            j = mates[m]
            if j == i:
                continue
            a = int(math.floor(xy[j, 1])) - r0
            b = int(math.floor(xy[j, 0])) - c0
            if 0 <= a < crop and 0 <= b < crop:
                out[i, 4, a, b] = 1


@njit(cache=True)
def write_crops3(known: np.ndarray, bits: np.ndarray, k_lo: int, k_hi: int, pos: np.ndarray, robots: np.ndarray,
                 mates: np.ndarray, out: np.ndarray) -> None:
    """:func:`write_crops` in a voxel scene: the cubes ``out[robot]`` (``(n, N_CHANNELS, crop,
    crop, crop)``, ``[z, y, x]``) of ``robots`` in their sub-team's belief ``known`` with its flat
    frontier bits ``bits`` (:attr:`~troopers.space.belief.VoxelBelief.frontier_bits`); layers
    outside the flight band ``k_lo..k_hi`` are occupied."""
    nz, ny, nx = known.shape
    crop = out.shape[2]
    half = crop // 2
    for k in range(robots.shape[0]):
        i = robots[k]
        z0 = int(math.floor(pos[i, 2])) - half
        y0 = int(math.floor(pos[i, 1])) - half
        x0 = int(math.floor(pos[i, 0])) - half
        for a in range(crop):
            z = z0 + a
            if z < k_lo or z > k_hi or z < 0 or z >= nz:
                out[i, 1, a] = 1
                continue
            for b in range(crop):
                y = y0 + b
                if y < 0 or y >= ny:
                    out[i, 1, a, b] = 1
                    continue
                for c in range(crop):
                    x = x0 + c
                    if x < 0 or x >= nx:
                        out[i, 1, a, b, c] = 1
                        continue
                    v = known[z, y, x]
                    if v == 0:
                        out[i, 0, a, b, c] = 1
                        f = (z * ny + y) * nx + x
                        if (bits[f >> 3] >> (f & 7)) & 1:
                            out[i, 3, a, b, c] = 1
                    elif v > 0:
                        out[i, 1, a, b, c] = 1
                    else:
                        out[i, 2, a, b, c] = 1
        for m in range(mates.shape[0]):
            j = mates[m]
            if j == i:
                continue
            a = int(math.floor(pos[j, 2])) - z0
            b = int(math.floor(pos[j, 1])) - y0
            c = int(math.floor(pos[j, 0])) - x0
            if 0 <= a < crop and 0 <= b < crop and 0 <= c < crop:
                out[i, 4, a, b, c] = 1


def global_state(beliefs: list, cells: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The whole map in the crop's channels (``uint8 (N_CHANNELS, *map shape)``): what any
    sub-team knows, the frontier cells of any sub-team's map and every active robot's cell
    (``cells``: positions ``(n, d)`` in cell coordinates, ``x`` first). It costs ``O(map)``: meant
    for a central critic, not for every step of every agent."""
    known = union_known(beliefs)
    out = np.empty((N_CHANNELS, *known.shape), dtype=np.uint8)
    out[0] = known == 0
    out[1] = known == 1
    out[2] = known < 0
    out[3] = beliefs[0].frontier_map()
    for b in beliefs[1:]:
        out[3] |= b.frontier_map()
    out[4] = 0
    index = np.floor(cells[active]).astype(np.int64)[:, ::-1]  # (row, col) or (layer, row, col)
    out[(4, *index.T)] = 1
    return out
