"""The exact segment-against-grid test, shared by sensing, path shortening and motion, in the
plane and in space.

A segment between two points in cell coordinates (see :mod:`troopers.grid`) is traversed cell by
cell with the algorithm of Amanatides & Woo (1987). Cell boundaries are integers, so the cells a
segment passes through are computed exactly. A point belongs to the cell ``(floor(x), floor(y))``:
a segment lying along a cell boundary, such as ``(0, 2) -> (9, 2)``, runs in the cells on the
boundary's higher side (row 2, not row 1), and one ending on a boundary ends in the cell on its
higher side, whichever way it goes (that one ends in column 9, not 8). The traversal
makes exactly ``|floor(x1) - floor(x0)|`` steps in x and ``|floor(y1) - floor(y0)|`` in y, so it
always ends in the cell that contains the end point; the floating-point crossing parameters only
decide the order of the steps. They are accumulated cell by cell and can come out just past 1 for
the last crossing (``(0, 2) -> (9, 2)`` crosses ``x = 9`` at ``9 * (1 / 9) = 1.0000000000000002``),
so a stop at ``t > 1`` would miss the end cell. Where a segment passes exactly through a cell corner,
both cells beside the corner count as traversed: a point cannot slip between two obstacles that
touch only diagonally. A crossing counts as "exactly through a corner" when the two boundary crossings lie within
``corner_eps`` cells of each other. Motion and sensing use :data:`EPS_MOVE`; path validation uses
the larger :data:`EPS_PLAN`, so a planned segment is checked at least as strictly as any motion
along it (whose start point differs from the planned one by rounding) and a robot never finds its
planned way blocked at a corner. Grids are ``int8`` and a cell blocks when its value is not ``0`` (free);
this serves the ground truth (0 free, 1 occupied) and a belief map (-1 unknown, 0 free,
1 occupied) alike. Cells outside the array block.

The same traversal on three axes, :func:`segment_hit3`, walks a voxel scene ``[z, y, x]`` with
a flight band, and a planar map as a scene one layer deep (:func:`as_layers`): on one layer it
takes the planar decisions at every cell (a test compares them), so the motion of either world
is clipped by it; :func:`segment_hit` and :func:`sight_blocker` are its planar specialisations,
kept where they measure faster (path validation, line of sight: 1.5 times fewer cycles).

References
----------
J. Amanatides and A. Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["segment_hit", "segment_free", "segment_sight", "sight_blocker", "crosses_inside", "segment_hit3",
           "segment_free3", "as_layers", "NO_HIT", "EPS_MOVE", "EPS_PLAN"]

NO_HIT = 2.0  # returned as the hit parameter when nothing blocks
EPS_MOVE = 1e-9  # cells: corner tolerance of motion and sensing
EPS_PLAN = 1e-6  # cells: corner tolerance of path validation (stricter than any motion)


@njit(cache=True)
def _blocks(grid: np.ndarray, cx: int, cy: int) -> bool:
    h, w = grid.shape
    if cx < 0 or cy < 0 or cx >= w or cy >= h:
        return True
    return grid[cy, cx] != 0


@njit(cache=True)
def axis_start(p0: float, c: int, d: float) -> tuple[int, float, float]:
    """Step sign, parameter per cell and parameter of the first boundary crossing on one axis of
    a grid or voxel traversal (Amanatides & Woo 1987; :func:`segment_hit3` walks three axes with it)."""
    if d > 0:
        return 1, 1.0 / d, (c + 1 - p0) / d
    if d < 0:
        return -1, -1.0 / d, (c - p0) / d
    return 0, np.inf, np.inf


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
    sx, tdx, tmx = axis_start(x0, cx, dx)
    sy, tdy, tmy = axis_start(y0, cy, dy)
    length = math.hypot(dx, dy)
    teps = corner_eps / length if length > 0 else 0.0
    # boundary crossings left on each axis: the traversal ends in the end cell. An axis without
    # motion has none (what |ex - cx| is for finite points; a NaN end point gives no step count
    # that never ends); a step that leaves the grid ends the traversal, so it is bounded.
    kx = abs(ex - cx) if sx != 0 else 0
    ky = abs(ey - cy) if sy != 0 else 0
    while kx > 0 or ky > 0:
        if kx > 0 and ky > 0 and abs(tmx - tmy) <= teps:
            t = min(tmx, tmy)
            if _blocks(grid, cx + sx, cy) or _blocks(grid, cx, cy + sy):
                return min(t, 1.0), 2, cx, cy
            nx, ny, axis = cx + sx, cy + sy, 2
            tmx += tdx
            tmy += tdy
            kx -= 1
            ky -= 1
        elif ky == 0 or (kx > 0 and tmx < tmy):
            t = tmx
            nx, ny, axis = cx + sx, cy, 0
            tmx += tdx
            kx -= 1
        else:
            t = tmy
            nx, ny, axis = cx, cy + sy, 1
            tmy += tdy
            ky -= 1
        if skip_last and nx == ex and ny == ey:
            return NO_HIT, -1, nx, ny
        if _blocks(grid, nx, ny):
            return min(t, 1.0), axis, cx, cy
        cx, cy = nx, ny
    return NO_HIT, -1, cx, cy


@njit(cache=True)
def segment_free(grid: np.ndarray, x0: float, y0: float, x1: float, y1: float, corner_eps: float) -> bool:
    """True when no cell the segment passes through blocks (end cell included)."""
    return segment_hit(grid, x0, y0, x1, y1, False, corner_eps)[0] == NO_HIT


# Inlined (numba IR) into the sensor scan, its hot path: measured 5 % faster scans. Other kernels
# are not inlined: LLVM inlines the small ones itself, and inlining the rest multiplied the first
# run's compile time (48 s instead of 13 s for the default scenario) for no measured gain.
@njit(cache=True, inline="always")
def sight_blocker(
    grid: np.ndarray, x0: float, y0: float, cx: int, cy: int, x1: float, y1: float, ex: int, ey: int,
    corner_eps: float,
) -> int:
    """Line of sight as ``segment_hit(grid, x0, y0, x1, y1, True, corner_eps)``, specialised.

    For a caller that has the start cell ``(cx, cy)`` and the end cell ``(ex, ey)`` (``floor``
    of the coordinates) and knows that the start cell does not block. Returns -1 where
    :func:`segment_hit` returns :data:`NO_HIT` (line of sight), otherwise the flat index
    ``row * width + col`` of the blocking cell it stopped at (-2 when that cell is outside the
    grid).

    The traversal is the same and takes the same decision at every cell: the same
    floating-point values of ``tmx``/``tmy`` (same expressions, same order of accumulation), the
    same step counts per axis and the same tests in the same order. Only what cannot change the
    answer differs: no hit parameter is computed, and the corner tolerance in segment-parameter units,
    ``corner_eps / hypot(dx, dy)``, is computed only when two crossings come close enough for it
    to matter: ``ub = 4 corner_eps min(tdx, tdy)`` bounds it from above (``hypot(dx, dy)`` is at
    least ``max(|dx|, |dy|)``, ``tdx, tdy`` are the rounded ``1 / |dx|, 1 / |dy|``, and the
    factor 4 instead of 1 covers every rounding), so ``|tmx - tmy| > ub`` already means "no
    corner".
    """
    h, w = grid.shape
    dx = x1 - x0
    dy = y1 - y0
    sx, tdx, tmx = axis_start(x0, cx, dx)
    sy, tdy, tmy = axis_start(y0, cy, dy)
    ub = 4.0 * corner_eps * min(tdx, tdy)
    teps = -1.0  # not computed yet
    kx = abs(ex - cx) if sx != 0 else 0  # (bounded, as in segment_hit)
    ky = abs(ey - cy) if sy != 0 else 0
    while kx > 0 or ky > 0:
        corner = False
        if kx > 0 and ky > 0 and abs(tmx - tmy) <= ub:
            if teps < 0.0:
                length = math.hypot(dx, dy)
                teps = corner_eps / length if length > 0 else 0.0
            corner = abs(tmx - tmy) <= teps
        if corner:
            if _blocks(grid, cx + sx, cy):
                return (cy * w + cx + sx) if 0 <= cx + sx < w and 0 <= cy < h else -2
            if _blocks(grid, cx, cy + sy):
                return ((cy + sy) * w + cx) if 0 <= cx < w and 0 <= cy + sy < h else -2
            cx += sx
            cy += sy
            tmx += tdx
            tmy += tdy
            kx -= 1
            ky -= 1
        else:
            xs = ky == 0 or (kx > 0 and tmx < tmy)
            cx = cx + sx if xs else cx
            cy = cy if xs else cy + sy
            tmx = tmx + tdx if xs else tmx
            tmy = tmy if xs else tmy + tdy
            kx = kx - 1 if xs else kx
            ky = ky if xs else ky - 1
        if cx == ex and cy == ey:
            return -1
        if cx < 0 or cy < 0 or cx >= w or cy >= h:
            return -2
        if grid[cy, cx] != 0:
            return cy * w + cx
    return -1


@njit(cache=True)
def segment_sight(grid: np.ndarray, x0: float, y0: float, x1: float, y1: float, corner_eps: float) -> bool:
    """Line of sight to a cell: ``segment_hit(grid, x0, y0, x1, y1, True, corner_eps)[0] == NO_HIT``
    for every input (see :func:`sight_blocker`), at a lower cost."""
    cx = int(np.floor(x0))
    cy = int(np.floor(y0))
    if _blocks(grid, cx, cy):
        return False
    return sight_blocker(grid, x0, y0, cx, cy, x1, y1, int(np.floor(x1)), int(np.floor(y1)), corner_eps) == -1


# ------------------------------------------------------ any dimension: a map as layers
def as_layers(known: np.ndarray) -> tuple[np.ndarray, int]:
    """A map as the kernels on layers read it, ``[z, y, x]`` (a planar one as one layer, a view),
    and the window across layers to search (0 for a planar map)."""
    return (known[None], 0) if known.ndim == 2 else (known, 1)


@njit(cache=True)
def _blocks3(grid: np.ndarray, k_lo: int, k_hi: int, x: int, y: int, z: int) -> bool:
    nz, ny, nx = grid.shape
    if x < 0 or y < 0 or z < 0 or x >= nx or y >= ny or z >= nz or z < k_lo or z > k_hi:
        return True
    return grid[z, y, x] != 0


@njit(cache=True)
def segment_hit3(
    grid: np.ndarray, k_lo: int, k_hi: int,
    x0: float, y0: float, z0: float, x1: float, y1: float, z1: float, corner_eps: float, end_blocks: bool = True,
) -> tuple[float, int, int, int, int]:
    """Traverse the segment ``(x0, y0, z0) -> (x1, y1, z1)`` voxel by voxel and find the first
    blocking voxel.

    Parameters
    ----------
    grid
        ``int8`` (or bool) array ``[z, y, x]``; a non-zero voxel blocks, as do voxels outside the
        array or outside the layers ``k_lo..k_hi``. It serves the ground truth (0 free,
        1 occupied) and a belief (-1 unknown, 0 free, 1 occupied) alike.
    k_lo, k_hi
        The flight band (inclusive layer range).
    x0, y0, z0, x1, y1, z1
        End points in voxel coordinates.
    corner_eps
        Distance in voxels within which two or three boundary crossings count as one edge or
        corner crossing; then every voxel beside the edge or corner must be free too, so a point
        cannot slip between voxels that touch only along an edge or at a corner.
    end_blocks
        False: the voxel holding the end point is not tested (a line of sight to a point inside
        an obstacle, :func:`troopers.space.sensing.sight3`); the voxels beside an edge or corner
        crossed on the way into it still are.

    Returns
    -------
    t, axes, cx, cy, cz
        ``t`` is the segment parameter in ``[0, 1]`` at which the first blocking voxel is
        entered (:data:`NO_HIT` when none); ``axes`` the crossed boundaries there as bits
        (1: x, 2: y, 4: z; 7 when the start voxel blocks; 0 when nothing does); ``(cx, cy, cz)``
        the last free voxel (the end voxel when nothing blocks). As in the planar test
        (:func:`segment_hit`), the traversal makes exactly ``|floor(x1) - floor(x0)|`` steps
        in x (and likewise in y and z), so it always ends in the voxel holding the end point.

    Examples
    --------
    >>> g = np.zeros((1, 1, 4), dtype=np.int8)
    >>> g[0, 0, 2] = 1
    >>> t, axes, cx, cy, cz = segment_hit3(g, 0, 0, 0.5, 0.5, 0.5, 3.5, 0.5, 0.5, EPS_MOVE)
    >>> round(t, 6), axes, (cx, cy, cz)
    (0.5, 1, (1, 0, 0))
    """
    cx = int(np.floor(x0))
    cy = int(np.floor(y0))
    cz = int(np.floor(z0))
    if _blocks3(grid, k_lo, k_hi, cx, cy, cz):
        return 0.0, 7, cx, cy, cz
    dx = x1 - x0
    dy = y1 - y0
    dz = z1 - z0
    sx, tdx, tmx = axis_start(x0, cx, dx)
    sy, tdy, tmy = axis_start(y0, cy, dy)
    sz, tdz, tmz = axis_start(z0, cz, dz)
    length = math.hypot(math.hypot(dx, dy), dz)  # (hypot(h, 0) = h: on one layer, the planar length exactly)
    teps = corner_eps / length if length > 0 else 0.0
    kx = abs(int(np.floor(x1)) - cx) if sx != 0 else 0  # (bounded, as in segment_hit)
    ky = abs(int(np.floor(y1)) - cy) if sy != 0 else 0
    kz = abs(int(np.floor(z1)) - cz) if sz != 0 else 0
    while kx > 0 or ky > 0 or kz > 0:
        t = np.inf
        if kx > 0:
            t = tmx
        if ky > 0 and tmy < t:
            t = tmy
        if kz > 0 and tmz < t:
            t = tmz
        mx = kx > 0 and tmx - t <= teps
        my = ky > 0 and tmy - t <= teps
        mz = kz > 0 and tmz - t <= teps
        axes = (1 if mx else 0) | (2 if my else 0) | (4 if mz else 0)
        m = int(mx) + int(my) + int(mz)
        if m >= 2:  # an edge or corner crossing: the voxels beside it must be free too
            for a in range(2):
                for b in range(2):
                    for c in range(2):
                        if (a == 1 and not mx) or (b == 1 and not my) or (c == 1 and not mz):
                            continue
                        if a + b + c == 0 or a + b + c == m:
                            continue
                        if _blocks3(grid, k_lo, k_hi, cx + a * sx, cy + b * sy, cz + c * sz):
                            return min(t, 1.0), axes, cx, cy, cz
        nx = cx + sx if mx else cx
        ny = cy + sy if my else cy
        nz = cz + sz if mz else cz
        if mx:
            tmx += tdx
            kx -= 1
        if my:
            tmy += tdy
            ky -= 1
        if mz:
            tmz += tdz
            kz -= 1
        if (end_blocks or kx > 0 or ky > 0 or kz > 0) and _blocks3(grid, k_lo, k_hi, nx, ny, nz):
            return min(t, 1.0), axes, cx, cy, cz
        cx, cy, cz = nx, ny, nz
    return NO_HIT, 0, cx, cy, cz


@njit(cache=True)
def segment_free3(grid: np.ndarray, k_lo: int, k_hi: int, x0: float, y0: float, z0: float,
                  x1: float, y1: float, z1: float, corner_eps: float) -> bool:
    """True when no voxel the segment passes through blocks (end voxel included)."""
    return segment_hit3(grid, k_lo, k_hi, x0, y0, z0, x1, y1, z1, corner_eps)[0] == NO_HIT



INSIDE_MARGIN = 1e-4  # cells: how deep inside a cell a segment must pass for crosses_inside


@njit(cache=True)
def crosses_inside(x0: float, y0: float, x1: float, y1: float, bx: int, by: int) -> bool:
    """True when the segment passes through the cell ``(bx, by)`` at least :data:`INSIDE_MARGIN`
    inside its boundary, strictly between its end points.

    A cheap sufficient test for a blocked line of sight: when ``(bx, by)`` blocks and is neither
    the start nor the end cell of the segment, :func:`segment_hit` (and :func:`sight_blocker`)
    report a hit. The traversal's crossing parameters are those of the exact segment up to
    rounding (far below ``1e-9`` cells for any segment within a map of thousands of cells), and
    it merges two crossings into a corner only within its corner tolerance (at most
    :data:`EPS_PLAN`); both are far below the margin. So a stretch of the segment that deep
    inside the cell meets no cell boundary and lies in a cell the traversal enters: this one. The
    traversal cannot end before it: it ends in the end cell, which the segment reaches only after
    it has left this cell (``t < 1``), never to come back.
    Unless it stopped at an earlier blocking cell, the traversal stops here: blocked either way.
    The clipping here is rounded by about ``1e-15``, also far below the margin.
    """
    m = INSIDE_MARGIN
    dx = x1 - x0
    dy = y1 - y0
    lo = 0.0
    hi = 1.0
    if dx != 0.0:
        a = (bx + m - x0) / dx
        b = (bx + 1 - m - x0) / dx
        if a > b:
            a, b = b, a
        lo = max(lo, a)
        hi = min(hi, b)
    elif not (bx + m < x0 < bx + 1 - m):
        return False
    if dy != 0.0:
        a = (by + m - y0) / dy
        b = (by + 1 - m - y0) / dy
        if a > b:
            a, b = b, a
        lo = max(lo, a)
        hi = min(hi, b)
    elif not (by + m < y0 < by + 1 - m):
        return False
    return 0.0 < lo < hi < 1.0
