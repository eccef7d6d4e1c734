"""The one exact segment-against-grid test, shared by sensing, path shortening and motion.

A segment between two points in cell coordinates (see :mod:`troopers.grid`) is traversed cell by
cell with the algorithm of Amanatides & Woo (1987). Cell boundaries are integers, so the cells a
segment passes through are computed exactly. Where a segment passes exactly through a cell corner,
both cells beside the corner count as traversed: a point cannot slip between two obstacles that
touch only diagonally. A crossing counts as "exactly through a corner" when the two boundary crossings lie within
``corner_eps`` cells of each other. Motion and sensing use :data:`EPS_MOVE`; path validation uses
the larger :data:`EPS_PLAN`, so a planned segment is checked at least as strictly as any motion
along it (whose start point differs from the planned one by rounding) and a robot never finds its
planned way blocked at a corner. Grids are ``int8`` and a cell blocks when its value is not ``0`` (free);
this serves the ground truth (0 free, 1 occupied) and a belief map (-1 unknown, 0 free,
1 occupied) alike. Cells outside the array block.

References
----------
J. Amanatides and A. Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["segment_hit", "segment_free", "NO_HIT", "EPS_MOVE", "EPS_PLAN"]

NO_HIT = 2.0  # returned as the hit parameter when nothing blocks
EPS_MOVE = 1e-9  # cells: corner tolerance of motion and sensing
EPS_PLAN = 1e-6  # cells: corner tolerance of path validation (stricter than any motion)


@njit(cache=True, inline="always")
def _blocks(grid: np.ndarray, cx: int, cy: int) -> bool:
    h, w = grid.shape
    if cx < 0 or cy < 0 or cx >= w or cy >= h:
        return True
    return grid[cy, cx] != 0


@njit(cache=True)
def segment_hit(
    grid: np.ndarray, x0: float, y0: float, x1: float, y1: float, skip_last: bool, corner_eps: float
) -> tuple[float, int, int, int]:
    """Traverse the segment ``(x0, y0) -> (x1, y1)`` and find the first blocking cell.

    Parameters
    ----------
    grid
        ``int8`` array ``[row, col]``; non-zero cells block.
    x0, y0, x1, y1
        Segment end points in cell coordinates.
    skip_last
        When True the cell containing the end point is not tested (line of sight to a cell).
    corner_eps
        Distance in cells within which two boundary crossings count as one corner crossing.

    Returns
    -------
    t, axis, cx, cy
        ``t`` is the segment parameter in ``[0, 1]`` at which the first blocking cell is
        entered (:data:`NO_HIT` when none), ``axis`` the boundary crossed there (0: a vertical
        cell boundary, so the x motion is blocked; 1: horizontal; 2: a corner; -1: the start cell
        blocks or nothing does), and ``(cx, cy)`` the last free cell before the hit (the end
        cell when nothing blocks).
    """
    cx = int(np.floor(x0))
    cy = int(np.floor(y0))
    ex = int(np.floor(x1))
    ey = int(np.floor(y1))
    if _blocks(grid, cx, cy):
        return 0.0, -1, cx, cy
    dx = x1 - x0
    dy = y1 - y0
    inf = np.inf
    if dx > 0:
        sx = 1
        tdx = 1.0 / dx
        tmx = (cx + 1 - x0) / dx
    elif dx < 0:
        sx = -1
        tdx = -1.0 / dx
        tmx = (cx - x0) / dx
    else:
        sx = 0
        tdx = inf
        tmx = inf
    if dy > 0:
        sy = 1
        tdy = 1.0 / dy
        tmy = (cy + 1 - y0) / dy
    elif dy < 0:
        sy = -1
        tdy = -1.0 / dy
        tmy = (cy - y0) / dy
    else:
        sy = 0
        tdy = inf
        tmy = inf
    length = math.hypot(dx, dy)
    teps = corner_eps / length if length > 0 else 0.0
    n_left = abs(ex - cx) + abs(ey - cy) + 2
    while (cx != ex or cy != ey) and n_left > 0:
        n_left -= 1
        if abs(tmx - tmy) <= teps and sx != 0 and sy != 0:
            t = min(tmx, tmy)
            if t > 1.0:
                break
            if _blocks(grid, cx + sx, cy) or _blocks(grid, cx, cy + sy):
                return t, 2, cx, cy
            nx, ny, axis = cx + sx, cy + sy, 2
            tmx += tdx
            tmy += tdy
        elif tmx < tmy:
            t = tmx
            if t > 1.0:
                break
            nx, ny, axis = cx + sx, cy, 0
            tmx += tdx
        else:
            t = tmy
            if t > 1.0:
                break
            nx, ny, axis = cx, cy + sy, 1
            tmy += tdy
        if skip_last and nx == ex and ny == ey:
            return NO_HIT, -1, nx, ny
        if _blocks(grid, nx, ny):
            return t, axis, cx, cy
        cx, cy = nx, ny
    return NO_HIT, -1, cx, cy


@njit(cache=True)
def segment_free(grid: np.ndarray, x0: float, y0: float, x1: float, y1: float, corner_eps: float) -> bool:
    """True when no cell the segment passes through blocks (end cell included)."""
    return segment_hit(grid, x0, y0, x1, y1, False, corner_eps)[0] == NO_HIT
