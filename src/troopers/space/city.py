"""A seeded urban-like scene for the MAV swarm: streets, blocks, buildings, courtyards, arcades
and skywalks.

The scene is built as a map of columns: every ``(x, y)`` column holds the ground (layer 0) and at
most one solid run ``[bottom, top)`` of layers above it. A building's columns run from layer 1 to
its roof; an *arcade* (an open passage through the bottom of a building, from street to street)
lifts the bottom of a strip of a building's columns; a *courtyard* empties the inside of a block;
a *skywalk* (a bridge between two buildings across a street) is a thin run high above the
street. The occupancy is then one vectorised comparison of the layer index with the two maps, so
that even an 800 x 800 x 60 scene is built in a fraction of a second.

Layout, along each axis: a street at the scene's corner (so that the team can start at a street
crossing there), then alternately a block and a street to the far side, with widths drawn from
their ranges; a stretch too short for a block at the far side stays open. Each block is split
into lots (up to ``lots`` per side), each a building with its own height, drawn from
``height_m``, or with probability ``tall`` from ``tall_m`` (above the default ceiling of the
flight band). The default flight band is 1 m to 20 m above the bottom (the ground is one voxel
thick), or up to the top of the scene when it is lower.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ScenarioError, cut
from .world import MAX_VOXELS, VoxelWorld

__all__ = ["city", "CITY_DEFAULTS"]

#: The keyword parameters of :func:`city` and their defaults (lengths in metres).
CITY_DEFAULTS: dict[str, Any] = {
    "street_m": (6.0, 14.0),
    "block_m": (20.0, 45.0),
    "height_m": (5.0, 18.0),
    "tall": 0.2,
    "tall_m": (22.0, 40.0),
    "lots": 3,
    "courtyard": 0.3,
    "arcade": 0.25,
    "arcade_m": (3.0, 5.0),
    "skywalk": 0.15,
    "floor_m": 1.0,
    "ceiling_m": None,
}

_CEILING_M = 20.0  # default ceiling of the flight band
_MIN_COURT_RING_M = 6.0  # a courtyard leaves a ring of building at least this deep
_SKYWALK_WIDTH_M = (2.0, 4.0)
_SKYWALK_DEPTH_M = 1.0


def _number(key: str, value: Any, lo: float, hi: float, *, integer: bool = False, lo_open: bool = False) -> float:
    allowed = f"{'an integer' if integer else 'a number'} in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    ok_type = isinstance(value, (int, np.integer)) if integer else isinstance(value, (int, float, np.integer, np.floating))
    if isinstance(value, bool) or not ok_type:
        raise ScenarioError(f"city parameter {key} must be {allowed}, got {cut(value)}")
    v = float(value)
    if not (math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi):
        raise ScenarioError(f"city parameter {key} = {cut(value)} is outside the allowed range: {allowed}")
    return v


def _range(key: str, value: Any, lo: float, hi: float) -> tuple[float, float]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ScenarioError(f"city parameter {key} must be a (min, max) pair in metres within [{lo:g}, {hi:g}], "
                            f"got {cut(value)}") from None
    a, b = _number(key, a, lo, hi, lo_open=lo == 0), _number(key, b, lo, hi, lo_open=lo == 0)
    if a > b:
        raise ScenarioError(f"city parameter {key} must have min <= max, got {cut(value)}")
    return a, b


def _cuts(rng: np.random.Generator, n: int, street: tuple[int, int], block: tuple[int, int]) -> list[tuple[int, int]]:
    """Blocks ``(start, end)`` along an axis of ``n`` voxels: a street first, then block and street
    alternately; a last stretch too short for a block stays open."""
    blocks = []
    pos = int(rng.integers(street[0], street[1] + 1))
    while True:
        width = int(rng.integers(block[0], block[1] + 1))
        if pos + width > n - 1:
            break
        blocks.append((pos, pos + width))
        pos += width + int(rng.integers(street[0], street[1] + 1))
    return blocks


def _splits(rng: np.random.Generator, a: int, b: int, most: int, least: int) -> list[int]:
    """Cut ``[a, b)`` into up to ``most`` lots of at least ``least`` voxels; returns the bounds."""
    k = int(rng.integers(1, most + 1))
    k = max(1, min(k, (b - a) // max(least, 1)))
    if k == 1:
        return [a, b]
    inner = np.sort(rng.choice(np.arange(a + least, b - least + 1), size=k - 1, replace=False))
    bounds = [a]
    for c in inner:
        if c - bounds[-1] >= least and b - c >= least:
            bounds.append(int(c))
    return bounds + [b]


def city(seed: int, nx: int = 400, ny: int = 400, nz: int = 60, resolution: float = 0.5, **params: Any) -> VoxelWorld:
    """A seeded urban-like voxel scene.

    Parameters
    ----------
    seed
        Non-negative integer; the same seed and parameters give the identical scene.
    nx, ny, nz
        Voxels along x, y (at least 16 each) and z (at least 4).
    resolution
        Voxel edge in metres, in (0, 10].
    **params
        Optional, with their defaults (:data:`CITY_DEFAULTS`; lengths in metres):

        * ``street_m = (6, 14)``: street widths, ``block_m = (20, 45)``: block sides;
        * ``height_m = (5, 18)``: building heights; ``tall = 0.2``: the share of buildings
          drawn from ``tall_m = (22, 40)`` instead (clipped to the scene's top);
        * ``lots = 3``: at most this many buildings along each side of a block (1 to 8);
        * ``courtyard = 0.3``: probability that a block has an open inner courtyard (when it is
          deep enough to keep a ring of building 6 m deep around it);
        * ``arcade = 0.25``: probability that a block has an arcade, an open passage through the
          bottoms of its buildings from street to street, ``arcade_m = (3, 5)`` high and as
          wide (a building too low to keep two layers above it is cut through);
        * ``skywalk = 0.15``: probability that two buildings facing each other across a street
          are joined by a skywalk (2 to 4 m wide, 1 m thick) under the lower one's roof;
        * ``floor_m = 1``, ``ceiling_m = None``: the flight band (``None``: 20 m, or the top of
          the scene when it is lower).

    Returns
    -------
    VoxelWorld
        Named ``city-seedSEED``.

    Raises
    ------
    ScenarioError
        For an unknown parameter (the message lists the accepted ones) or a value out of range
        (the message names the key and the range).

    Examples
    --------
    >>> w = city(3, nx=80, ny=80, nz=20)
    >>> w.shape, w.name, bool(w.occupied[0].all())
    ((20, 80, 80), 'city-seed3', True)
    """
    unknown = sorted(set(params) - set(CITY_DEFAULTS))
    if unknown:
        raise ScenarioError(f"unknown city parameter(s) {', '.join(unknown)}; accepted: nx, ny, nz, resolution, "
                            f"{', '.join(CITY_DEFAULTS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ScenarioError(f"city seed must be a non-negative integer, got {cut(seed)}")
    nx = int(_number("nx", nx, 16, 1 << 16, integer=True))
    ny = int(_number("ny", ny, 16, 1 << 16, integer=True))
    nz = int(_number("nz", nz, 4, 4096, integer=True))
    if nx * ny * nz > MAX_VOXELS:
        raise ScenarioError(f"city of {nx} x {ny} x {nz} voxels is larger than the limit of {MAX_VOXELS} voxels")
    res = _number("resolution", resolution, 0.0, 10.0, lo_open=True)
    p = {**CITY_DEFAULTS, **params}
    top_m = nz * res
    street_m = _range("street_m", p["street_m"], 0.0, 1e4)
    block_m = _range("block_m", p["block_m"], 0.0, 1e4)
    height_m = _range("height_m", p["height_m"], 0.0, 1e4)
    tall_m = _range("tall_m", p["tall_m"], 0.0, 1e4)
    arcade_m = _range("arcade_m", p["arcade_m"], 0.0, 1e4)
    tall = _number("tall", p["tall"], 0.0, 1.0)
    lots = int(_number("lots", p["lots"], 1, 8, integer=True))
    courtyard = _number("courtyard", p["courtyard"], 0.0, 1.0)
    arcade = _number("arcade", p["arcade"], 0.0, 1.0)
    skywalk = _number("skywalk", p["skywalk"], 0.0, 1.0)
    floor_m = _number("floor_m", p["floor_m"], 0.0, 1e4)
    if floor_m >= top_m - res:
        raise ScenarioError(f"city parameter floor_m = {cut(p['floor_m'])} m leaves no layer to fly in below the "
                            f"scene's top (nz * resolution = {top_m:g} m); lower floor_m or raise nz")
    if p["ceiling_m"] is None:
        ceiling_m = min(_CEILING_M, top_m)
        if ceiling_m <= floor_m:
            ceiling_m = top_m
    else:
        ceiling_m = _number("ceiling_m", p["ceiling_m"], floor_m, top_m, lo_open=True)

    def vox(m: float) -> int:
        return max(1, int(round(m / res)))

    rng = np.random.default_rng(int(seed))
    street = (vox(street_m[0]), vox(street_m[1]))
    block = (vox(block_m[0]), vox(block_m[1]))
    xs = _cuts(rng, nx, street, block)
    ys = _cuts(rng, ny, street, block)
    bottom = np.zeros((ny, nx), dtype=np.int32)  # the solid run of each column: layers [bottom, top)
    top = np.zeros((ny, nx), dtype=np.int32)
    least = max(2, vox(4.0))
    buildings: dict[tuple[int, int], list[tuple[int, int, int, int, int]]] = {}
    for bj, (y0, y1) in enumerate(ys):
        for bi, (x0, x1) in enumerate(xs):
            lots_here = []
            xb = _splits(rng, x0, x1, lots, least)
            yb = _splits(rng, y0, y1, lots, least)
            for a in range(len(yb) - 1):
                for b in range(len(xb) - 1):
                    hr = tall_m if rng.random() < tall else height_m
                    h = min(nz, max(2, vox(rng.uniform(*hr))))
                    lx0, lx1, ly0, ly1 = xb[b], xb[b + 1], yb[a], yb[a + 1]
                    top[ly0:ly1, lx0:lx1] = h
                    bottom[ly0:ly1, lx0:lx1] = 1
                    lots_here.append((lx0, lx1, ly0, ly1, h))
            if rng.random() < arcade and min(x1 - x0, y1 - y0) >= 3:  # a passage through the block's bottoms
                ah = vox(rng.uniform(*arcade_m))
                aw = min(vox(rng.uniform(*arcade_m)), min(x1 - x0, y1 - y0) - 2)
                if rng.random() < 0.5:  # along x
                    c = int(rng.integers(y0 + 1, y1 - aw))
                    strip = (slice(c, c + aw), slice(x0, x1))
                else:
                    c = int(rng.integers(x0 + 1, x1 - aw))
                    strip = (slice(y0, y1), slice(c, c + aw))
                low = top[strip] < 1 + ah + 2  # a building that would keep less than two layers: cut through
                bottom[strip] = np.where(low, 0, 1 + ah)
                top[strip] = np.where(low, 0, top[strip])
            ring = vox(_MIN_COURT_RING_M)
            if rng.random() < courtyard and x1 - x0 > 2 * ring + least and y1 - y0 > 2 * ring + least:
                top[y0 + ring : y1 - ring, x0 + ring : x1 - ring] = 0
                bottom[y0 + ring : y1 - ring, x0 + ring : x1 - ring] = 0
            buildings[bj, bi] = lots_here
    # skywalks across the streets between horizontally or vertically adjacent blocks
    depth = vox(_SKYWALK_DEPTH_M)
    for (bj, bi), mine in buildings.items():
        for dj, di in ((0, 1), (1, 0)):
            other = buildings.get((bj + dj, bi + di))
            if other is None or rng.random() >= skywalk:
                continue
            width = min(vox(rng.uniform(*_SKYWALK_WIDTH_M)), ys[bj][1] - ys[bj][0] if di else xs[bi][1] - xs[bi][0])
            if di:  # across the street between x-blocks: along x, at some y
                s0, s1 = xs[bi][1], xs[bi + 1][0]
                y = int(rng.integers(ys[bj][0], ys[bj][1] - width + 1))
                ha = top[y : y + width, s0 - 1].min()
                hb = top[y : y + width, s1].min()
                lo_ = max(bottom[y : y + width, s0 - 1].max(), bottom[y : y + width, s1].max())
            else:
                s0, s1 = ys[bj][1], ys[bj + 1][0]
                x = int(rng.integers(xs[bi][0], xs[bi][1] - width + 1))
                ha = top[s0 - 1, x : x + width].min()
                hb = top[s1, x : x + width].min()
                lo_ = max(bottom[s0 - 1, x : x + width].max(), bottom[s1, x : x + width].max())
            roof = int(min(ha, hb))
            z_lo = max(int(lo_) + vox(3.0), vox(floor_m) + vox(3.0))  # clear of the street below
            if roof - depth - 1 < z_lo:
                continue  # the facing buildings are too low (or a courtyard, or an arcade, faces it)
            z0 = int(rng.integers(z_lo, roof - depth))
            if di:
                bottom[y : y + width, s0:s1] = z0
                top[y : y + width, s0:s1] = z0 + depth
            else:
                bottom[s0:s1, x : x + width] = z0
                top[s0:s1, x : x + width] = z0 + depth
    k = np.arange(nz, dtype=np.int32)[:, None, None]
    occ = (k >= bottom[None]) & (k < top[None])
    occ[0] = True
    return VoxelWorld(occ, res, f"city-seed{int(seed)}", floor=floor_m, ceiling=ceiling_m)
