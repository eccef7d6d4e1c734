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
    a frontier cell of the sub-team's map (:mod:`troopers.belief`);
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

__all__ = ["CHANNELS", "N_CHANNELS", "write_crops", "global_state"]

#: The names of the channels of a crop, in order.
CHANNELS = ("free", "occupied", "unknown", "frontier", "robots")
N_CHANNELS = len(CHANNELS)


@njit(cache=True)
def write_crops(known: np.ndarray, shape: np.ndarray, bits: np.ndarray, lo0: int, hi0: int,
                cells: np.ndarray, robots: np.ndarray, mates: np.ndarray, crop: int, out: np.ndarray) -> None:
    """Write the crops of ``robots`` (all of one sub-team's map) into ``out[robot]``, in either
    dimension (the module docstring).

    Parameters
    ----------
    known
        The sub-team's map, flat (``int8``: -1 unknown, 0 free, 1 occupied), of ``shape``
        (row-major: ``(rows, cols)`` or ``(layers, rows, cols)``).
    bits
        Its frontier bits, flat (:attr:`~troopers.belief.BeliefMap.frontier_bits`).
    lo0, hi0
        The first axis's cells that count as inside (a voxel scene's flight band; the whole
        axis on a planar map); the others are occupied, as outside the map.
    cells
        ``float64 (n, d)`` robot positions in cell coordinates, ``x`` first.
    robots
        The robots whose crops are written.
    mates
        The robots drawn in the robots channel (a robot is never drawn in its own crop).
    crop
        The side of a crop [cells].
    out
        ``uint8 (n, N_CHANNELS, crop ** d)``, all zero where written (the crops, flat).
    """
    d = shape.shape[0]
    w = shape[d - 1]
    half = crop // 2
    origin = np.empty(d, dtype=np.int64)
    idx = np.empty(d, dtype=np.int64)
    for k in range(robots.shape[0]):
        i = robots[k]
        for a in range(d):
            origin[a] = int(math.floor(cells[i, d - 1 - a])) - half
        c0 = origin[d - 1]
        lo = min(max(0, -c0), crop)  # the part of a row inside the map along the last axis
        hi = max(min(crop, w - c0), lo)
        for q in range(out.shape[2] // crop):
            rest = q
            inside = True
            for a in range(d - 2, -1, -1):
                idx[a] = origin[a] + rest % crop
                rest //= crop
                inside = inside and 0 <= idx[a] < shape[a]
            inside = inside and lo0 <= idx[0] <= hi0
            row = q * crop
            if not inside:
                for b in range(crop):
                    out[i, 1, row + b] = 1
                continue
            line = 0  # the row's index over the leading axes, and its first cell
            for a in range(d - 1):
                line = line * shape[a] + idx[a]
            base = line * w
            for b in range(lo):  # (beyond the map's sides)
                out[i, 1, row + b] = 1
            for b in range(hi, crop):
                out[i, 1, row + b] = 1
            for b in range(lo, hi):
                c = c0 + b
                v = known[base + c]
                if v == 0:
                    out[i, 0, row + b] = 1
                    f = base + c
                    if (bits[f >> 3] >> (f & 7)) & 1:
                        out[i, 3, row + b] = 1
                elif v > 0:
                    out[i, 1, row + b] = 1
                else:
                    out[i, 2, row + b] = 1
        for m in range(mates.shape[0]):
            j = mates[m]
            if j == i:
                continue
            at = 0
            seen = True
            for a in range(d):
                p = int(math.floor(cells[j, d - 1 - a])) - origin[a]
                seen = seen and 0 <= p < crop
                at = at * crop + p
            if seen:
                out[i, 4, at] = 1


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
