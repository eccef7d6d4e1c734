"""A field of the path distance to the closest frontier, built once and used while it is exact.

One search from all frontier cells at once (the 8-connected known-free grid is undirected) gives
every cell it reaches the next cell on a shortest path to its closest frontier cell. Knowledge
only grows, and that keeps the field's answer for a start cell ``s`` exact for as long as the
frontier cell its descent ends at is still a frontier: a path from ``s`` to a frontier cell of
a later map either stays in the cells and moves of the old map, and then ends at a cell that was
a frontier already, or leaves them, and then passes through an old frontier cell first (the
last old cell before an unknown one, or before a move whose side cell was unknown); either way
it is at least as long as the descent, which is itself still a path of known-free cells with
legal moves. So the descent is a shortest path to a closest frontier cell, in the map of now.

:class:`~troopers.planning.Planner` asks its field first and searches only when the answer has
lapsed (the field's frontier was resolved, or the start was not known yet); a field is built
only once the searches it could have saved have cost more than building it did the last time.
Late in a mission, when the closest frontier is far from most robots, this turns a search over
much of the map per new target into a walk along the path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .bitmap import bit

__all__ = ["FrontierField", "encode_field", "descend"]

SOURCE = 8  # code of a cell that was a frontier when the field was built
NONE = 255  # code of a cell the build did not reach
_ROUND_DOWN = 1.0 - 2.0**-22  # a float64 scaled by this never rounds up to float32 (relative error < 2**-24)


@njit(cache=True)
def _offset(code: int, w: int) -> int:
    """Flat offset of a direction code (right, left, down, up, then the four diagonals)."""
    if code == 0:
        return 1
    if code == 1:
        return -1
    if code == 2:
        return w
    if code == 3:
        return -w
    if code == 4:
        return w + 1
    if code == 5:
        return w - 1
    if code == 6:
        return -w + 1
    return -w - 1


@njit(cache=True)
def encode_field(parent: np.ndarray, state: np.ndarray, settled: int, w: int, out: np.ndarray,
                 dist: np.ndarray, bound: np.ndarray) -> int:
    """Write the direction code of each settled cell's parent into ``out`` (``uint8``) and its
    distance ``dist``, rounded down to ``float32``, into ``bound`` (0 where not settled); returns
    the number of settled cells."""
    n = 0
    for v in range(out.shape[0]):
        if state[v] != settled:
            out[v] = NONE
            bound[v] = 0.0
            continue
        n += 1
        bound[v] = np.float32(dist[v] * _ROUND_DOWN)
        p = parent[v]
        if p < 0:
            out[v] = SOURCE
            continue
        d = p - v
        for code in range(8):
            if _offset(code, w) == d:
                out[v] = code
                break
    return n


@njit(cache=True)
def descend(codes: np.ndarray, fr_bits: np.ndarray, start: int, w: int) -> np.ndarray:
    """Cells from ``start`` down the field to its frontier cell; empty when the field has no
    answer (``start`` was not reached, or that cell is no longer a frontier in the bitmap
    ``fr_bits``)."""
    n = 1
    v = start
    if codes[v] == NONE:
        return np.empty(0, dtype=np.int64)
    while codes[v] != SOURCE:
        v += _offset(codes[v], w)
        n += 1
    if not bit(fr_bits, v):
        return np.empty(0, dtype=np.int64)
    out = np.empty(n, dtype=np.int64)
    v = start
    for k in range(n):
        out[k] = v
        if k + 1 < n:
            v += _offset(codes[v], w)
    return out


class FrontierField:
    """A field built for one belief map (held by reference: it is exact only for that map).

    Attributes
    ----------
    known
        The ``int8`` belief array it was built from (updated in place since).
    codes
        ``uint8`` per flat cell: direction to the next cell, :data:`SOURCE` or :data:`NONE`.
    bound
        ``float32`` per flat cell: its path distance to the closest frontier when the field was
        built, rounded down (0 where the build did not reach). By the argument above it never
        exceeds the distance to a closest frontier of any later map, so it stays a lower bound,
        a heuristic for an exact A* search, after its answers have lapsed.
    size
        Cells the build settled: its cost.
    """

    def __init__(self, known: np.ndarray, codes: np.ndarray, bound: np.ndarray, size: int):
        self.known = known
        self.codes = codes
        self.bound = bound
        self.size = size
