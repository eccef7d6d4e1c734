"""What a sub-team knows, in any dimension: its belief map with an incrementally kept frontier set.

Cells are unknown / free / occupied (``int8`` -1 / 0 / 1, docs/model.md). A *frontier cell* is
a known-free cell with an unknown neighbour through which a robot could pass (Yamauchi 1997;
Renzaglia & Martinelli 2010, section II). Which neighbours count is the world's:

- in the plane, the 8 neighbours of a cell ``[row, col]``, but a diagonal unknown neighbour whose
  two side cells are both known occupied does not count. Robots never cut corners, so such a cell
  (the inside corner of an L-shaped wall, say) can neither be entered nor seen from the free cell;
  counting it would leave a frontier in every concave corner that only a robot standing in the
  corner could resolve;
- in space, the 6 face neighbours of a voxel ``[z, y, x]`` (a MAV passes from voxel to voxel
  through faces), and only voxels inside the flight band (layers ``k_lo .. k_hi``) are frontiers.

Cells outside the map are known occupied. One kernel serves both, on flat indices with a table
of neighbour offsets (the plane is a scene one layer deep).

The frontier set is a bit set (one bit per cell, :mod:`troopers.bitmap`) with a list of its cells,
so that adding, removing and listing cost only the cells touched: after a scan only the newly
known cells and their neighbours are re-tested. A cell that stops being a frontier never
becomes one again (knowledge only grows), so its list entry is left in place and dropped when the
list is next compacted. A coarse count of frontier cells per block of :data:`BUCKET` cells a side
lets :func:`nearest_frontier` search outward from a point and stop early, so a query costs what
lies near the point, not the size of the frontier set. A sub-team's map thus holds 1 byte (the
map) and 1 bit (the frontier) per cell.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bitmap import bit, bitmap, bits_at, clear_bit, pack, set_bit, unpack
from .grid import UNKNOWN
from .segment import as_layers

__all__ = ["union_known", "BeliefMap", "frontier_mask", "nearest_frontier", "BUCKET"]

BUCKET = 8  # cells per side of the blocks whose frontier cells are counted
_BRUTE_MAX = 512  # up to this many frontier cells a query scans the list instead
_LIST_MIN = 1 << 12  # first capacity of the frontier list
_CHUNK = 1 << 13  # changed cells re-tested per kernel call

# Per dimension: the cells re-tested around a changed one (offsets dx, dy, dz, in the order their
# new frontier cells join the list), and the neighbours of the frontier test: offset, then the
# offsets of the two side cells that seal a diagonal when both are occupied (a side (0, 0, 0), the
# free cell itself, never seals: a face neighbour always counts).
_RETEST = {
    2: np.array([(dx, dy, 0) for dy in (-1, 0, 1) for dx in (-1, 0, 1)], dtype=np.int64),
    3: np.array([(0, 0, 0), (-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)], dtype=np.int64),
}
_NEIGHBOURS = {
    2: np.array([(dx, dy, 0, dx * (dx != 0 and dy != 0), 0, 0, 0, dy * (dx != 0 and dy != 0), 0)
                 for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dx, dy) != (0, 0)], dtype=np.int64),
    3: np.array([(*d, 0, 0, 0, 0, 0, 0) for d in _RETEST[3][1:].tolist()], dtype=np.int64),
}


@njit(cache=True)
def _occupied_or_outside(known: np.ndarray, nx: int, ny: int, nz: int, x: int, y: int, z: int) -> bool:
    return x < 0 or x >= nx or y < 0 or y >= ny or z < 0 or z >= nz or known[(z * ny + y) * nx + x] == 1


@njit(cache=True)
def _is_frontier(known: np.ndarray, nx: int, ny: int, nz: int, k_lo: int, k_hi: int, nbrs: np.ndarray,
                 offs: np.ndarray, f: int, x: int, y: int, z: int) -> bool:
    """Whether the cell ``f`` at ``(x, y, z)`` is a frontier cell (``offs``: the flat offsets of
    the neighbours ``nbrs`` and of their side cells)."""
    if z < k_lo or z > k_hi or known[f] != 0:
        return False
    if 0 < x < nx - 1 and 0 < y < ny - 1 and (nz == 1 or 0 < z < nz - 1):  # inside: flat offsets alone
        for t in range(nbrs.shape[0]):
            if known[f + offs[t, 0]] < 0 and not (known[f + offs[t, 1]] == 1 and known[f + offs[t, 2]] == 1):
                return True
        return False
    for t in range(nbrs.shape[0]):
        xx = x + nbrs[t, 0]
        yy = y + nbrs[t, 1]
        zz = z + nbrs[t, 2]
        if xx < 0 or xx >= nx or yy < 0 or yy >= ny or zz < 0 or zz >= nz or known[f + offs[t, 0]] >= 0:
            continue
        if not (_occupied_or_outside(known, nx, ny, nz, x + nbrs[t, 3], y + nbrs[t, 4], z + nbrs[t, 5])
                and _occupied_or_outside(known, nx, ny, nz, x + nbrs[t, 6], y + nbrs[t, 7], z + nbrs[t, 8])):
            return True
    return False


@njit(cache=True)
def update_frontiers(
    known: np.ndarray, nx: int, ny: int, nz: int, k_lo: int, k_hi: int, retest: np.ndarray, nbrs: np.ndarray,
    fr_bits: np.ndarray, fr_list: np.ndarray, counts: np.ndarray, n_list: int, n_fr: int,
    cells: np.ndarray, n_cells: int,
) -> tuple[int, int]:
    """Re-test the frontier status of ``cells[:n_cells]`` (flat indices into the flat map
    ``known`` of ``(nx, ny, nz)`` cells, frontiers only in the layers ``k_lo..k_hi``) and of the
    cells around them (``retest``); returns the new numbers of list entries and of frontier cells."""
    bx = (nx + BUCKET - 1) // BUCKET
    by = (ny + BUCKET - 1) // BUCKET
    offs = np.empty((nbrs.shape[0], 3), dtype=np.int64)  # flat offsets of each neighbour and its two sides
    for t in range(nbrs.shape[0]):
        for s in range(3):
            offs[t, s] = (nbrs[t, 3 * s + 2] * ny + nbrs[t, 3 * s + 1]) * nx + nbrs[t, 3 * s]
    for k in range(n_cells):
        row = cells[k] // nx
        x0 = cells[k] - row * nx
        z0 = row // ny
        y0 = row - z0 * ny
        for t in range(retest.shape[0]):
            x = x0 + retest[t, 0]
            y = y0 + retest[t, 1]
            z = z0 + retest[t, 2]
            if x < 0 or x >= nx or y < 0 or y >= ny or z < 0 or z >= nz:
                continue
            f = (z * ny + y) * nx + x
            now = _is_frontier(known, nx, ny, nz, k_lo, k_hi, nbrs, offs, f, x, y, z)
            was = bit(fr_bits, f)
            block = ((z // BUCKET) * by + y // BUCKET) * bx + x // BUCKET
            if now and not was:
                set_bit(fr_bits, f)
                fr_list[n_list] = f
                counts[block] += 1
                n_list += 1
                n_fr += 1
            elif was and not now:  # its list entry stays until the list is compacted
                clear_bit(fr_bits, f)
                counts[block] -= 1
                n_fr -= 1
    return n_list, n_fr


@njit(cache=True)
def _compact(fr_bits: np.ndarray, fr_list: np.ndarray, n_list: int) -> int:
    """Drop the entries of cells that are no longer frontiers, keeping the order; returns the count."""
    n = 0
    for k in range(n_list):
        f = fr_list[k]
        if bit(fr_bits, f):
            fr_list[n] = f
            n += 1
    return n


@njit(cache=True)
def _union(dst: np.ndarray, src: np.ndarray) -> np.ndarray:
    """Take into ``dst`` (flat) what only ``src`` knows; returns the flat indices of the cells taken."""
    changed = np.empty(64, dtype=np.int64)
    n = 0
    for f in range(dst.shape[0]):
        if dst[f] < 0 and src[f] >= 0:
            dst[f] = src[f]
            if n == changed.shape[0]:
                changed = np.concatenate((changed, np.empty(n, dtype=np.int64)))
            changed[n] = f
            n += 1
    return changed[:n]


@njit(cache=True)
def nearest_frontier(fr_bits: np.ndarray, fr_list: np.ndarray, n_list: int, counts: np.ndarray,
                     nx: int, ny: int, nz: int, qx: float, qy: float, qz: float, resolution: float) -> int:
    """The frontier cell whose centre is closest to the point ``(qx, qy, qz)`` [m], or -1 if
    none; of equally close ones the lowest flat index. A planar map is one layer deep: give it
    ``qz = resolution / 2``, the layer's middle.

    The same cell as a scan of the whole frontier that computes the squared distance in metres
    the same way: a short list (``fr_list[:n_list]``, which may hold cells that are no longer
    frontiers) is scanned; otherwise the blocks (``counts``, ``[z // BUCKET, y // BUCKET,
    x // BUCKET]``) are visited shell by shell outward from the point's block, skipping empty
    blocks, until no unvisited block can hold a closer cell.
    """
    best = np.inf
    best_f = -1
    if n_list <= _BRUTE_MAX:
        for k in range(n_list):
            f = fr_list[k]
            if not bit(fr_bits, f):
                continue
            row = f // nx
            x = f - row * nx
            z = row // ny if nz > 1 else 0  # (one division fewer on a planar map)
            y = row - z * ny
            d2 = ((x + 0.5) * resolution - qx) ** 2 + ((y + 0.5) * resolution - qy) ** 2 \
                + ((z + 0.5) * resolution - qz) ** 2
            if d2 < best or (d2 == best and f < best_f):
                best = d2
                best_f = f
        return best_f
    bnz, bny, bnx = counts.shape
    side = BUCKET * resolution
    bx = min(max(int(math.floor(qx / side)), 0), bnx - 1)
    by = min(max(int(math.floor(qy / side)), 0), bny - 1)
    bz = min(max(int(math.floor(qz / side)), 0), bnz - 1)
    for ring in range(max(bnx, bny, bnz) + 1):
        if ring > 0 and best_f >= 0:
            # every block of this shell lies at least this far (less a rounding margin) from q
            gap = min(qx - (bx - ring + 1) * side, (bx + ring) * side - qx,
                      qy - (by - ring + 1) * side, (by + ring) * side - qy)
            if bnz > 1:  # (one layer of blocks is all visited at ring 0)
                gap = min(gap, qz - (bz - ring + 1) * side, (bz + ring) * side - qz)
            if gap > 0 and gap * gap > best * (1 + 1e-9) + 1e-12:
                break
        if bx - ring < 0 and by - ring < 0 and bz - ring < 0 and bx + ring >= bnx and by + ring >= bny \
                and bz + ring >= bnz:
            break
        for k in range(max(bz - ring, 0), min(bz + ring, bnz - 1) + 1):
            for j in range(max(by - ring, 0), min(by + ring, bny - 1) + 1):
                face = k == bz - ring or k == bz + ring or j == by - ring or j == by + ring
                step = 1 if face or ring == 0 else 2 * ring
                for i in range(bx - ring, bx + ring + 1, step):
                    if i < 0 or i >= bnx or counts[k, j, i] == 0:
                        continue
                    for z in range(k * BUCKET, min((k + 1) * BUCKET, nz)):
                        dz2 = ((z + 0.5) * resolution - qz) ** 2
                        for y in range(j * BUCKET, min((j + 1) * BUCKET, ny)):
                            py = (y + 0.5) * resolution
                            row = (z * ny + y) * nx
                            for x in range(i * BUCKET, min((i + 1) * BUCKET, nx)):
                                f = row + x
                                if not bit(fr_bits, f):
                                    continue
                                d2 = ((x + 0.5) * resolution - qx) ** 2 + (py - qy) ** 2 + dz2
                                if d2 < best or (d2 == best and f < best_f):
                                    best = d2
                                    best_f = f
    return best_f


class BeliefMap:
    """What one sub-team knows: the ``int8`` map and its frontier set, in the plane or in space.

    Parameters
    ----------
    shape
        ``(rows, cols)`` of a planar map or ``(nz, ny, nx)`` of a voxel scene.
    band
        In space, ``(k_lo, k_hi)``: the layers of the flight band (inclusive;
        :attr:`~troopers.space.world.VoxelWorld.band`); the whole scene when not given.

    Examples
    --------
    >>> b = BeliefMap((3, 4))
    >>> b.known[1, 1] = 0
    >>> b.mark_changed(np.array([1 * 4 + 1]))
    >>> b.frontier_index().tolist()
    [[1, 1]]
    >>> v = BeliefMap((3, 3, 4), band=(0, 2))
    >>> v.known[1, 1, 1] = 0
    >>> v.mark_changed(np.array([(1 * 3 + 1) * 4 + 1]))
    >>> v.n_frontier, v.frontier_flat().tolist()
    (1, [17])
    """

    def __init__(self, shape: tuple[int, ...], band: tuple[int, int] | None = None):
        shape = tuple(int(v) for v in shape)
        if len(shape) not in (2, 3):
            raise ValueError(f"a belief map has 2 or 3 dimensions, not shape {shape}")
        depth = shape[0] if len(shape) == 3 else 1
        k_lo, k_hi = (0, depth - 1) if band is None else (int(band[0]), int(band[1]))
        if not 0 <= k_lo <= k_hi < depth:
            raise ValueError(f"band {band} must satisfy 0 <= k_lo <= k_hi < nz = {depth}")
        self.known = np.full(shape, UNKNOWN, dtype=np.int8)
        self.band = (k_lo, k_hi)
        self._dims = (shape[-1], shape[-2], depth)  # (nx, ny, nz)
        self._fr_bits = bitmap(shape)
        self._fr_list = np.empty(min(self.known.size, _LIST_MIN), dtype=np.int32)  # grows as needed
        self._n_list = 0  # entries of the list, some of cells no longer frontiers
        self._counts = np.zeros(tuple(-(-n // BUCKET) for n in self._dims[::-1]), dtype=np.int32)
        self.n_frontier = 0
        self._tables = _RETEST[len(shape)], _NEIGHBOURS[len(shape)]
        self._flat_views()

    def _flat_views(self) -> None:
        self._known_flat = self.known.reshape(-1)  # (views the kernels take, made once)
        self._counts_flat = self._counts.reshape(-1)
        self.layers = as_layers(self.known)  # the map as layers, and the window across them (troopers.segment)

    @classmethod
    def for_world(cls, world: object) -> "BeliefMap":
        """An all-unknown belief for a world (a :class:`~troopers.grid.Grid` or a
        :class:`~troopers.space.world.VoxelWorld`)."""
        return cls(world.shape, world.band)  # type: ignore[attr-defined]

    @property
    def shape(self) -> tuple[int, ...]:
        return self.known.shape

    def mark_changed(self, cells: np.ndarray, n: int | None = None) -> None:
        """Re-test the frontier around flat cell indices ``cells[:n]`` that just became known."""
        n = len(cells) if n is None else int(n)
        if self._n_list > 2 * self.n_frontier + _LIST_MIN:
            self._compact()
        retest, nbrs = self._tables
        if not isinstance(cells, np.ndarray) or cells.dtype != np.int64:
            cells = np.asarray(cells, dtype=np.int64)
        for lo in range(0, n, _CHUNK):  # (in chunks, so that the list grows with the frontier only)
            k = min(_CHUNK, n - lo)
            self._reserve(self._n_list + len(retest) * k)  # each re-tested cell can add at most itself
            self._n_list, self.n_frontier = update_frontiers(
                self._known_flat, *self._dims, *self.band, retest, nbrs, self._fr_bits, self._fr_list,
                self._counts_flat, self._n_list, self.n_frontier, cells[lo:] if lo else cells, k)

    def is_frontier(self, *index: np.ndarray) -> np.ndarray:
        """Frontier status of the cells ``(rows, cols)`` (in space ``(layers, rows, cols)``)."""
        return self.frontier_at(np.ravel_multi_index(tuple(np.asarray(i) for i in index), self.shape))

    def frontier_at(self, flat: np.ndarray) -> np.ndarray:
        """Frontier status of the flat cells ``flat``."""
        return bits_at(self._fr_bits, flat)

    @property
    def frontier_bits(self) -> np.ndarray:
        """The frontier as a flat bit set (:mod:`troopers.bitmap`; a view, for kernels; do not modify)."""
        return self._fr_bits

    def frontier_map(self) -> np.ndarray:
        """``bool`` of the map's shape: the frontier cells (a new array)."""
        return unpack(self._fr_bits, self.shape)

    @property
    def frontier_set(self) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
        """``(frontier bits, list, entries, block counts)``: the arrays kernels such as
        :func:`nearest_frontier` read (views; do not modify); the list's first ``entries`` hold
        every frontier cell, and may hold cells that are no longer frontiers. The counts are per
        block ``[z // BUCKET, y // BUCKET, x // BUCKET]`` (a planar map is one layer deep)."""
        return self._fr_bits, self._fr_list, self._n_list, self._counts

    def frontier_flat(self) -> np.ndarray:
        """Flat indices of the frontier cells, in the order they became frontiers (a view; do
        not modify)."""
        self._compact()
        return self._fr_list[: self.n_frontier]

    def frontier_index(self) -> np.ndarray:
        """``(n, ndim)`` array indices (``(row, col)``, in space ``(z, y, x)``) of the frontier cells."""
        return np.stack(np.unravel_index(self.frontier_flat(), self.shape), axis=1)

    def nearest(self, q: tuple[float, ...], resolution: float) -> int:
        """Flat index of the frontier cell closest to the point ``q`` [m] (``(x, y)``, in space
        ``(x, y, z)``; :func:`nearest_frontier`), -1 if none."""
        nx, ny, nz = self._dims
        qz = q[2] if len(q) == 3 else 0.5 * resolution
        return int(nearest_frontier(self._fr_bits, self._fr_list, self._n_list, self._counts, nx, ny, nz,
                                    float(q[0]), float(q[1]), float(qz), resolution))

    def _compact(self) -> None:
        if self._n_list > self.n_frontier:
            self._n_list = _compact(self._fr_bits, self._fr_list, self._n_list)

    def _reserve(self, n: int) -> None:
        """Make room for ``n`` list entries (at most one per map cell)."""
        n = min(n, self.known.size)
        if n > len(self._fr_list):
            grown = np.empty(max(n, 2 * len(self._fr_list)), dtype=np.int32)
            grown[: self._n_list] = self._fr_list[: self._n_list]
            self._fr_list = grown

    def merge(self, other: "BeliefMap") -> None:
        """Union of knowledge: take every cell ``other`` knows and this map does not, and re-test
        the frontier around those cells only."""
        if other.shape != self.shape:
            raise ValueError(f"cannot merge belief maps of shapes {other.shape} and {self.shape}")
        self.mark_changed(_union(self.known.reshape(-1), other.known.reshape(-1)))

    def rebuild_frontiers(self) -> None:
        """Recompute the frontier set from the whole map with :func:`frontier_mask` (a reference)."""
        mask = frontier_mask(self.known, self.band)
        flat = np.flatnonzero(mask).astype(np.int32)
        self._fr_bits[...] = pack(mask)
        self._n_list = self.n_frontier = 0
        self._reserve(len(flat))
        self._fr_list[: len(flat)] = flat
        self._counts[...] = 0
        index = np.unravel_index(flat, self.shape)
        if self.known.ndim == 2:
            index = (np.zeros_like(flat),) + index
        np.add.at(self._counts, tuple(i // BUCKET for i in index), 1)
        self._n_list = self.n_frontier = len(flat)

    def copy(self) -> "BeliefMap":
        """An independent copy."""
        self._compact()
        new = BeliefMap.__new__(BeliefMap)
        new.__dict__.update(self.__dict__)
        new.known = self.known.copy()
        new._fr_bits = self._fr_bits.copy()
        new._fr_list = self._fr_list[: max(self._n_list, min(_LIST_MIN, len(self._fr_list)))].copy()
        new._counts = self._counts.copy()
        new._flat_views()
        return new


def frontier_mask(known: np.ndarray, band: tuple[int, int] | None = None) -> np.ndarray:
    """Full-map reference: the ``bool`` mask of the frontier cells of an ``int8`` belief, planar
    or (with its flight ``band``) voxel (tests and references only)."""
    unknown = np.pad(known < 0, 1, constant_values=False)
    inner = tuple(slice(1, 1 + n) for n in known.shape)
    near = np.zeros(known.shape, dtype=bool)
    if known.ndim == 3:
        for axis in range(3):
            for step in (-1, 1):
                sl = list(inner)
                sl[axis] = slice(1 + step, 1 + step + known.shape[axis])
                near |= unknown[tuple(sl)]
        layers = np.zeros(known.shape[0], dtype=bool)
        layers[slice(None) if band is None else slice(band[0], band[1] + 1)] = True
        return (known == 0) & near & layers[:, None, None]
    h, w = known.shape
    blocked = np.pad(known == 1, 1, constant_values=True)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            u = unknown[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
            if dr and dc:
                sealed = blocked[1 : 1 + h, 1 + dc : 1 + dc + w] & blocked[1 + dr : 1 + dr + h, 1 : 1 + w]
                u = u & ~sealed
            near |= u
    return (known == 0) & near


def union_known(beliefs: list) -> np.ndarray:
    """What any sub-team knows (the maps never disagree on a known cell: the world is static)."""
    known = beliefs[0].known.copy()
    for b in beliefs[1:]:
        np.maximum(known, b.known, out=known)
    return known
