"""Seeded random map generators.

Each generator draws from ``numpy.random.default_rng(seed)`` only, so the same seed and parameters
always give the identical grid. Every generated map has

* a one-cell occupied frame;
* free space forming a single 4-connected component (smaller pieces are filled in);
* passages at least about 0.8 m wide (``cave`` and ``obstacles`` fill in any narrower gap;
  ``rooms`` has doors ``door_m`` wide);
* a free clearing around the world point ``(1.0, 1.0)`` m, the default start;
* at least 40 % of its cells free.

Examples
--------
>>> g = generate("rooms", 3)
>>> g.name, g.shape
('rooms-seed3', (300, 400))
>>> bool((generate("cave", 1).occupied == generate("cave", 1).occupied).all())
True
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy import ndimage

from ..errors import MapFormatError
from ..grid import Grid

__all__ = ["GENERATORS", "START_POINT", "cave", "generate", "obstacles", "rooms"]

START_POINT: tuple[float, float] = (1.0, 1.0)
"""World point (m) that every generated map keeps free, with a clearing around it."""

_CLEARING_M = 0.6  # half side of the square clearing carved around START_POINT
_MIN_PASSAGE_M = 0.8  # narrowest passage kept by the cave and obstacle generators
_MIN_FREE_FRACTION = 0.4
_MAX_ATTEMPTS = 50
_FOUR = ndimage.generate_binary_structure(2, 1)


# --------------------------------------------------------------------------- parameter checks


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise MapFormatError(f"generator parameter {name} must be a number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise MapFormatError(f"generator parameter {name} must be > 0, got {value!r}")
    return v


def _size_range(name: str, value: Any) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise MapFormatError(
            f"generator parameter {name} must be a (min, max) pair in metres, got {value!r}"
        ) from None
    lo, hi = _positive(name, lo), _positive(name, hi)
    if lo > hi:
        raise MapFormatError(f"generator parameter {name} must have min <= max, got {value!r}")
    return lo, hi


def _seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise MapFormatError(f"generator seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _dims(width_m: Any, height_m: Any, resolution: Any) -> tuple[int, int, float]:
    w, h, res = _positive("width_m", width_m), _positive("height_m", height_m), _positive(
        "resolution", resolution
    )
    cols, rows = int(round(w / res)), int(round(h / res))
    if w < 3.0 or h < 3.0:
        raise MapFormatError(f"generated maps must be at least 3 m x 3 m, got {w} m x {h} m")
    if rows * cols > 25_000_000:
        raise MapFormatError(f"generated map of {rows} x {cols} cells is too large")
    if res > 0.2:
        raise MapFormatError(f"generator parameter resolution must be <= 0.2 m, got {res}")
    return rows, cols, res


# --------------------------------------------------------------------------- shared helpers


def _frame(occ: np.ndarray) -> None:
    occ[0, :] = occ[-1, :] = True
    occ[:, 0] = occ[:, -1] = True


def _start_cell(res: float) -> tuple[int, int]:
    return int(math.floor(START_POINT[1] / res)), int(math.floor(START_POINT[0] / res))


def _carve_clearing(occ: np.ndarray, res: float) -> None:
    r, c = _start_cell(res)
    h = max(1, int(round(_CLEARING_M / res)))
    occ[max(1, r - h) : r + h, max(1, c - h) : c + h] = False
    _frame(occ)


def _disc_reach(free: np.ndarray, radius_cells: float) -> np.ndarray:
    """Free cells swept by a disc of ``radius_cells`` whose centre moves through the largest
    4-connected set of positions where it fits: long gaps narrower than the disc, and pockets
    behind a narrow mouth, are dropped; what is left is one 4-connected region."""
    dist = ndimage.distance_transform_edt(free)
    centres = dist > radius_cells
    lab, n = ndimage.label(centres, structure=_FOUR)
    if n == 0:
        return np.zeros_like(free)
    sizes = np.bincount(lab.ravel())[1:]
    keep = int(np.argmax(sizes)) + 1
    reach = ndimage.distance_transform_edt(lab != keep) <= radius_cells
    return reach & free


def _staircase(p: tuple[int, int], q: tuple[int, int]) -> list[tuple[int, int]]:
    """A 4-connected chain of cells from ``p`` to ``q`` hugging the straight segment."""
    (r, c), (qr, qc) = p, q
    dr, dc = qr - r, qc - c
    sr, sc = (1 if dr > 0 else -1), (1 if dc > 0 else -1)
    cells = [(r, c)]
    i = j = 0
    while i < abs(dr) or j < abs(dc):
        # step along the axis that lags behind its share of the segment
        if j >= abs(dc) or (i < abs(dr) and (i + 0.5) * abs(dc) < (j + 0.5) * abs(dr)):
            i += 1
        else:
            j += 1
        cells.append((r + sr * i, c + sc * j))
    return cells


def _join_close(rock: np.ndarray, min_gap: float) -> np.ndarray:
    """Join rock components (8-connected, the border counting as rock) that are closer than
    ``min_gap`` cells by a wall along their shortest link, until none are."""
    rock = np.pad(rock, 1, constant_values=True)
    eight = np.ones((3, 3), dtype=bool)
    # centre distance below which the free gap between two cells' squares is under min_gap
    limit = min_gap + math.sqrt(2.0)
    for _ in range(10_000):
        lab, n = ndimage.label(rock, structure=eight)
        if n <= 1:
            break
        joined = False
        for i in range(1, n + 1):
            dist, (ir, ic) = ndimage.distance_transform_edt(lab != i, return_indices=True)
            others = (lab > 0) & (lab != i)
            cand = np.where(others, dist, np.inf)
            q = np.unravel_index(int(np.argmin(cand)), cand.shape)
            if not cand[q] < limit:
                continue
            qr, qc = int(q[0]), int(q[1])
            gap = math.hypot(max(abs(int(ir[q]) - qr) - 1, 0), max(abs(int(ic[q]) - qc) - 1, 0))
            if gap >= min_gap:
                continue
            for r, c in _staircase((int(ir[q]), int(ic[q])), (qr, qc)):
                rock[r, c] = True
            joined = True
            break
        if not joined:
            break
    return rock[1:-1, 1:-1]


def _separation_ok(occ: np.ndarray, new: tuple[slice, slice], min_gap: float) -> bool:
    """Would adding rectangle ``new`` keep every two obstacle bodies ``min_gap`` cells apart?"""
    trial = occ.copy()
    trial[new] = True
    lab, _ = ndimage.label(trial, structure=np.ones((3, 3), dtype=bool))
    body = int(lab[new[0].start, new[1].start])
    others = (lab > 0) & (lab != body)
    if not others.any():
        return True
    dist = ndimage.distance_transform_edt(lab != body)
    return bool(dist[others].min() >= min_gap + math.sqrt(2.0))


def _connect_to_main(occ: np.ndarray, res: float) -> None:
    """Carve a 1 m corridor from the start cell to the largest free component if they are apart."""
    lab, n = ndimage.label(~occ, structure=_FOUR)
    if n <= 1:
        return
    sr, sc = _start_cell(res)
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    main = int(np.argmax(sizes))
    if lab[sr, sc] == main:
        return
    _, (ir, ic) = ndimage.distance_transform_edt(lab != main, return_indices=True)
    tr, tc = int(ir[sr, sc]), int(ic[sr, sc])
    half = max(1, int(round(0.5 / res)))
    r0, r1 = sorted((sr, tr))
    c0, c1 = sorted((sc, tc))
    # an L: along the start row to the target column, then along that column to the target
    occ[max(1, sr - half) : sr + half, max(1, c0 - half) : c1 + half] = False
    occ[max(1, r0 - half) : r1 + half, max(1, tc - half) : tc + half] = False
    _frame(occ)


def _keep_start_component(occ: np.ndarray, res: float) -> np.ndarray:
    lab, _ = ndimage.label(~occ, structure=_FOUR)
    sr, sc = _start_cell(res)
    return lab != lab[sr, sc]


def _fallback(occ: np.ndarray, res: float) -> np.ndarray:
    """Force a start: carve the clearing, link it to the main free region, keep that region."""
    occ = occ.copy()
    _carve_clearing(occ, res)
    _connect_to_main(occ, res)
    return _keep_start_component(occ, res)


def _acceptable(occ: np.ndarray, res: float) -> bool:
    """Start free, enough free space, and still connected for a robot of radius 0.35 m."""
    sr, sc = _start_cell(res)
    if occ[sr, sc] or float((~occ).mean()) < _MIN_FREE_FRACTION:
        return False
    eroded = ndimage.distance_transform_edt(~occ) * res > 0.35
    return ndimage.label(eroded, structure=_FOUR)[1] == 1


# --------------------------------------------------------------------------- generators


def rooms(
    seed: int,
    width_m: float = 20.0,
    height_m: float = 15.0,
    resolution: float = 0.05,
    room_size_m: tuple[float, float] = (3.0, 6.0),
    door_m: float = 1.0,
) -> Grid:
    """Rooms by recursive division, each dividing wall pierced by one door.

    A rectangle whose longer side exceeds ``room_size_m[1]`` is split across that side by a wall
    0.1 m thick at a random position leaving both parts at least ``room_size_m[0]`` long (or half
    the side when it is shorter); rectangles that are long enough are sometimes split anyway.
    Walls never start in front of an existing door.

    Parameters
    ----------
    seed
        Seed for ``numpy.random.default_rng``.
    width_m, height_m
        Map size in metres.
    resolution
        Cell side in metres.
    room_size_m
        ``(min, max)`` room side in metres.
    door_m
        Door width in metres; must be less than ``room_size_m[0]``.

    Returns
    -------
    Grid
        Named ``"rooms-seed<seed>"``.

    Raises
    ------
    MapFormatError
        For an invalid parameter.
    """
    seed = _seed(seed)
    rows, cols, res = _dims(width_m, height_m, resolution)
    rmin, rmax = _size_range("room_size_m", room_size_m)
    door = _positive("door_m", door_m)
    if door >= rmin:
        raise MapFormatError(f"door_m ({door}) must be smaller than the minimum room size ({rmin})")
    rng = np.random.default_rng(seed)
    wall = max(1, int(round(0.1 / res)))
    dcells = max(1, int(round(door / res)))
    min_cells = max(int(round(rmin / res)), dcells + 2)
    max_cells = max(int(round(rmax / res)), min_cells)
    occ = np.zeros((rows, cols), dtype=np.bool_)
    _frame(occ)
    # doors as (axis, fixed_lo, fixed_hi, span_lo, span_hi): axis 0 = in a horizontal wall
    doors: list[tuple[int, int, int, int, int]] = []

    def blocked(axis: int, pos: int, lo: int, hi: int) -> bool:
        """Would a new wall (``axis`` 1 = vertical) at ``pos`` spanning ``[lo, hi)`` end in a door?"""
        for d_axis, f0, f1, s0, s1 in doors:
            if d_axis != axis and (f1 == lo or f0 == hi) and pos + wall + 2 > s0 and pos < s1 + 2:
                return True
        return False

    # rectangles of free cells [r0, r1) x [c0, c1)
    stack = [(1, rows - 1, 1, cols - 1)]
    while stack:
        r0, r1, c0, c1 = stack.pop()
        h, w = r1 - r0, c1 - c0
        longest = max(h, w)
        if longest <= max_cells and not (longest >= 2 * min_cells + wall and rng.random() < 0.25):
            continue
        vertical = w >= h  # a vertical wall splits the width
        length = w if vertical else h
        lo_side = min(min_cells, (length - wall) // 2)
        if lo_side < dcells + 2:
            continue
        start = (c0 if vertical else r0) + lo_side
        stop = (c1 if vertical else r1) - lo_side - wall
        if stop < start:
            continue
        cands = np.arange(start, stop + 1)
        span_lo, span_hi = (r0, r1) if vertical else (c0, c1)
        ok = [p for p in cands if not blocked(1 if vertical else 0, int(p), span_lo, span_hi)]
        if not ok:
            continue
        pos = int(ok[int(rng.integers(len(ok)))])
        d0 = int(rng.integers(span_lo, span_hi - dcells + 1))
        if vertical:
            occ[r0:r1, pos : pos + wall] = True
            occ[d0 : d0 + dcells, pos : pos + wall] = False
            doors.append((1, pos, pos + wall, d0, d0 + dcells))
            stack += [(r0, r1, c0, pos), (r0, r1, pos + wall, c1)]
        else:
            occ[pos : pos + wall, c0:c1] = True
            occ[pos : pos + wall, d0 : d0 + dcells] = False
            doors.append((0, pos, pos + wall, d0, d0 + dcells))
            stack += [(r0, pos, c0, c1), (pos + wall, r1, c0, c1)]
    sr, sc = _start_cell(res)
    occ = _fallback(occ, res) if occ[sr, sc] else _keep_start_component(occ, res)
    return Grid(occ, resolution=res, origin=(0.0, 0.0), name=f"rooms-seed{seed}")


def cave(
    seed: int,
    width_m: float = 20.0,
    height_m: float = 15.0,
    resolution: float = 0.05,
    fill: float = 0.45,
    smoothing: int = 5,
) -> Grid:
    """A cave from a cellular automaton on 0.25 m blocks, upsampled to ``resolution``.

    Blocks start occupied with probability ``fill`` and are smoothed ``smoothing`` times by the
    4-5 rule (a block is rock next step when at least 5 of its 8 neighbours are rock, or when it
    is rock and at least 4 are; outside the map counts as rock). Rock bodies closer than 0.8 m
    are joined by a wall. After upsampling, gaps narrower than 0.8 m are filled and only the largest connected
    cave is kept. Should that leave under 40 % free, the automaton is rerun from the same random
    stream (so the result is still a function of the seed).

    Parameters
    ----------
    seed
        Seed for ``numpy.random.default_rng``.
    width_m, height_m
        Map size in metres.
    resolution
        Cell side in metres (at most 0.2 m).
    fill
        Initial rock probability, in ``[0.2, 0.6]``.
    smoothing
        Number of automaton steps, in ``[0, 20]``.

    Returns
    -------
    Grid
        Named ``"cave-seed<seed>"``.

    Raises
    ------
    MapFormatError
        For an invalid parameter, or when no acceptable cave came out of 50 attempts.
    """
    seed = _seed(seed)
    rows, cols, res = _dims(width_m, height_m, resolution)
    fill = _positive("fill", fill)
    if not 0.2 <= fill <= 0.6:
        raise MapFormatError(f"generator parameter fill must be in [0.2, 0.6], got {fill}")
    if isinstance(smoothing, bool) or not isinstance(smoothing, (int, np.integer)) or not (
        0 <= smoothing <= 20
    ):
        raise MapFormatError(f"generator parameter smoothing must be an integer in [0, 20], got {smoothing!r}")
    rng = np.random.default_rng(seed)
    block = max(1, int(round(0.25 / res)))
    bres = block * res
    brows, bcols = -(-rows // block), -(-cols // block)
    # blocks covering the start clearing stay open throughout
    b0 = max(0, int(math.floor((START_POINT[1] - _CLEARING_M) / bres)))
    b1 = int(math.ceil((START_POINT[1] + _CLEARING_M) / bres))
    a0 = max(0, int(math.floor((START_POINT[0] - _CLEARING_M) / bres)))
    a1 = int(math.ceil((START_POINT[0] + _CLEARING_M) / bres))
    kernel = np.ones((3, 3), dtype=np.int32)
    kernel[1, 1] = 0
    radius = _MIN_PASSAGE_M / 2.0 / res + 1.0  # one cell of margin for diagonal gaps
    occ = np.ones((rows, cols), dtype=np.bool_)
    for _ in range(_MAX_ATTEMPTS):
        rock = rng.random((brows, bcols)) < fill
        rock[b0:b1, a0:a1] = False
        for _ in range(int(smoothing)):
            walls = ndimage.convolve(rock.astype(np.int32), kernel, mode="constant", cval=1)
            rock = (walls >= 5) | (rock & (walls >= 4))
            rock[b0:b1, a0:a1] = False
        rock = _join_close(rock, _MIN_PASSAGE_M / bres)
        occ = np.kron(rock, np.ones((block, block), dtype=np.bool_))[:rows, :cols]
        _frame(occ)
        occ = ~_disc_reach(~occ, radius)
        if _acceptable(occ, res):
            return Grid(occ, resolution=res, origin=(0.0, 0.0), name=f"cave-seed{seed}")
    occ = _fallback(occ, res)
    if float((~occ).mean()) >= _MIN_FREE_FRACTION:
        return Grid(occ, resolution=res, origin=(0.0, 0.0), name=f"cave-seed{seed}")
    raise MapFormatError(f"cave generator found no map with >= 40% free space for seed {seed}; lower fill")


def obstacles(
    seed: int,
    width_m: float = 10.0,
    height_m: float = 10.0,
    resolution: float = 0.05,
    count: int = 12,
    size_m: tuple[float, float] = (0.4, 1.5),
) -> Grid:
    """Random axis-aligned rectangular obstacles in an open room.

    Rectangle sides are uniform in ``size_m``; none is placed over the start clearing. Gaps
    narrower than 0.8 m are filled and only the largest connected free region is kept.

    Parameters
    ----------
    seed
        Seed for ``numpy.random.default_rng``.
    width_m, height_m
        Map size in metres.
    resolution
        Cell side in metres (at most 0.2 m).
    count
        Number of rectangles, ``>= 0``.
    size_m
        ``(min, max)`` rectangle side in metres.

    Returns
    -------
    Grid
        Named ``"obstacles-seed<seed>"``.

    Raises
    ------
    MapFormatError
        For an invalid parameter, or when no acceptable map came out of 50 attempts.
    """
    seed = _seed(seed)
    rows, cols, res = _dims(width_m, height_m, resolution)
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 0 <= count <= 10_000:
        raise MapFormatError(f"generator parameter count must be an integer in [0, 10000], got {count!r}")
    smin, smax = _size_range("size_m", size_m)
    rng = np.random.default_rng(seed)
    sr, sc = _start_cell(res)
    keep_out = int(round((_CLEARING_M + 0.4) / res))
    radius = _MIN_PASSAGE_M / 2.0 / res + 1.0  # one cell of margin for diagonal gaps
    gap = _MIN_PASSAGE_M / res
    occ = np.ones((rows, cols), dtype=np.bool_)
    for _ in range(_MAX_ATTEMPTS):
        occ = np.zeros((rows, cols), dtype=np.bool_)
        _frame(occ)
        placed = tries = 0
        while placed < count and tries < 20 * count:
            tries += 1
            h = max(1, int(round(rng.uniform(smin, smax) / res)))
            w = max(1, int(round(rng.uniform(smin, smax) / res)))
            r0 = int(rng.integers(1, max(2, rows - h)))
            c0 = int(rng.integers(1, max(2, cols - w)))
            if r0 < sr + keep_out and c0 < sc + keep_out:
                continue
            rect = (slice(r0, r0 + h), slice(c0, c0 + w))
            if not _separation_ok(occ, rect, gap):
                continue
            occ[rect] = True
            placed += 1
        occ = ~_disc_reach(~occ, radius)
        if _acceptable(occ, res):
            return Grid(occ, resolution=res, origin=(0.0, 0.0), name=f"obstacles-seed{seed}")
    occ = _fallback(occ, res)
    if float((~occ).mean()) >= _MIN_FREE_FRACTION:
        return Grid(occ, resolution=res, origin=(0.0, 0.0), name=f"obstacles-seed{seed}")
    raise MapFormatError(
        f"obstacles generator found no map with >= 40% free space for seed {seed}; lower count or size_m"
    )


GENERATORS: dict[str, Callable[..., Grid]] = {"rooms": rooms, "cave": cave, "obstacles": obstacles}
"""Generator kind -> function ``(seed, **params) -> Grid``."""


def generate(kind: str, seed: int, **params: Any) -> Grid:
    """Run the generator ``kind`` with ``seed`` and keyword ``params``.

    Parameters
    ----------
    kind
        A key of :data:`GENERATORS`.
    seed
        Non-negative integer seed.
    **params
        Keyword parameters of that generator (see its docstring).

    Returns
    -------
    Grid
        The generated map.

    Raises
    ------
    MapFormatError
        For an unknown kind (the message lists the kinds), an unknown parameter name (the message
        lists the accepted ones) or an invalid value.

    Examples
    --------
    >>> generate("obstacles", 7, count=5).name
    'obstacles-seed7'
    """
    if kind not in GENERATORS:
        raise MapFormatError(f"unknown map generator {kind!r}; generators are: {', '.join(GENERATORS)}")
    fn = GENERATORS[kind]
    accepted = [p for p in inspect.signature(fn).parameters if p != "seed"]
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise MapFormatError(
            f"unknown parameter(s) {', '.join(unknown)} for generator {kind!r}; "
            f"accepted: {', '.join(accepted)}"
        )
    return fn(seed, **params)
