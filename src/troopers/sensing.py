"""Line-of-sight range sensor (docs/model.md; Renzaglia & Martinelli 2010, section II).

A cell is sensed by a robot when its centre lies within the sensor radius and the segment from the
robot to that centre crosses no occupied cell (the exact test of :mod:`troopers.segment`). An
occupied cell is sensed (as occupied) also when the middle of one of its faces turned towards the
robot is in line of sight (aimed :data:`FACE_INSET` inside the face, so that rays grazing along
a wall do not count): that is the wall surface a range sensor's rays hit, and it lets a
robot see a wall it runs along at a grazing angle, whose cell centres lie behind their
neighbours. The 8 cells touching the robot's own are always sensed, so a frontier that a robot
reaches is resolved.

The scan splits the disc around the robot's cell into four quarters (up, down, left, right: the
cells whose row, or column, offset is the larger one) and sweeps each outward, one row (or column)
at a time. Every obstacle met casts a *shadow*: the range of directions through its square shrunk
by :data:`SHADOW_MARGIN` (a run of adjacent obstacles in a row casts one, of their common
rectangle). A line of sight whose direction lies strictly inside a shadow cast by a nearer row
passes that deep inside an obstacle before it ends, so the exact traversal reports it blocked
(the guarantee of :func:`~troopers.segment.crosses_inside`). The shadows of the rows swept so far
are kept merged and sorted; a cell whose aim points (its centre; for an obstacle the whole square
:data:`FACE_INSET` inside its faces) all lie strictly inside one merged shadow is hidden and is
not visited: each row skips such cells as whole spans, computed from the shadow's bounds. Of the
other cells, a scan looks only at those that are occupied (they cast the shadows) or that the
robot has not sensed yet (they are tested): a bitmap of these cells over the disc, built per scan
64 cells at a time from the map and the robot's sensed bits (and transposed for the column
sweeps), lets a sweep jump over free cells sensed before. A cell not skipped and not sensed before
is tested exactly as always (:func:`~troopers.segment.sight_blocker`; an obstacle through
``_wall_in_sight``). So the sensed cells are exactly those of tracing every line of sight, and a
scan's cost follows what is in view (the walls in sight, the cells newly seen, the rims of the
shadows, and a few operations per line of the disc), never the hidden part of the disc nor the
map.

The new cells of each robot are reported in row-major order (ascending flat index), the order of
a plain row-by-row scan, robot after robot.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir as llvm_ir
from numba import njit, types
from numba.cpython.unsafe.numbers import trailing_zeros
from numba.extending import intrinsic

from .segment import EPS_MOVE, INSIDE_MARGIN, crosses_inside, sight_blocker

__all__ = ["sense", "PlanarSensor", "scan_counts", "visible_cells_oracle", "traced_cells", "disc_cell_count", "in_cone",
           "FACE_INSET", "SHADOW_MARGIN"]


FACE_INSET = 0.05  # cells: how far inside a face the sensor aims at it (no grazing-angle hits)
# cells: how far an obstacle's square is shrunk for its shadow: crosses_inside's margin, plus room
# for the rounding of the shadow's bounds (below 1e-12 cells on any map), so that a direction
# inside a shadow passes at least INSIDE_MARGIN inside the obstacle
SHADOW_MARGIN = INSIDE_MARGIN + 1e-6


@njit(cache=True, inline="always")
def in_cone(dx: float, dy: float, hx: float, hy: float, half: float) -> bool:
    """Whether the direction ``(dx, dy)`` lies within ``half`` (radians) of the heading ``(hx, hy)``
    (a unit vector): the cone sensor's angular test, on the angle ``atan2(|cross|, dot)``."""
    return math.atan2(abs(hx * dy - hy * dx), hx * dx + hy * dy) <= half


@njit(cache=True)
def _clear(truth: np.ndarray, x: float, y: float, cx: int, cy: int, tx: float, ty: float, c: int, r: int) -> bool:
    """``segment_hit(truth, x, y, tx, ty, True, EPS_MOVE)`` finds nothing, for an aim point
    ``(tx, ty)`` inside the cell ``[r, c]`` seen from ``(x, y)`` in the free cell ``(cx, cy)``."""
    return sight_blocker(truth, x, y, cx, cy, tx, ty, c, r, EPS_MOVE) == -1


@njit(cache=True, inline="always")
def _exposed_faces(truth: np.ndarray, x: float, y: float, r: int, c: int) -> tuple[bool, bool, bool, bool]:
    """Which faces of the obstacle ``[r, c]`` have free space behind them and turn to ``(x, y)``."""
    h, w = truth.shape
    left = x < c and c > 0 and truth[r, c - 1] == 0
    right = x > c + 1 and c < w - 1 and truth[r, c + 1] == 0
    below = y < r and r > 0 and truth[r - 1, c] == 0
    above = y > r + 1 and r < h - 1 and truth[r + 1, c] == 0
    return left, right, below, above


@njit(cache=True)
def _line_hidden(x: float, y: float, tx: float, ty: float, w: int, b0: int, b1: int, b2: int) -> bool:
    """One of the obstacles ``b0``, ``b1``, ``b2`` (flat indices; -1: none) lies across the line
    from ``(x, y)`` to ``(tx, ty)`` (:func:`crosses_inside`)."""
    return ((b0 >= 0 and crosses_inside(x, y, tx, ty, b0 % w, b0 // w))
            or (b1 >= 0 and crosses_inside(x, y, tx, ty, b1 % w, b1 // w))
            or (b2 >= 0 and crosses_inside(x, y, tx, ty, b2 % w, b2 // w)))


@njit(cache=True)
def _wall_in_sight(truth: np.ndarray, x: float, y: float, cx: int, cy: int, r: int, c: int, hx: float = 1.0,
                   hy: float = 0.0, half: float = math.pi) -> int:
    """Line of sight from ``(x, y)`` (in the free cell ``(cx, cy)``) to the obstacle ``[r, c]``:
    to its centre or to a point just inside the middle of an exposed face (one with free space
    behind it) turned towards the robot; for a cone sensor (``half < pi``), only to those of these
    points in the cone. An obstacle with no exposed face is the inside of a wall: never seen, not
    traced. Returns -1 when in sight, otherwise the cell that blocked the line to the centre (a
    flat index; -2: none to remember). (Not inlined: the scan loop stays small and fast; it tests
    for a wall's inside itself, and most obstacle cells are inside walls.)"""
    left, right, below, above = _exposed_faces(truth, x, y, r, c)
    if not (left or right or below or above):
        return -2
    cone = half < math.pi
    b = sight_blocker(truth, x, y, cx, cy, c + 0.5, r + 0.5, c, r, EPS_MOVE)
    if b == -1 and (not cone or in_cone(c + 0.5 - x, r + 0.5 - y, hx, hy, half)):
        return -1
    # a face's line is traced only when the centre's blocker does not lie across it as well
    w = truth.shape[1]
    none = np.int64(-1)  # (typed, not a literal: one compiled _line_hidden serves every call)
    fin = FACE_INSET
    if ((left and (not cone or in_cone(c + fin - x, r + 0.5 - y, hx, hy, half))
         and not _line_hidden(x, y, c + fin, r + 0.5, w, b, none, none)
         and _clear(truth, x, y, cx, cy, c + fin, r + 0.5, c, r))
            or (right and (not cone or in_cone(c + 1 - fin - x, r + 0.5 - y, hx, hy, half))
                and not _line_hidden(x, y, c + 1 - fin, r + 0.5, w, b, none, none)
                and _clear(truth, x, y, cx, cy, c + 1 - fin, r + 0.5, c, r))
            or (below and (not cone or in_cone(c + 0.5 - x, r + fin - y, hx, hy, half))
                and not _line_hidden(x, y, c + 0.5, r + fin, w, b, none, none)
                and _clear(truth, x, y, cx, cy, c + 0.5, r + fin, c, r))
            or (above and (not cone or in_cone(c + 0.5 - x, r + 1 - fin - y, hx, hy, half))
                and not _line_hidden(x, y, c + 0.5, r + 1 - fin, w, b, none, none)
                and _clear(truth, x, y, cx, cy, c + 0.5, r + 1 - fin, c, r))):
        return -1
    return b if b != -1 else -2


@njit(cache=True)
def _wall_in_cone_oracle(truth: np.ndarray, x: float, y: float, cx: int, cy: int, r: int, c: int, hx: float,
                         hy: float, half: float) -> bool:
    """The cone sensor's rule for the obstacle ``[r, c]``, plainly: one of its aim points (the
    centre, the exposed faces' points) lies in the cone and in line of sight."""
    left, right, below, above = _exposed_faces(truth, x, y, r, c)
    if not (left or right or below or above):
        return False
    fin = FACE_INSET
    px = (c + 0.5, c + fin, c + 1 - fin, c + 0.5, c + 0.5)
    py = (r + 0.5, r + 0.5, r + 0.5, r + fin, r + 1 - fin)
    use = (True, left, right, below, above)
    for k in range(5):
        if use[k] and in_cone(px[k] - x, py[k] - y, hx, hy, half) and _clear(truth, x, y, cx, cy, px[k], py[k], c, r):
            return True
    return False


@njit(cache=True)
def _take(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach_free: np.ndarray, bits: np.ndarray,
          own_count: np.ndarray, i: int, r: int, c: int, new_cells: np.ndarray, acc: np.ndarray) -> None:
    """Robot ``i`` senses ``[r, c]``, which it had not sensed before: its bit (``bits``, its rows of
    the own-sensed bit set) and count, the belief (a new cell goes to ``new_cells``) and ``seen``;
    ``acc`` counts new cells, newly seen and newly explored ones."""
    bits[r, c >> 3] |= np.uint8(1 << (c & 7))
    own_count[i] += 1
    if belief[r, c] < 0:
        belief[r, c] = truth[r, c]
        new_cells[acc[0]] = r * truth.shape[1] + c
        acc[0] += 1
    if seen[r, c] == 0:
        seen[r, c] = 1
        acc[1] += 1
        if reach_free[r, c]:
            acc[2] += 1


_SLOPE_CAP = 1e12  # |direction slope| of a quarter's pseudo-shadow ends (cells of a quarter stay far below)
_CONE_MARGIN = 1e-9  # radians: the pseudo-shadows end this far inside the directions out of the cone


@njit(cache=True)
def _cone_shadows(axis: int, sign: int, heading: float, half: float, out: np.ndarray) -> int:
    """The directions of one quarter's sweep (:func:`_sweep`) that lie out of the cone of ``half``
    (radians) about ``heading``, as open ranges of the slope ``secondary / primary`` shrunk by
    :data:`_CONE_MARGIN`, sorted, into ``out[0, :]`` (lower bounds) and ``out[1, :]``; returns
    how many (at most 2). A cell whose aim points all lie strictly inside one is out of the cone,
    so the sweep treats these ranges as shadows and skips it."""
    if axis == 0:  # the quarter's primary axis: its angle, and whether the slope turns clockwise
        alpha = 0.5 * math.pi * sign
        sigma = -sign
    else:
        alpha = 0.0 if sign > 0 else math.pi
        sigma = sign
    delta = heading - alpha
    delta = math.atan2(math.sin(delta), math.cos(delta))
    lim = 0.5 * math.pi
    ins = np.empty((3, 2))  # the cone's directions in u = sigma * atan(slope), within (-lim, lim)
    n_in = 0
    for k in range(-1, 2):
        a = max(delta - half + 2.0 * math.pi * k, -lim)
        b = min(delta + half + 2.0 * math.pi * k, lim)
        if a <= b:
            ins[n_in, 0] = a
            ins[n_in, 1] = b
            n_in += 1
    gaps = np.empty((3, 2))
    n_gap = 0
    lo = -lim
    for k in range(n_in):  # (ins is sorted by k: the intervals are disjoint, half < pi)
        if ins[k, 0] > lo:
            gaps[n_gap, 0] = lo
            gaps[n_gap, 1] = ins[k, 0]
            n_gap += 1
        lo = max(lo, ins[k, 1])
    if lo < lim:
        gaps[n_gap, 0] = lo
        gaps[n_gap, 1] = lim
        n_gap += 1
    n = 0
    for q in range(n_gap):
        k = q if sigma > 0 else n_gap - 1 - q  # sorted by slope
        a = gaps[k, 0] * sigma
        b = gaps[k, 1] * sigma
        if a > b:
            a, b = b, a
        a += _CONE_MARGIN
        b -= _CONE_MARGIN
        if a >= b:
            continue
        out[0, n] = max(math.tan(a), -_SLOPE_CAP) if a > -lim + _CONE_MARGIN else -_SLOPE_CAP
        out[1, n] = min(math.tan(b), _SLOPE_CAP) if b < lim - _CONE_MARGIN else _SLOPE_CAP
        n += 1
    return n


@njit(cache=True)
def _run_shadow(truth: np.ndarray, axis: int, line: int, side0: int, ja: int, jb: int, g: float, pm0: float,
                pm1: float) -> tuple[float, float]:
    """The shadow of the obstacles ``ja .. jb`` (secondary offsets from ``side0``) of the swept line,
    one more on each side where that one is occupied too (it may lie in a skipped span): the
    open range of directions ``secondary / primary`` through their rectangle shrunk by
    :data:`SHADOW_MARGIN`, whose primary extent (shrunk) is ``[pm0, pm1]``, ``pm0 > 0``."""
    n_side = truth.shape[1] if axis == 0 else truth.shape[0]
    for k in (side0 + ja - 1, side0 + jb + 1):
        if 0 <= k < n_side and (truth[line, k] if axis == 0 else truth[k, line]) != 0:
            if k < side0 + ja:
                ja -= 1
            else:
                jb += 1
    s0 = ja - g + SHADOW_MARGIN
    s1 = jb + 1 - g - SHADOW_MARGIN
    lo = s0 / pm1 if s0 >= 0.0 else s0 / pm0
    hi = s1 / pm0 if s1 >= 0.0 else s1 / pm1
    return lo, hi


@intrinsic
def _load8(typingctx, arr, r, c):
    """The 8 bytes of the 2-d 8-bit array ``arr`` from ``[r, c]`` on, as one ``uint64`` (one
    unaligned load; byte ``k`` is ``arr[r, c + k]`` on a little-endian machine, as all that numba
    targets here are). The caller checks that the row holds them and that a row's items are
    adjacent."""
    if not (isinstance(arr, types.Array) and arr.ndim == 2 and arr.dtype.bitwidth == 8):
        return None
    sig = types.uint64(arr, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        stride0 = builder.extract_value(ary.strides, 0)
        offset = builder.add(builder.mul(args[1], stride0), args[2])
        ptr = builder.gep(builder.bitcast(ary.data, llvm_ir.IntType(8).as_pointer()), [offset])
        return builder.load(builder.bitcast(ptr, llvm_ir.IntType(64).as_pointer()), align=1)

    return sig, codegen


_ONES = np.uint64(0x0101010101010101)
_PACK = np.uint64(0x0102040810204080)
_TRANSPOSE_MASKS = np.array([0x00000000FFFFFFFF, 0x0000FFFF0000FFFF, 0x00FF00FF00FF00FF, 0x0F0F0F0F0F0F0F0F,
                             0x3333333333333333, 0x5555555555555555], dtype=np.uint64)


@njit(cache=True)
def _mark_interesting(truth: np.ndarray, bits: np.ndarray, cx: int, cy: int, ir: int, rlo: np.ndarray,
                      rhi: np.ndarray, out: np.ndarray) -> None:
    """The bitmap ``out`` of the cells the sweeps look at: those occupied or not yet sensed by the
    robot (``bits``: its rows of sensed bits), in the disc (rows ``rlo .. rhi`` of
    :func:`_disc_spans`) or touching the robot's cell, and 2 cells beside them; row ``r - cy + ir + 2``, bit ``c - cx + ir + 2``
    for the cell ``[r, c]``. A word's 64 cells are read as 8 loads of 8 map cells and one load of
    their 64 sensed bits, where the map allows."""
    w = truth.shape[1]
    nb = bits.shape[1]
    fast = truth.strides[1] == 1 and bits.strides[1] == 1
    all_ones = ~np.uint64(0)
    c_base = cx - ir - 2
    out[:] = 0
    for k in range(2 * ir + 1):
        lo_c = rlo[k]
        hi_c = rhi[k]
        if abs(k - ir) <= 1:  # the cells touching the robot's: in the scan even out of the disc
            lo_c = min(lo_c, cx - 1)
            hi_c = max(hi_c, cx + 1)
        elif lo_c > hi_c:
            continue
        r = cy - ir + k
        if r < 0 or r >= truth.shape[0]:
            continue
        kr = k + 2
        p_a = max(0, lo_c - 2) - c_base
        p_b = min(w - 1, hi_c + 2) - c_base
        for wi in range(p_a >> 6, (p_b >> 6) + 1):
            c0 = c_base + 64 * wi  # the column of the word's bit 0
            lo_bit = max(p_a - 64 * wi, 0)
            hi_bit = min(p_b - 64 * wi, 63)
            mask = (all_ones if hi_bit == 63 else (np.uint64(1) << np.uint64(hi_bit + 1)) - np.uint64(1)) \
                & ~((np.uint64(1) << np.uint64(lo_bit)) - np.uint64(1))
            if fast and c0 >= 0 and c0 + 64 <= w and (c0 >> 3) + 9 <= nb:
                occ = np.uint64(0)
                for g in range(8):
                    v = _load8(truth, r, c0 + 8 * g)
                    v |= v >> np.uint64(4)
                    v |= v >> np.uint64(2)
                    v |= v >> np.uint64(1)
                    occ |= (((v & _ONES) * _PACK) >> np.uint64(56)) << np.uint64(8 * g)
                b = c0 >> 3
                s = c0 & 7
                sensed = _load8(bits, r, b) >> np.uint64(s)
                if s > 0:
                    sensed |= np.uint64(bits[r, b + 8]) << np.uint64(64 - s)
                out[kr, wi] = (occ | ~sensed) & mask
            else:
                v = np.uint64(0)
                for t in range(lo_bit, hi_bit + 1):
                    c = c0 + t
                    if truth[r, c] != 0 or not (bits[r, c >> 3] >> (c & 7)) & 1:
                        v |= np.uint64(1) << np.uint64(t)
                out[kr, wi] = v


@njit(cache=True)
def _transpose(a: np.ndarray, t: np.ndarray) -> None:
    """``t`` = the bit matrix ``a`` transposed: bit ``j`` of ``a[i]`` (row ``i``, column ``j``,
    64 columns a word) is bit ``i`` of ``t[j]``; both ``[64 n, n]`` ``uint64``."""
    n = a.shape[1]
    blk = np.empty(64, dtype=np.uint64)
    for bi in range(n):
        for bj in range(n):
            nz = False
            for k in range(64):
                blk[k] = a[64 * bi + k, bj]
                nz = nz or blk[k] != 0
            if nz:
                s = 32
                for lvl in range(6):
                    m = _TRANSPOSE_MASKS[lvl]
                    us = np.uint64(s)
                    for k in range(64):
                        if (k & s) == 0:
                            x = ((blk[k] >> us) ^ blk[k + s]) & m
                            blk[k] ^= x << us
                            blk[k + s] ^= x
                    s >>= 1
            for k in range(64):
                t[64 * bj + k, bi] = blk[k]


@njit(cache=True)
def _next_bit(bm: np.ndarray, row: int, b0: int, b1: int) -> int:
    """The first set bit of the bitmap row ``bm[row]`` in ``b0 .. b1``, or ``b1 + 1``."""
    if b0 > b1:
        return b1 + 1
    wi = b0 >> 6
    v = bm[row, wi] >> np.uint64(b0 & 63)
    if v != 0:
        return min(b0 + np.int64(trailing_zeros(v)), b1 + 1)
    wi += 1
    while (wi << 6) <= b1:
        v = bm[row, wi]
        if v != 0:
            return min((wi << 6) + np.int64(trailing_zeros(v)), b1 + 1)
        wi += 1
    return b1 + 1


@njit(cache=True)
def _sweep(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach_free: np.ndarray, bits: np.ndarray,
           own_count: np.ndarray, i: int, x: float, y: float, cx: int, cy: int, axis: int, sign: int,
           rlo: np.ndarray, rhi: np.ndarray, clo: np.ndarray, chi: np.ndarray, ir: int, new_cells: np.ndarray,
           acc: np.ndarray, sh: np.ndarray, nsh: np.ndarray, bm: np.ndarray, hx: float, hy: float, half: float,
           csh: np.ndarray, n_csh: int) -> None:
    """Sweep one quarter of robot ``i``'s disc outward from its cell ``(cx, cy)``: the rows above
    (``axis`` 0, ``sign`` 1) or below (0, -1) it, or the columns right (1, 1) or left (1, -1) of it.

    A line ``ip`` cells out holds the cells of secondary offset ``j`` (column, or row, minus the
    robot's), ``|j| <= ip`` for rows and ``|j| < ip`` for columns, so the four quarters share no
    cell; ``rlo, rhi`` (per row) and ``clo, chi`` (per column) bound the disc, window-indexed.
    In local coordinates (primary: distance out along the sweep, secondary: along the line, both
    from the robot) a direction is ``secondary / primary``, increasing with ``j`` along a line.
    ``sh`` holds the merged shadows of the lines swept so far (sorted, disjoint open ranges;
    ``sh[cur]``, ``sh[cur + 1]``: lower and upper bounds), ``nsh`` the shadows cast by the current
    line, merged in once it is done (only a nearer line's obstacle is sure to be crossed before
    the cell a line of sight ends in). ``bm`` is :func:`_mark_interesting`'s bitmap (its
    transpose for the column sweeps): only the cells it marks are looked at. ``acc[3:6]`` count
    the cells visited, traced, and traced but hidden. A cone sensor (``half < pi``: half its field
    of view, about the heading ``(hx, hy)``) takes only the free cells whose centre is in the cone
    (:func:`in_cone`) and the obstacles with an aim point in it; its ``n_csh`` directions out of
    the cone, ``csh`` (:func:`_cone_shadows`), start the sweep as shadows (each direction in them
    is hidden or out of the cone: a cell whose aim points all lie inside is not sensed)."""
    h, w = truth.shape
    fin = FACE_INSET
    if axis == 0:
        f = y - cy if sign > 0 else 1.0 - (y - cy)  # 1 - f: from the robot out to line 1's near edge
        g = x - cx  # the robot's offset into its cell along the lines
        side0 = cx
    else:
        f = x - cx if sign > 0 else 1.0 - (x - cx)
        g = y - cy
        side0 = cy
    off = ir + 2  # bm's window starts off rows and columns before the robot's cell
    cone = half < math.pi
    cur = 0
    ns = n_csh
    for q in range(n_csh):
        sh[0, q] = csh[0, q]
        sh[1, q] = csh[1, q]
    ca = cb = fa = fb = 0
    n_vis = 0
    n_tr = 0
    n_hid = 0
    for ip in range(1, ir + 1):
        if axis == 0:
            line = cy + sign * ip
            if line < 0 or line >= h:
                break
            ja = rlo[line - cy + ir] - cx
            jb = rhi[line - cy + ir] - cx
            if ip == 1:  # the cells touching the robot's: in the scan (as obstacles that cast shadows) even
                ja = min(ja, max(0, cx - 1) - cx)  # out of the disc
                jb = max(jb, min(w - 1, cx + 1) - cx)
            lim = ip
            n_side = w
        else:
            line = cx + sign * ip
            if line < 0 or line >= w:
                break
            ja = clo[line - cx + ir] - cy
            jb = chi[line - cx + ir] - cy
            if ip == 1:
                ja = min(ja, 0)
                jb = max(jb, 0)
            lim = ip - 1
            n_side = h
        ja = max(ja, -lim)
        jb = min(jb, lim)
        if ja > jb:  # beyond the disc (each line's part of it holds the cell at j = 0 if any)
            break
        # where the quarter's edge (not the disc's) ends the line, two more cells are looked at for
        # the shadows they cast into this quarter (not sensed: they belong to the next quarter)
        ea = max(ja - 2, -side0) if ja == -lim else ja
        eb = min(jb + 2, n_side - 1 - side0) if jb == lim else jb
        if axis == 0:  # cell j of the line: [r0 + j dr, c0 + j dc]; bit j + off of bm[brow]
            r0, c0, dr, dc = line, cx, 0, 1
            brow = line - cy + off
        else:
            r0, c0, dr, dc = cy, line, 1, 0
            brow = line - cx + off
        p0 = ip - f  # the line's primary extent is [p0, p0 + 1], p0 >= 0
        pc = p0 + 0.5  # cell centres
        pi0 = p0 + fin  # obstacles' aim points
        pi1 = p0 + 1.0 - fin
        pm0 = p0 + SHADOW_MARGIN  # shadows
        pm1 = p0 + 1.0 - SHADOW_MARGIN
        nn = 0
        in_run = False
        run_a = ea  # (a variable, not the literal 0: one compiled _run_shadow)
        last = ea - 2  # the last cell visited
        # the first shadow that may cover a centre at ea or beyond: upper bound above (ea - g + 0.5) / pc
        u0 = (ea - g + 0.5) / pc
        q = 0
        qe = ns
        while q < qe:
            mid = (q + qe) >> 1
            if sh[cur + 1, mid] <= u0:
                q = mid + 1
            else:
                qe = mid
        qc = -1  # the shadow whose spans on this line ca .. fb hold
        seg_end = ea - 1
        mode = 0  # of the cells up to seg_end: 0 open, 1 centres in shadow q, 2 hidden (skipped)
        j = ea
        while j <= eb:
            if j > seg_end:
                while q < ns:
                    if q != qc:
                        lo = sh[cur, q]
                        hi = sh[cur + 1, q]
                        # centres strictly inside: j + 0.5 - g in (lo pc, hi pc); whole aim squares:
                        # [j + fin - g, j + 1 - fin - g] inside (lo p, hi p) for p in [pi0, pi1]
                        if lo * pc + g - 0.5 >= eb:  # (sorted: this one and the rest beyond the line)
                            q = ns
                            break
                        ca = int(math.floor(lo * pc + g - 0.5)) + 1
                        cb = int(math.ceil(hi * pc + g - 0.5)) - 1
                        fa = max(ca, int(math.floor(max(lo * pi0, lo * pi1) + g - fin)) + 1)
                        fb = min(cb, int(math.ceil(min(hi * pi0, hi * pi1) + g + fin - 1.0)) - 1)
                        qc = q
                    if cb < j or cb < ca:
                        q += 1
                    else:
                        break
                if q >= ns:
                    mode = 0
                    seg_end = eb
                elif j < ca:
                    mode = 0
                    seg_end = ca - 1
                elif fa <= j <= fb:
                    mode = 2
                    seg_end = fb
                elif j < fa <= fb:
                    mode = 1
                    seg_end = fa - 1
                else:
                    mode = 1
                    seg_end = cb
                seg_end = min(seg_end, eb)
                if mode == 2:  # hidden: skipped as a span
                    if in_run:
                        lo, hi = _run_shadow(truth, axis, line, side0, run_a, last, g, pm0, pm1)
                        nsh[0, nn] = lo
                        nsh[1, nn] = hi
                        nn += 1
                        in_run = False
                    j = seg_end + 1
                    continue
            te = seg_end  # the cells j .. te: open (mode 0) or their centres in a shadow (1)
            while True:
                # the next cell that is occupied or not yet sensed: the others (free, sensed before)
                # neither cast a shadow nor need a test; they only end a run of obstacles
                jn = _next_bit(bm, brow, j + off, te + off) - off
                if in_run and jn != last + 1:
                    lo, hi = _run_shadow(truth, axis, line, side0, run_a, last, g, pm0, pm1)
                    nsh[0, nn] = lo
                    nsh[1, nn] = hi
                    nn += 1
                    in_run = False
                if jn > te:
                    j = te + 1
                    break
                j = jn
                n_vis += 1
                r = r0 + j * dr
                c = c0 + j * dc
                if truth[r, c] == 0:
                    if in_run:
                        lo, hi = _run_shadow(truth, axis, line, side0, run_a, last, g, pm0, pm1)
                        nsh[0, nn] = lo
                        nsh[1, nn] = hi
                        nn += 1
                        in_run = False
                    last = j
                    j += 1
                    if mode == 1 or j <= ja or j > jb + 1 or (bits[r, c >> 3] >> (c & 7)) & 1:
                        continue  # in a shadow, another quarter's, or sensed before
                    if cone and not in_cone(c + 0.5 - x, r + 0.5 - y, hx, hy, half):
                        continue
                    n_tr += 1
                    if _clear(truth, x, y, cx, cy, c + 0.5, r + 0.5, c, r):
                        _take(truth, belief, seen, reach_free, bits, own_count, i, r, c, new_cells, acc)
                    else:
                        n_hid += 1
                    continue
                if not in_run:
                    in_run = True
                    run_a = j
                last = j
                j += 1
                if j <= ja or j > jb + 1 or (bits[r, c >> 3] >> (c & 7)) & 1:
                    continue
                if (truth[r, max(c - 1, 0)] != 0 and truth[r, min(c + 1, w - 1)] != 0
                        and truth[max(r - 1, 0), c] != 0 and truth[min(r + 1, h - 1), c] != 0):
                    continue  # inside a wall (an index clamped at the map's edge reads [r, c] itself)
                n_tr += 1
                if _wall_in_sight(truth, x, y, cx, cy, r, c, hx, hy, half) == -1:
                    _take(truth, belief, seen, reach_free, bits, own_count, i, r, c, new_cells, acc)
                else:
                    n_hid += 1
        if in_run:
            lo, hi = _run_shadow(truth, axis, line, side0, run_a, last, g, pm0, pm1)
            nsh[0, nn] = lo
            nsh[1, nn] = hi
            nn += 1
        if nn > 0:  # merge this line's shadows (sorted: they follow j) into the others
            dst = 2 - cur
            a1 = 0
            a2 = 0
            nt = 0
            while a1 < ns or a2 < nn:
                if a2 >= nn or (a1 < ns and sh[cur, a1] <= nsh[0, a2]):
                    lo = sh[cur, a1]
                    hi = sh[cur + 1, a1]
                    a1 += 1
                else:
                    lo = nsh[0, a2]
                    hi = nsh[1, a2]
                    a2 += 1
                if nt > 0 and lo < sh[dst + 1, nt - 1]:  # overlapping (not only touching): one range
                    if hi > sh[dst + 1, nt - 1]:
                        sh[dst + 1, nt - 1] = hi
                elif nt < sh.shape[1]:  # (beyond the room for them, shadows are dropped: fewer skips)
                    sh[dst, nt] = lo
                    sh[dst + 1, nt] = hi
                    nt += 1
            cur = dst
            ns = nt
    acc[3] += n_vis
    acc[4] += n_tr
    acc[5] += n_hid


@njit(cache=True)
def _disc_spans(truth: np.ndarray, x: float, y: float, cx: int, cy: int, radius: float, ir: int,
                rlo: np.ndarray, rhi: np.ndarray, clo: np.ndarray, chi: np.ndarray) -> None:
    """The disc's cells in the window of rows ``cy - ir .. cy + ir`` and as many columns: per row
    the columns ``rlo .. rhi`` (``rlo > rhi``: none), per column the rows ``clo .. chi``.

    A cell is in when its centre is within ``radius`` of ``(x, y)``, decided by the same floating-
    point expressions as always (a span from the square root, then the test per cell), so that the
    disc stays the same to the last cell. Both tests are monotone in the distance along each axis,
    so each row's part is one run of columns holding ``cx`` (if any), and the rows' parts shrink
    away from ``cy``: a column's part is one run of rows too."""
    h, w = truth.shape
    r2 = radius * radius
    for k in range(2 * ir + 1):
        r = cy - ir + k
        c_lo, c_hi = w, -1
        if 0 <= r < h:
            ddy = r + 0.5 - y
            ddy2 = ddy * ddy
            rest = r2 - ddy2
            if rest >= 0.0:
                half = math.sqrt(rest)
                c_lo = max(0, int(math.ceil(x - 0.5 - half)))
                c_hi = min(w - 1, int(math.floor(x - 0.5 + half)))
                while c_lo <= c_hi and (c_lo + 0.5 - x) ** 2 + ddy2 > r2:
                    c_lo += 1
                while c_hi >= c_lo and (c_hi + 0.5 - x) ** 2 + ddy2 > r2:
                    c_hi -= 1
                if c_lo > c_hi:
                    c_lo, c_hi = w, -1
        rlo[k] = c_lo
        rhi[k] = c_hi
    clo[:] = h
    chi[:] = -1
    for step in range(1, -2, -2):  # up, then down: each column's last row in the disc (chi, then clo)
        k = ir
        while 0 <= k <= 2 * ir and rlo[k] <= rhi[k]:
            lo = rlo[k]
            hi = rhi[k]
            kn = k + step
            if 0 <= kn <= 2 * ir and rlo[kn] <= rhi[kn]:
                nlo, nhi = rlo[kn], rhi[kn]
            else:
                nlo, nhi = hi + 1, hi
            for c in range(lo, min(hi, nlo - 1) + 1):
                if step > 0:
                    chi[c - cx + ir] = cy - ir + k
                else:
                    clo[c - cx + ir] = cy - ir + k
            for c in range(max(lo, nhi + 1), hi + 1):
                if step > 0:
                    chi[c - cx + ir] = cy - ir + k
                else:
                    clo[c - cx + ir] = cy - ir + k
            k = kn


@njit(cache=True)
def _sort_cells(cells: np.ndarray, n0: int, n1: int, w: int, cx: int, cy: int, ir: int, bm: np.ndarray) -> None:
    """Sort ``cells[n0:n1]`` (distinct flat indices of cells in the bitmap window of
    :func:`_mark_interesting`, ``bm`` reused as scratch): set their bits, read them back row by row."""
    if n1 - n0 < 2:
        return
    bm[:] = 0
    r_base = cy - ir - 2
    c_base = cx - ir - 2
    for t in range(n0, n1):
        r = cells[t] // w
        b = cells[t] - r * w - c_base
        bm[r - r_base, b >> 6] |= np.uint64(1) << np.uint64(b & 63)
    t = n0
    for kr in range(bm.shape[0]):
        for wi in range(bm.shape[1]):
            v = bm[kr, wi]
            while v != 0:
                b = np.int64(trailing_zeros(v))
                v &= v - np.uint64(1)
                cells[t] = (r_base + kr) * w + c_base + 64 * wi + b
                t += 1


@njit(cache=True)
def _sense_impl(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach_free: np.ndarray,
                own_bits: np.ndarray, own_count: np.ndarray, xy: np.ndarray, robots: np.ndarray, radius: float,
                new_cells: np.ndarray, heading: np.ndarray, half: float) -> tuple[int, int, int, int, int, int]:
    """:func:`sense`, returning what it counted: new cells, newly seen, newly explored, cells
    visited, cells traced, cells traced but hidden."""
    acc = np.zeros(6, dtype=np.int64)
    h, w = truth.shape
    ir = int(math.ceil(radius)) + 1
    rlo = np.empty(2 * ir + 1, dtype=np.int64)
    rhi = np.empty(2 * ir + 1, dtype=np.int64)
    clo = np.empty(2 * ir + 1, dtype=np.int64)
    chi = np.empty(2 * ir + 1, dtype=np.int64)
    sh = np.empty((4, 4 * ir + 8), dtype=np.float64)  # merged shadows: room for two per line
    nsh = np.empty((2, 2 * ir + 4), dtype=np.float64)
    nw = (2 * ir + 5 + 63) // 64  # the bitmaps' window: 2 ir + 5 cells a side, in words of 64
    bm_rows = np.zeros((64 * nw, nw), dtype=np.uint64)
    bm_cols = np.zeros((64 * nw, nw), dtype=np.uint64)
    up = np.int64(1)  # (typed, not literals: one compiled _sweep serves every quarter)
    down = np.int64(-1)
    rows = np.int64(0)
    cols = np.int64(1)
    cone = half < math.pi
    csh = np.empty((4, 2, 3))  # per quarter: the directions out of the cone (rows up, down, columns up, down)
    n_csh = np.zeros(4, dtype=np.int64)
    hx = 1.0
    hy = 0.0
    for k in range(robots.shape[0]):
        i = robots[k]
        x = xy[i, 0]
        y = xy[i, 1]
        cx = int(math.floor(x))
        cy = int(math.floor(y))
        bits = own_bits[i]
        n0 = acc[0]
        if cone:
            hx = math.cos(heading[i])
            hy = math.sin(heading[i])
            for q in range(4):
                n_csh[q] = _cone_shadows(q >> 1, 1 - 2 * (q & 1), heading[i], half, csh[q])
        for r in range(max(0, cy - 1), min(h - 1, cy + 1) + 1):  # the touching cells: always sensed (a cone's
            for c in range(max(0, cx - 1), min(w - 1, cx + 1) + 1):  # in the cone, and the robot's own)
                if cone and (r != cy or c != cx) and not in_cone(c + 0.5 - x, r + 0.5 - y, hx, hy, half):
                    continue
                if not (bits[r, c >> 3] >> (c & 7)) & 1:
                    _take(truth, belief, seen, reach_free, bits, own_count, i, r, c, new_cells, acc)
        # a robot in a blocking cell (never the case in a simulation) sees only the 8 touching ones
        if 0 <= cx < w and 0 <= cy < h and truth[cy, cx] == 0:
            _disc_spans(truth, x, y, cx, cy, radius, ir, rlo, rhi, clo, chi)
            # the cells the sweeps look at: occupied or not yet sensed, in the disc and 2 cells
            # around (row by row, and transposed for the column sweeps)
            _mark_interesting(truth, bits, cx, cy, ir, rlo, rhi, bm_rows)
            _transpose(bm_rows, bm_cols)
            _sweep(truth, belief, seen, reach_free, bits, own_count, i, x, y, cx, cy, rows, up,
                   rlo, rhi, clo, chi, ir, new_cells, acc, sh, nsh, bm_rows, hx, hy, half, csh[0], n_csh[0])
            _sweep(truth, belief, seen, reach_free, bits, own_count, i, x, y, cx, cy, rows, down,
                   rlo, rhi, clo, chi, ir, new_cells, acc, sh, nsh, bm_rows, hx, hy, half, csh[1], n_csh[1])
            _sweep(truth, belief, seen, reach_free, bits, own_count, i, x, y, cx, cy, cols, up,
                   rlo, rhi, clo, chi, ir, new_cells, acc, sh, nsh, bm_cols, hx, hy, half, csh[2], n_csh[2])
            _sweep(truth, belief, seen, reach_free, bits, own_count, i, x, y, cx, cy, cols, down,
                   rlo, rhi, clo, chi, ir, new_cells, acc, sh, nsh, bm_cols, hx, hy, half, csh[3], n_csh[3])
            _sort_cells(new_cells, n0, acc[0], w, cx, cy, ir, bm_rows)  # the order of a row-by-row scan
    return acc[0], acc[1], acc[2], acc[3], acc[4], acc[5]


def sense(
    truth: np.ndarray,
    belief: np.ndarray,
    seen: np.ndarray,
    reach_free: np.ndarray,
    own_bits: np.ndarray,
    own_count: np.ndarray,
    xy: np.ndarray,
    robots: np.ndarray,
    radius: float,
    new_cells: np.ndarray,
    heading: np.ndarray | None = None,
    half_fov: float = math.pi,
) -> tuple[int, int, int]:
    """Scan for the robots ``robots`` of one sub-team and write what they see.

    Parameters
    ----------
    truth
        Ground truth ``int8`` (0 free, 1 occupied).
    belief
        The sub-team's belief ``int8`` (-1 unknown, 0 free, 1 occupied); updated in place.
    seen
        ``uint8`` union of everything any robot ever sensed; updated in place.
    reach_free
        ``bool`` mask of the free cells reachable from the starts (the explored-fraction base).
    own_bits
        ``uint8 [robot, row, col // 8]`` bit set of the cells each robot has sensed itself.
    own_count
        ``int64 [robot]`` number of cells each robot has sensed itself; updated in place.
    xy
        ``float64 [robot, 2]`` positions in cell coordinates.
    robots
        Indices of the robots to scan for.
    radius
        Sensor radius in cells.
    new_cells
        ``int64`` buffer for flat indices of cells that became known in ``belief``; must hold
        every cell of the robots' discs (:func:`disc_cell_count` per robot). Each robot's cells
        come in ascending order, robot after robot in the order of ``robots``.
    heading, half_fov
        A cone sensor: each robot's heading [rad] (``float64 [robot]``) and half the field of view
        [rad]. A cell is sensed when the omnidirectional sensor senses it and its centre lies
        within ``half_fov`` of the heading (the robot's own cell always). ``half_fov >= pi`` (the
        default): omnidirectional, headings unused.

    Returns
    -------
    n_new, n_seen_new, n_explored_new
        Cells newly known to this belief, newly in ``seen``, and newly explored reachable free.
    """
    return _sense_impl(truth, belief, seen, reach_free, own_bits, own_count, xy, robots, float(radius), new_cells,
                       _headings(heading, half_fov), float(half_fov))[:3]


_NO_HEADINGS = np.zeros(0)


def _headings(heading: np.ndarray | None, half_fov: float) -> np.ndarray:
    if heading is None:
        if half_fov < math.pi:
            raise ValueError("a cone sensor (half_fov < pi) needs the robots' headings")
        return _NO_HEADINGS
    return np.ascontiguousarray(heading, dtype=np.float64)


def scan_counts(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach_free: np.ndarray,
                own_bits: np.ndarray, own_count: np.ndarray, xy: np.ndarray, robots: np.ndarray, radius: float,
                new_cells: np.ndarray, heading: np.ndarray | None = None, half_fov: float = math.pi) -> dict[str, int]:
    """:func:`sense`, returning what it counted: ``new``,
    ``seen``, ``explored`` (as :func:`sense` returns them), ``visited`` (cells the scan looked
    at), ``traced`` (cells tested by tracing lines of sight) and ``traced_hidden`` (of those, the
    ones found hidden: what the shadows did not catch)."""
    acc = _sense_impl(truth, belief, seen, reach_free, own_bits, own_count, xy, robots, float(radius), new_cells,
                      _headings(heading, half_fov), float(half_fov))
    return dict(zip(("new", "seen", "explored", "visited", "traced", "traced_hidden"), acc))


@njit(cache=True)
def traced_cells(truth: np.ndarray, x: float, y: float, radius: float, out: np.ndarray, heading: float = 0.0,
                 half: float = math.pi) -> int:
    """Full-recompute reference: the cells one scan from ``(x, y)`` senses, each cell of the disc
    tested by tracing its lines of sight (no shadow, nothing remembered), written to ``out`` as
    flat indices in ascending order (room for :func:`disc_cell_count`); returns how many.

    A cone sensor (``half < pi`` about ``heading``, radians) senses its own cell, the touching
    cells whose centre is in the cone, and, in the disc or touching, the free cells whose centre is
    in the cone and in sight and the obstacles with an aim point in the cone and in sight
    (:func:`_wall_in_cone_oracle`)."""
    cone = half < math.pi
    hx = math.cos(heading)
    hy = math.sin(heading)
    h, w = truth.shape
    cx = int(math.floor(x))
    cy = int(math.floor(y))
    start_free = 0 <= cx < w and 0 <= cy < h and truth[cy, cx] == 0
    ir = int(math.ceil(radius)) + 1
    rlo = np.empty(2 * ir + 1, dtype=np.int64)
    rhi = np.empty(2 * ir + 1, dtype=np.int64)
    clo = np.empty(2 * ir + 1, dtype=np.int64)
    chi = np.empty(2 * ir + 1, dtype=np.int64)
    _disc_spans(truth, x, y, cx, cy, radius, ir, rlo, rhi, clo, chi)
    n = 0
    for k in range(2 * ir + 1):
        r = cy - ir + k
        if r < 0 or r >= h:
            continue
        lo, hi = rlo[k], rhi[k]
        if abs(r - cy) <= 1:  # with the touching cells
            lo = min(lo, max(0, cx - 1))
            hi = max(hi, min(w - 1, cx + 1))
        for c in range(lo, hi + 1):
            touching = abs(r - cy) <= 1 and abs(c - cx) <= 1
            if touching and (not cone or (r == cy and c == cx) or in_cone(c + 0.5 - x, r + 0.5 - y, hx, hy, half)):
                seen = True
            elif not start_free or ((c < rlo[k] or c > rhi[k]) and not touching):
                seen = False
            elif truth[r, c] == 0:
                seen = ((not cone or in_cone(c + 0.5 - x, r + 0.5 - y, hx, hy, half))
                        and sight_blocker(truth, x, y, cx, cy, c + 0.5, r + 0.5, c, r, EPS_MOVE) == -1)
            elif cone:
                seen = _wall_in_cone_oracle(truth, x, y, cx, cy, r, c, hx, hy, half)
            else:
                seen = _wall_in_sight(truth, x, y, cx, cy, r, c) == -1
            if seen:
                out[n] = r * w + c
                n += 1
    return n


def disc_cell_count(radius: float, shape: tuple[int, int] | None = None) -> int:
    """An upper bound on the cells one scan of radius ``radius`` (cells) can visit (no more than
    the map of ``shape`` holds)."""
    side = 2 * (int(np.ceil(radius)) + 1) + 1
    return side * side if shape is None else min(side * side, shape[0] * shape[1])


def visible_cells_oracle(truth: np.ndarray, x: float, y: float, radius: float, heading: float = 0.0,
                         half_fov: float = math.pi) -> np.ndarray:
    """Full-rescan reference: the boolean mask of the cells one scan from ``(x, y)`` senses, with
    every line of sight traced (:func:`traced_cells`; a cone sensor: ``half_fov < pi`` about
    ``heading``, radians)."""
    out = np.empty(disc_cell_count(radius), np.int64)
    n = traced_cells(truth, float(x), float(y), float(radius), out, float(heading), float(half_fov))
    mask = np.zeros(truth.shape, dtype=bool)
    mask.ravel()[out[:n]] = True
    return mask


class PlanarSensor:
    """The sensor of a planar run, chosen once per run: a disc of ``radius`` cells, or a cone of
    half-angle ``half_fov`` [rad] about each robot's heading (``pi``: omnidirectional, the
    paper's). :meth:`scan` is :func:`sense` with the run's buffers."""

    def __init__(self, radius: float, half_fov: float):
        self.radius = float(radius)
        self.half_fov = float(half_fov)

    def scan(self, truth: np.ndarray, known: np.ndarray, seen: np.ndarray, reach: np.ndarray, own_bits: np.ndarray,
             own_count: np.ndarray, cells: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, robots: np.ndarray,
             new_cells: np.ndarray) -> tuple[int, int, int]:
        """Scan for ``robots`` of one sub-team (``pitch`` is unused in the plane); see :func:`sense`."""
        return sense(truth, known, seen, reach, own_bits, own_count, cells, robots, self.radius, new_cells, yaw,
                     self.half_fov)
