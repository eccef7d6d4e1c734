"""Ego-centric map crops and the global state, built from a sub-team's belief map.

An agent's crop is the ``crop x crop`` window of its sub-team's map centred on its robot's cell
(cell ``[crop // 2, crop // 2]`` of the window), axis-aligned with the map: row 0 of the crop is
the southmost, column 0 the westmost, as in the map itself (the robots have no heading). It has
:data:`N_CHANNELS` channels of 0/1 (``uint8``):

``0`` free
    known free;
``1`` occupied
    known occupied, and everything outside the map;
``2`` unknown
    not known yet;
``3`` frontier
    a frontier cell of the sub-team's map (:mod:`troopers.belief`);
``4`` robots
    the cells of the other active robots of the agent's sub-team (those it shares a map with).

A crop is written by one compiled loop over its own cells, so it costs ``O(crop^2)`` per agent
and step whatever the map's size.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..belief import union_known
from ..bitmap import unpack

__all__ = ["CHANNELS", "N_CHANNELS", "write_crops", "global_state"]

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


def global_state(beliefs: list, xy: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The whole map in the crop's channels (``uint8 (N_CHANNELS, rows, cols)``): what any
    sub-team knows, the frontier cells of any sub-team's map and every active robot's cell.
    It costs ``O(map)``: meant for a central critic, not for every step of every agent."""
    known = union_known(beliefs)
    h, w = known.shape
    bits = beliefs[0].frontier_bits.copy()
    for b in beliefs[1:]:
        bits |= b.frontier_bits
    out = np.empty((N_CHANNELS, h, w), dtype=np.uint8)
    out[0] = known == 0
    out[1] = known == 1
    out[2] = known < 0
    out[3] = unpack(bits, w)
    out[4] = 0
    cells = np.floor(xy[active]).astype(np.int64)
    out[4, cells[:, 1], cells[:, 0]] = 1
    return out
