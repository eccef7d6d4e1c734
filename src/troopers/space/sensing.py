"""The MAV's cone sensor in 3-D: a range, a yaw and a pitch, and lines of sight through voxels.

The model (docs/model.md, carried to 3-D; Renzaglia & Martinelli 2010, section V: "a cone of
visibility for each robot"). A MAV at ``p`` (voxel coordinates) with yaw ``psi`` (radians, from
+x towards +y) and pitch ``theta`` (radians, up positive) senses the voxel ``v`` when

* *range*: the centre ``c`` of ``v`` lies within ``radius`` voxels of ``p``;
* *cone*: with ``d = c - p``, the horizontal angle between ``(d_x, d_y)`` and the heading
  ``(cos psi, sin psi)`` (the planar cone sensor's angle, :func:`troopers.sensing.in_cone`) is at
  most ``h_half``, and the elevation ``atan2(d_z, |(d_x, d_y)|)`` differs from ``theta`` by at
  most ``v_half`` (both compared through sines and cosines of the bounds, :func:`in_view`). So the field of
  view is a *pan-tilt frustum* of angular half-widths ``h_half`` (in azimuth, about the vertical)
  and ``v_half`` (in elevation); ``h_half >= pi`` is omnidirectional horizontally, and
  ``v_half >= pi / 2 + |theta|`` covers every elevation. A centre straight above or below ``p``
  (no horizontal offset) passes the horizontal test;
* *line of sight*: a free voxel is sensed when the segment from ``p`` to its centre passes
  through no occupied voxel (:func:`sight3`). An occupied voxel is sensed (as occupied) when the
  segment to its centre is blocked by no voxel but itself, or the segment to the middle of one
  of its *exposed* faces turned towards ``p`` is: a face with a free voxel of the scene behind
  it, aimed at :data:`FACE_INSET` inside the face (the centre's cone and range decide, not the
  face's). Occupied voxels with no exposed face turned towards the MAV cannot be in sight and
  are not traced (the segment to any point inside enters through such a face, whose neighbour
  the traversal visits first).

The MAV's own voxel is always sensed; a MAV in an occupied voxel (never the case in a
simulation) senses only that one. With ``touching`` (off by default) the 26 voxels around the
own one are always sensed as well, as the planar sensor senses the 8 cells touching the robot's.
Voxels outside the scene block.

The traversal (Amanatides & Woo) makes exactly ``|floor(x1) - floor(x0)|`` steps in x (likewise
y and z), so it ends in the voxel holding the end point, and takes the same decisions as
:func:`troopers.segment.segment_hit3` with the whole scene as band: where two or three
boundary crossings come within :data:`EPS_MOVE` voxels of each other the segment passes through
an edge or a corner, and then every voxel beside that edge or corner (the face and edge
neighbours between the two voxels it joins) must be free too: a line of sight cannot slip
between voxels that touch only along an edge or at a corner. The end voxel is not tested.

Cost. :func:`sense3d` loops over the box of voxels that can be in the cone (clipped by the range
sphere row by row, by the horizontal sector's extreme points and by the vertical bounds of the
elevation band), skips at once every voxel that robot has sensed before (its own bits) and
tests the rest exactly as :func:`visible_voxels_oracle` does. A step's cost thus follows the
sensed volume (the box, and the voxels of the cone not yet sensed), never the scene's size.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010, section V.
J. Amanatides and A. Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..segment import EPS_MOVE, NO_HIT, segment_hit3

__all__ = ["sense3d", "ConeSensor3", "scan_counts3d", "scan_capacity", "own_bits3d", "visible_voxels_oracle", "traced_voxels3d",
           "sight3", "in_view", "cone_params", "cone_box", "FACE_INSET", "EPS_MOVE"]

FACE_INSET = 0.05  # voxels: how far inside a face the sensor aims at it (no grazing hits)
_BOX_MARGIN = 1e-6  # voxels: slack of the cone's box against the rounding of the exact test


@njit(cache=True)
def sight3(truth: np.ndarray, x0: float, y0: float, z0: float, x1: float, y1: float, z1: float) -> bool:
    """Line of sight from ``(x0, y0, z0)`` to the point ``(x1, y1, z1)`` (voxel coordinates): the
    start voxel is free and no voxel the segment passes through blocks, except the voxel holding
    the end point, which is not tested (the motion's traversal, :func:`~troopers.segment.segment_hit3`,
    over the whole scene's height; outside the scene blocks).

    Examples
    --------
    >>> t = np.zeros((1, 1, 5), np.int8); t[0, 0, 2] = 1
    >>> bool(sight3(t, 0.5, 0.5, 0.5, 2.5, 0.5, 0.5)), bool(sight3(t, 0.5, 0.5, 0.5, 3.5, 0.5, 0.5))
    (True, False)
    """
    return segment_hit3(truth, 0, truth.shape[0] - 1, x0, y0, z0, x1, y1, z1, EPS_MOVE, False)[0] == NO_HIT


@njit(cache=True)
def cone_params(yaw: float, pitch: float, h_half: float, v_half: float) -> tuple[float, float, float, float, float,
                                                                                  float, float, float, float]:
    """The constants of one pose's cone test (:func:`in_view`): the heading ``(hx, hy)``, the
    cosine and sine of ``h_half`` (``cos = 2`` marks an omnidirectional sector), and the
    cosine and sine of the elevation band's bounds ``pitch -+ v_half`` (``cos = 2``: no bound
    on that side; ``cos = 3``: no elevation passes)."""
    hx = math.cos(yaw)
    hy = math.sin(yaw)
    if h_half >= math.pi:
        ch, sh = 2.0, 0.0
    else:
        ch, sh = math.cos(h_half), math.sin(h_half)
    e_lo = pitch - v_half
    e_hi = pitch + v_half
    if e_lo > 0.5 * math.pi or e_hi < -0.5 * math.pi:
        return hx, hy, ch, sh, 3.0, 0.0, 3.0, 0.0, 0.0
    cl, sl = (2.0, 0.0) if e_lo <= -0.5 * math.pi else (math.cos(e_lo), math.sin(e_lo))
    cu, su = (2.0, 0.0) if e_hi >= 0.5 * math.pi else (math.cos(e_hi), math.sin(e_hi))
    return hx, hy, ch, sh, cl, sl, cu, su, h_half


@njit(cache=True, inline="always")
def in_view(dx: float, dy: float, dz: float, r2: float, cp: tuple[float, float, float, float, float, float, float,
                                                                    float, float]) -> bool:
    """Whether the offset ``(dx, dy, dz)`` (voxels) is in range (``r2``: the squared radius) and in
    the cone of the constants ``cp`` (:func:`cone_params`; the module's model). The angles are
    compared through their sines and cosines, which is exact up to rounding: the horizontal
    angle ``a`` between ``(dx, dy)`` and the heading is at most ``h_half`` when
    ``sin(h_half - a) >= 0`` (and, for ``h_half`` below 90 degrees, the offset points forward),
    the elevation ``e`` is within ``[e_lo, e_hi]`` when ``sin(e - e_lo) >= 0`` and
    ``sin(e_hi - e) >= 0``, each written with the offsets instead of the angles."""
    if dx * dx + dy * dy + dz * dz > r2:
        return False
    hx, hy, ch, sh, cl, sl, cu, su, h_half = cp
    if cl == 3.0:
        return False
    dot = hx * dx + hy * dy
    if ch != 2.0 and (dx != 0.0 or dy != 0.0):
        if sh * dot - ch * abs(hx * dy - hy * dx) < 0.0:
            return False
        if h_half < 0.5 * math.pi and dot <= 0.0:
            return False
    hd = math.sqrt(dx * dx + dy * dy)
    if cl != 2.0 and dz * cl - hd * sl < 0.0:
        return False
    if cu != 2.0 and hd * su - dz * cu < 0.0:
        return False
    return True


@njit(cache=True)
def _faces_in_sight(truth: np.ndarray, x: float, y: float, z: float, i: int, j: int, k: int,
                    shortcut: bool) -> bool:
    """Whether the occupied voxel ``[k, j, i]`` is in sight from ``(x, y, z)``: its centre, or the
    middle of an exposed face turned towards the point (``shortcut``: decide "no" at once when it
    has no such face, which gives the same answer). A face is turned towards the point when the
    point's voxel lies on its side: ``x < i`` for the face at ``x = i``, ``x >= i + 1`` for the
    one at ``x = i + 1`` (a point on that plane lies in the voxel beyond it)."""
    nz, ny, nx = truth.shape
    xl = x < i and i > 0 and truth[k, j, i - 1] == 0
    xh = x >= i + 1 and i < nx - 1 and truth[k, j, i + 1] == 0
    yl = y < j and j > 0 and truth[k, j - 1, i] == 0
    yh = y >= j + 1 and j < ny - 1 and truth[k, j + 1, i] == 0
    zl = z < k and k > 0 and truth[k - 1, j, i] == 0
    zh = z >= k + 1 and k < nz - 1 and truth[k + 1, j, i] == 0
    if shortcut and not (xl or xh or yl or yh or zl or zh):
        return False
    if sight3(truth, x, y, z, i + 0.5, j + 0.5, k + 0.5):
        return True
    return ((xl and sight3(truth, x, y, z, i + FACE_INSET, j + 0.5, k + 0.5))
            or (xh and sight3(truth, x, y, z, i + 1 - FACE_INSET, j + 0.5, k + 0.5))
            or (yl and sight3(truth, x, y, z, i + 0.5, j + FACE_INSET, k + 0.5))
            or (yh and sight3(truth, x, y, z, i + 0.5, j + 1 - FACE_INSET, k + 0.5))
            or (zl and sight3(truth, x, y, z, i + 0.5, j + 0.5, k + FACE_INSET))
            or (zh and sight3(truth, x, y, z, i + 0.5, j + 0.5, k + 1 - FACE_INSET)))


@njit(cache=True)
def cone_box(x: float, y: float, z: float, radius: float, yaw: float, pitch: float, h_half: float, v_half: float,
             nz: int, ny: int, nx: int) -> tuple[int, int, int, int, int, int]:
    """``(i0, i1, j0, j1, k0, k1)``: inclusive voxel ranges (clipped to the scene; empty when a
    low bound exceeds its high one) holding every voxel whose centre can be in the cone: the box
    of the range sphere, cut to the horizontal sector's extreme points and to the heights the
    elevation band reaches, with a margin against rounding."""
    r = radius
    m = _BOX_MARGIN * max(1.0, r)
    e_lo = max(pitch - v_half, -0.5 * math.pi)
    e_hi = min(pitch + v_half, 0.5 * math.pi)
    if e_lo > e_hi:
        return 0, -1, 0, -1, 0, -1
    z_lo = z + (r * math.sin(e_lo) if e_lo < 0 else 0.0) - m
    z_hi = z + (r * math.sin(e_hi) if e_hi > 0 else 0.0) + m
    if h_half >= math.pi:
        x_lo, x_hi, y_lo, y_hi = x - r, x + r, y - r, y + r
    else:
        x_lo = x_hi = 0.0
        y_lo = y_hi = 0.0
        for s in (-1.0, 1.0):
            a = yaw + s * h_half
            cx, cy = r * math.cos(a), r * math.sin(a)
            x_lo, x_hi, y_lo, y_hi = min(x_lo, cx), max(x_hi, cx), min(y_lo, cy), max(y_hi, cy)
        hx, hy = math.cos(yaw), math.sin(yaw)
        for q in range(4):  # the axis directions inside the sector reach the full radius
            ux = 1.0 if q == 0 else (-1.0 if q == 2 else 0.0)
            uy = 1.0 if q == 1 else (-1.0 if q == 3 else 0.0)
            if math.atan2(abs(hx * uy - hy * ux), hx * ux + hy * uy) <= h_half + 1e-9:
                x_lo, x_hi, y_lo, y_hi = min(x_lo, r * ux), max(x_hi, r * ux), min(y_lo, r * uy), max(y_hi, r * uy)
        x_lo, x_hi, y_lo, y_hi = x + x_lo, x + x_hi, y + y_lo, y + y_hi
    i0 = max(0, int(math.ceil(x_lo - m - 0.5)))
    i1 = min(nx - 1, int(math.floor(x_hi + m - 0.5)))
    j0 = max(0, int(math.ceil(y_lo - m - 0.5)))
    j1 = min(ny - 1, int(math.floor(y_hi + m - 0.5)))
    k0 = max(0, int(math.ceil(z_lo - 0.5)))
    k1 = min(nz - 1, int(math.floor(z_hi - 0.5)))
    return i0, i1, j0, j1, k0, k1


@njit(cache=True, inline="always")
def _take(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach: np.ndarray, bits: np.ndarray,
          own_count: np.ndarray, r: int, f: int, new_cells: np.ndarray, acc: np.ndarray) -> None:
    """Robot ``r`` senses the voxel of flat index ``f``, which it had not sensed before."""
    bits[f >> 3] |= np.uint8(1 << (f & 7))
    own_count[r] += 1
    b = belief.reshape(-1)
    if b[f] < 0:
        b[f] = truth.reshape(-1)[f]
        new_cells[acc[0]] = f
        acc[0] += 1
    s = seen.reshape(-1)
    if s[f] == 0:
        s[f] = 1
        acc[1] += 1
        if reach.reshape(-1)[f]:
            acc[2] += 1


@njit(cache=True)
def _sense3_impl(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach: np.ndarray, own_bits: np.ndarray,
                 own_count: np.ndarray, pos: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, robots: np.ndarray,
                 radius: float, h_half: float, v_half: float, new_cells: np.ndarray, touching: bool) -> np.ndarray:
    """:func:`sense3d`, returning its counts: new, newly seen, newly explored, voxels of the boxes
    looked at, voxels tested (in the cone and not sensed before), segments traced."""
    nz, ny, nx = truth.shape
    acc = np.zeros(6, dtype=np.int64)
    r2 = radius * radius
    for t in range(robots.shape[0]):
        r = robots[t]
        x = pos[r, 0]
        y = pos[r, 1]
        z = pos[r, 2]
        cx = int(math.floor(x))
        cy = int(math.floor(y))
        cz = int(math.floor(z))
        if cx < 0 or cy < 0 or cz < 0 or cx >= nx or cy >= ny or cz >= nz:
            continue
        bits = own_bits[r]
        f0 = (cz * ny + cy) * nx + cx
        if not (bits[f0 >> 3] >> (f0 & 7)) & 1:
            _take(truth, belief, seen, reach, bits, own_count, r, f0, new_cells, acc)
        if touching:  # the 26 voxels around the own one, whatever the cone
            for k in range(max(0, cz - 1), min(nz, cz + 2)):
                for j in range(max(0, cy - 1), min(ny, cy + 2)):
                    for i in range(max(0, cx - 1), min(nx, cx + 2)):
                        f = (k * ny + j) * nx + i
                        if not (bits[f >> 3] >> (f & 7)) & 1:
                            _take(truth, belief, seen, reach, bits, own_count, r, f, new_cells, acc)
        if truth[cz, cy, cx] != 0:
            continue
        th = pitch[r]
        cp = cone_params(yaw[r], th, h_half, v_half)
        i0, i1, j0, j1, k0, k1 = cone_box(x, y, z, radius, yaw[r], th, h_half, v_half, nz, ny, nx)
        for k in range(k0, k1 + 1):
            dz = k + 0.5 - z
            for j in range(j0, j1 + 1):
                dy = j + 0.5 - y
                rem = r2 - dy * dy - dz * dz
                if rem < -1e-9:
                    continue
                half = math.sqrt(max(rem, 0.0)) + _BOX_MARGIN * max(1.0, radius)
                lo = max(i0, int(math.ceil(x - half - 0.5)))
                hi = min(i1, int(math.floor(x + half - 0.5)))
                base = (k * ny + j) * nx
                acc[3] += max(0, hi - lo + 1)
                for i in range(lo, hi + 1):
                    f = base + i
                    if (bits[f >> 3] >> (f & 7)) & 1:
                        continue
                    dx = i + 0.5 - x
                    if not in_view(dx, dy, dz, r2, cp):
                        continue
                    acc[4] += 1
                    if truth[k, j, i] == 0:
                        acc[5] += 1
                        ok = sight3(truth, x, y, z, i + 0.5, j + 0.5, k + 0.5)
                    else:
                        ok = _faces_in_sight(truth, x, y, z, i, j, k, True)
                    if ok:
                        _take(truth, belief, seen, reach, bits, own_count, r, f, new_cells, acc)
    return acc


def _check_angles(h_half: float, v_half: float) -> tuple[float, float]:
    h, v = float(h_half), float(v_half)
    if not (h >= 0 and v >= 0 and math.isfinite(h) and math.isfinite(v)):
        raise ValueError(f"cone half-angles must be finite and >= 0, got h_half={h_half}, v_half={v_half}")
    return h, v


def _check_arrays(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach: np.ndarray, own_bits: np.ndarray,
                  own_count: np.ndarray, pos: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, robots: np.ndarray,
                  radius: float, new_cells: np.ndarray) -> None:
    """Refuse arrays the compiled scan would index out of bounds (it does not check)."""
    shape = truth.shape
    if belief.shape != shape or seen.shape != shape or reach.shape != shape:
        for name, a in (("belief", belief), ("seen", seen), ("reach", reach)):
            if a.shape != shape:
                raise ValueError(f"{name} has shape {a.shape}, truth {shape}: they must match")
    m = len(robots)
    if m == 0:
        return
    n = truth.size
    lo, hi = (int(robots[0]), int(robots[0])) if m == 1 else (int(robots.min()), int(robots.max()))
    if lo < 0 or hi >= min(len(pos), len(yaw), len(pitch), len(own_bits), len(own_count)):
        raise ValueError(f"robot indices {lo}..{hi} out of range of pos, yaw, pitch, own_bits or own_count")
    if own_bits.ndim != 2 or own_bits.shape[1] < n // 8 + 1:
        raise ValueError(f"own_bits must be uint8 [robot, {n // 8 + 1}] (own_bits3d), got shape {own_bits.shape}")
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"pos must be [robot, 3], got shape {pos.shape}")
    if not math.isfinite(float(pos.sum()) + float(yaw.sum()) + float(pitch.sum())):  # (NaN and inf propagate)
        raise ValueError("pos, yaw and pitch must be finite (a NaN position has no voxel)")
    need = m * scan_capacity(radius, shape)
    if len(new_cells) < need:
        raise ValueError(f"new_cells holds {len(new_cells)} entries; {len(robots)} scans of radius {radius:g} "
                         f"need {need} (scan_capacity per robot)")


def sense3d(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach: np.ndarray, own_bits: np.ndarray,
            own_count: np.ndarray, pos: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, robots: np.ndarray,
            radius: float, h_half: float, v_half: float, new_cells: np.ndarray,
            touching: bool = False) -> tuple[int, int, int]:
    """Scan for the MAVs ``robots`` of one sub-team and write what they see.

    Parameters
    ----------
    truth
        Ground truth ``int8 [z, y, x]`` (0 free, 1 occupied;
        :attr:`~troopers.space.world.VoxelWorld.truth`).
    belief
        The sub-team's belief ``int8 [z, y, x]`` (-1 unknown, 0 free, 1 occupied); updated in
        place.
    seen
        ``uint8 [z, y, x]``: union of everything any MAV ever sensed; updated in place.
    reach
        ``bool [z, y, x]``: the reachable flyable voxels
        (:func:`~troopers.space.world.reachable_flyable`), the base of the explored fraction.
    own_bits
        ``uint8 [robot, nz * ny * nx // 8 + 1]``: per robot, a flat bit set of the voxels it
        sensed itself (bit ``f & 7`` of byte ``f >> 3``; :func:`own_bits3d`); updated in place.
    own_count
        ``int64 [robot]``: voxels each robot sensed itself; updated in place.
    pos
        ``float64 [robot, 3]``: positions ``(x, y, z)`` in voxel coordinates.
    yaw, pitch
        ``float64 [robot]``: headings in radians (yaw from +x towards +y, pitch up positive).
    robots
        ``int64`` indices of the robots to scan for.
    radius
        Range in voxels.
    h_half, v_half
        Half-widths of the cone in azimuth and in elevation (radians, >= 0).
    new_cells
        ``int64`` buffer for the flat indices ``(z * ny + y) * nx + x`` of voxels that became
        known in ``belief``: room for :func:`scan_capacity` per robot scanned. Per robot its
        own voxel comes first (then, with ``touching``, the voxels around it), then the rest in
        ascending order.
    touching
        Also sense the 26 voxels around each MAV's own, whatever the cone (as the planar sensor
        senses the 8 cells touching the robot's, so that a frontier a MAV reaches is resolved);
        off by default: the cone alone.

    Returns
    -------
    n_new, n_seen_new, n_explored_new
        Voxels newly known to ``belief`` (the first ``n_new`` of ``new_cells``), newly in
        ``seen``, and of those the ones in ``reach``.

    Raises
    ------
    ValueError
        For negative or non-finite half-angles, and for arrays of mismatched shapes or too
        small for the scan (the compiled kernel does not check its indices).
    """
    h, v = _check_angles(h_half, v_half)
    _check_arrays(truth, belief, seen, reach, own_bits, own_count, pos, yaw, pitch, robots, radius, new_cells)
    acc = _sense3_impl(truth, belief, seen, reach, own_bits, own_count, pos, yaw, pitch, robots, float(radius), h, v,
                       new_cells, bool(touching))
    return int(acc[0]), int(acc[1]), int(acc[2])


def scan_counts3d(truth: np.ndarray, belief: np.ndarray, seen: np.ndarray, reach: np.ndarray, own_bits: np.ndarray,
                  own_count: np.ndarray, pos: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, robots: np.ndarray,
                  radius: float, h_half: float, v_half: float, new_cells: np.ndarray,
                  touching: bool = False) -> dict[str, int]:
    """:func:`sense3d`, returning what it counted: ``new``, ``seen``, ``explored`` (as
    :func:`sense3d` returns them), ``visited`` (voxels of the cone boxes looked at), ``tested``
    (in the cone and not sensed before) and ``traced`` (free voxels whose line of sight was
    traced)."""
    h, v = _check_angles(h_half, v_half)
    _check_arrays(truth, belief, seen, reach, own_bits, own_count, pos, yaw, pitch, robots, radius, new_cells)
    acc = _sense3_impl(truth, belief, seen, reach, own_bits, own_count, pos, yaw, pitch, robots, float(radius), h, v,
                       new_cells, bool(touching))
    return dict(zip(("new", "seen", "explored", "visited", "tested", "traced"), (int(a) for a in acc)))


def scan_capacity(radius: float, shape: tuple[int, int, int]) -> int:
    """Room one robot's scan needs in ``new_cells`` (its cone box, at most the scene)."""
    side = 2 * int(math.ceil(radius)) + 3
    nz, ny, nx = shape
    return min(side**3, int(nz) * int(ny) * int(nx))


def own_bits3d(n_robots: int, shape: tuple[int, int, int]) -> np.ndarray:
    """All-zero own-sensed bit sets ``uint8 [robot, nz * ny * nx // 8 + 1]``."""
    return np.zeros((int(n_robots), int(np.prod(shape)) // 8 + 1), dtype=np.uint8)


@njit(cache=True)
def traced_voxels3d(truth: np.ndarray, x: float, y: float, z: float, yaw: float, pitch: float, radius: float,
                    h_half: float, v_half: float, out: np.ndarray, touching: bool = False) -> int:
    """Full-rescan reference for one pose: every voxel of the cone box tested and traced, nothing
    remembered; writes the flat indices of the voxels sensed to ``out`` (room for
    :func:`scan_capacity`) in ascending order and returns how many (``touching``: as in
    :func:`sense3d`)."""
    nz, ny, nx = truth.shape
    cx = int(math.floor(x))
    cy = int(math.floor(y))
    cz = int(math.floor(z))
    if cx < 0 or cy < 0 or cz < 0 or cx >= nx or cy >= ny or cz >= nz:
        return 0
    own = (cz * ny + cy) * nx + cx
    free = truth[cz, cy, cx] == 0
    i0, i1, j0, j1, k0, k1 = cone_box(x, y, z, radius, yaw, pitch, h_half, v_half, nz, ny, nx)
    cp = cone_params(yaw, pitch, h_half, v_half)
    r2 = radius * radius
    n = 0
    placed = False
    t = 1 if touching else 0
    for k in range(max(0, min(k0, cz - t)), min(nz - 1, max(k1, cz + t)) + 1):
        for j in range(max(0, min(j0, cy - t)), min(ny - 1, max(j1, cy + t)) + 1):
            for i in range(max(0, min(i0, cx - t)), min(nx - 1, max(i1, cx + t)) + 1):
                f = (k * ny + j) * nx + i
                if f == own:
                    ok = True
                    placed = True
                elif touching and abs(i - cx) <= 1 and abs(j - cy) <= 1 and abs(k - cz) <= 1:
                    ok = True
                elif not free or not (i0 <= i <= i1 and j0 <= j <= j1 and k0 <= k <= k1):
                    ok = False
                elif not in_view(i + 0.5 - x, j + 0.5 - y, k + 0.5 - z, r2, cp):
                    ok = False
                elif truth[k, j, i] == 0:
                    ok = sight3(truth, x, y, z, i + 0.5, j + 0.5, k + 0.5)
                else:
                    ok = _faces_in_sight(truth, x, y, z, i, j, k, True)
                if ok:
                    out[n] = f
                    n += 1
    if not placed:  # (cannot happen: the own voxel lies in the looped range)
        out[n] = own
        n += 1
    return n


@njit(cache=True)
def _oracle_mask(truth: np.ndarray, x: float, y: float, z: float, yaw: float, pitch: float, radius: float,
                 h_half: float, v_half: float, out: np.ndarray, touching: bool) -> None:
    nz, ny, nx = truth.shape
    cx = int(math.floor(x))
    cy = int(math.floor(y))
    cz = int(math.floor(z))
    inside = 0 <= cx < nx and 0 <= cy < ny and 0 <= cz < nz
    if not inside:
        return
    out[cz, cy, cx] = True
    if touching:
        out[max(0, cz - 1) : cz + 2, max(0, cy - 1) : cy + 2, max(0, cx - 1) : cx + 2] = True
    if truth[cz, cy, cx] != 0:
        return
    cp = cone_params(yaw, pitch, h_half, v_half)
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                if not in_view(i + 0.5 - x, j + 0.5 - y, k + 0.5 - z, radius * radius, cp):
                    continue
                if truth[k, j, i] == 0:
                    if sight3(truth, x, y, z, i + 0.5, j + 0.5, k + 0.5):
                        out[k, j, i] = True
                elif _faces_in_sight(truth, x, y, z, i, j, k, False):
                    out[k, j, i] = True


def visible_voxels_oracle(truth: np.ndarray, p: np.ndarray, yaw: float, pitch: float, radius: float, h_half: float,
                          v_half: float, touching: bool = False) -> np.ndarray:
    """Brute-force reference: ``bool [z, y, x]`` of the voxels one scan from ``p`` (voxel
    coordinates ``(x, y, z)``) senses, every voxel of the scene tested by the module's model
    (range, cone, a traced line of sight to the centre and, for an occupied voxel, to each exposed
    face turned towards ``p``), with no box, no memory and no shortcut (``touching``: as in
    :func:`sense3d`).

    Examples
    --------
    >>> t = np.zeros((3, 3, 6), np.int8); t[:, :, 3] = 1          # a wall at x = 3
    >>> m = visible_voxels_oracle(t, np.array([0.5, 1.5, 1.5]), 0.0, 0.0, 10.0, np.pi, np.pi)
    >>> bool(m[1, 1, 2]), bool(m[1, 1, 3]), bool(m[1, 1, 4])       # before, the wall, behind
    (True, True, False)
    """
    h, v = _check_angles(h_half, v_half)
    out = np.zeros(truth.shape, dtype=np.bool_)
    q = np.asarray(p, dtype=np.float64).reshape(3)
    _oracle_mask(truth, q[0], q[1], q[2], float(yaw), float(pitch), float(radius), h, v, out, bool(touching))
    return out


class ConeSensor3:
    """The sensor of a 3-D run, chosen once per run: a cone (a frustum of the sphere) of
    ``radius`` voxels, ``h_half`` and ``v_half`` [rad] either side of each MAV's yaw and pitch.
    :meth:`scan` is :func:`sense3d` with the run's buffers."""

    def __init__(self, radius: float, h_half: float, v_half: float):
        self.radius = float(radius)
        self.h_half = float(h_half)
        self.v_half = float(v_half)

    def scan(self, truth: np.ndarray, known: np.ndarray, seen: np.ndarray, reach: np.ndarray, own_bits: np.ndarray,
             own_count: np.ndarray, cells: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, robots: np.ndarray,
             new_cells: np.ndarray) -> tuple[int, int, int]:
        """Scan for ``robots`` of one sub-team; see :func:`sense3d`."""
        return sense3d(truth, known, seen, reach, own_bits, own_count, cells, yaw, pitch, robots, self.radius,
                       self.h_half, self.v_half, new_cells)
