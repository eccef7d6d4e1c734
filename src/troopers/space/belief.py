"""A sub-team's 3-D belief: the voxel map it knows and its incrementally kept frontier.

Voxels are unknown / free / occupied (``int8`` -1 / 0 / 1), indexed ``[z, y, x]``. A *frontier
voxel* is a known-free voxel inside the flight band (layers ``k_lo .. k_hi``) with at least one
unknown 6-neighbour inside the scene (the face neighbours: a MAV passes from voxel to voxel
through faces; outside the scene counts as known occupied).

The frontier is held as a flat bit set (bit ``f & 7`` of byte ``f >> 3`` for the flat index
``f = (z * ny + y) * nx + x``) and a list of its voxels. After a scan only the newly known
voxels and their 6 neighbours are re-tested (:meth:`VoxelBelief.mark_changed`), so an update
costs what was sensed, not the scene. A voxel that stops being a frontier never becomes one
again (knowledge only grows), so its list entry is left in place and dropped when the list is
next compacted: adding and removing cost O(1), listing the frontier the length of the list,
and the belief holds 1 byte (the map) and 1 bit (the frontier) per voxel.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["VoxelBelief", "frontier_oracle", "update_frontier3d"]

_LIST_MIN = 1 << 12  # first capacity of the frontier list
_CHUNK = 1 << 14  # changed voxels re-tested per kernel call


@njit(cache=True)
def _is_frontier(known: np.ndarray, k: int, j: int, i: int, k_lo: int, k_hi: int) -> bool:
    if k < k_lo or k > k_hi or known[k, j, i] != 0:
        return False
    nz, ny, nx = known.shape
    return ((i > 0 and known[k, j, i - 1] < 0) or (i < nx - 1 and known[k, j, i + 1] < 0)
            or (j > 0 and known[k, j - 1, i] < 0) or (j < ny - 1 and known[k, j + 1, i] < 0)
            or (k > 0 and known[k - 1, j, i] < 0) or (k < nz - 1 and known[k + 1, j, i] < 0))


@njit(cache=True)
def _retest(known: np.ndarray, bits: np.ndarray, fr_list: np.ndarray, n_list: int, k: int, j: int, i: int,
            k_lo: int, k_hi: int) -> tuple[int, int]:
    """Re-test the voxel ``[k, j, i]``; returns the change of (list entries, frontier voxels)."""
    nz, ny, nx = known.shape
    f = (k * ny + j) * nx + i
    now = _is_frontier(known, k, j, i, k_lo, k_hi)
    was = (bits[f >> 3] >> (f & 7)) & 1 == 1
    if now and not was:
        bits[f >> 3] |= np.uint8(1 << (f & 7))
        fr_list[n_list] = f
        return 1, 1
    if was and not now:  # its list entry stays until the list is compacted
        bits[f >> 3] &= np.uint8(~(1 << (f & 7)) & 0xFF)
        return 0, -1
    return 0, 0


@njit(cache=True)
def update_frontier3d(known: np.ndarray, bits: np.ndarray, fr_list: np.ndarray, n_list: int, n_fr: int,
                      cells: np.ndarray, n_cells: int, k_lo: int, k_hi: int) -> tuple[int, int]:
    """Re-test the frontier status of the voxels ``cells[:n_cells]`` (flat indices) and of their
    6 neighbours; returns the new numbers of list entries and of frontier voxels. The list must
    have room for ``7 * n_cells`` more entries."""
    nz, ny, nx = known.shape
    for t in range(n_cells):
        f = cells[t]
        i = f % nx
        j = (f // nx) % ny
        k = f // (nx * ny)
        for dk, dj, di in ((0, 0, 0), (0, 0, -1), (0, 0, 1), (0, -1, 0), (0, 1, 0), (-1, 0, 0), (1, 0, 0)):
            kk, jj, ii = k + dk, j + dj, i + di
            if 0 <= ii < nx and 0 <= jj < ny and 0 <= kk < nz:
                d_list, d_fr = _retest(known, bits, fr_list, n_list, kk, jj, ii, k_lo, k_hi)
                n_list += d_list
                n_fr += d_fr
    return n_list, n_fr


@njit(cache=True)
def _compact(bits: np.ndarray, fr_list: np.ndarray, n_list: int) -> int:
    """Drop the entries of voxels that are no longer frontiers, keeping the order."""
    n = 0
    for t in range(n_list):
        f = fr_list[t]
        if (bits[f >> 3] >> (f & 7)) & 1:
            fr_list[n] = f
            n += 1
    return n


@njit(cache=True)
def _union(dst: np.ndarray, src: np.ndarray) -> np.ndarray:
    """Take into ``dst`` (flat ``int8``) what only ``src`` knows; returns the flat indices taken."""
    changed = np.empty(256, dtype=np.int64)
    n = 0
    for f in range(dst.shape[0]):
        if dst[f] < 0 and src[f] >= 0:
            dst[f] = src[f]
            if n == changed.shape[0]:
                changed = np.concatenate((changed, np.empty(n, dtype=np.int64)))
            changed[n] = f
            n += 1
    return changed[:n]


class VoxelBelief:
    """What one sub-team knows of the scene: the ``int8`` voxel map and its frontier.

    Parameters
    ----------
    shape
        ``(nz, ny, nx)`` of the scene.
    band
        ``(k_lo, k_hi)``: the layers of the flight band (inclusive;
        :attr:`~troopers.space.world.VoxelWorld.band`).

    Examples
    --------
    >>> b = VoxelBelief((3, 3, 4), band=(0, 2))
    >>> b.known[1, 1, 1] = 0
    >>> b.mark_changed(np.array([(1 * 3 + 1) * 4 + 1]))
    >>> b.n_frontier, b.frontier_flat().tolist()
    (1, [17])
    """

    def __init__(self, shape: tuple[int, int, int], band: tuple[int, int]):
        nz, ny, nx = (int(v) for v in shape)
        k_lo, k_hi = (int(v) for v in band)
        if not 0 <= k_lo <= k_hi < nz:
            raise ValueError(f"band {band} must satisfy 0 <= k_lo <= k_hi < nz = {nz}")
        self.known = np.full((nz, ny, nx), -1, dtype=np.int8)
        self.band = (k_lo, k_hi)
        self._bits = np.zeros(nz * ny * nx // 8 + 1, dtype=np.uint8)
        self._list = np.empty(min(nz * ny * nx, _LIST_MIN), dtype=np.int64)  # grows as needed
        self._n_list = 0  # entries of the list, some of voxels no longer frontiers
        self.n_frontier = 0

    @classmethod
    def for_world(cls, world: object) -> "VoxelBelief":
        """An all-unknown belief for a :class:`~troopers.space.world.VoxelWorld`."""
        return cls(world.shape, world.band)  # type: ignore[attr-defined]

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.known.shape  # type: ignore[return-value]

    def mark_changed(self, new_cells: np.ndarray, n: int | None = None) -> None:
        """Re-test the frontier around the voxels ``new_cells[:n]`` (flat indices) that just
        became known in :attr:`known`."""
        n = len(new_cells) if n is None else int(n)
        if self._n_list > 2 * self.n_frontier + _LIST_MIN:
            self._compact()
        cells = np.asarray(new_cells, dtype=np.int64)
        for lo in range(0, n, _CHUNK):
            k = min(_CHUNK, n - lo)
            self._reserve(self._n_list + 7 * k)
            self._n_list, self.n_frontier = update_frontier3d(self.known, self._bits, self._list, self._n_list,
                                                              self.n_frontier, cells[lo:], k, *self.band)

    @property
    def frontier_bits(self) -> np.ndarray:
        """``uint8 [nz * ny * nx // 8 + 1]``: bit ``f & 7`` of byte ``f >> 3`` set for frontier
        voxels (a view, for kernels; do not modify)."""
        return self._bits

    def frontier_map(self) -> np.ndarray:
        """``bool [z, y, x]``: the frontier voxels (a new array)."""
        n = self.known.size
        return np.unpackbits(self._bits, count=n, bitorder="little").astype(bool).reshape(self.shape)

    def frontier_at(self, flat: np.ndarray) -> np.ndarray:
        """Whether each of the voxels ``flat`` (flat indices) is a frontier voxel."""
        flat = np.asarray(flat, dtype=np.int64)
        return ((self._bits[flat >> 3] >> (flat & 7)) & 1).astype(bool)

    def is_frontier(self, layers: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Whether each voxel ``(layers[k], rows[k], cols[k])`` (z, y, x) is a frontier voxel."""
        nz, ny, nx = self.shape
        return self.frontier_at((np.asarray(layers) * ny + np.asarray(rows)) * nx + np.asarray(cols))

    def frontier_flat(self) -> np.ndarray:
        """Flat indices ``(z * ny + y) * nx + x`` of the frontier voxels, in the order they became
        frontiers (a view; do not modify)."""
        self._compact()
        return self._list[: self.n_frontier]

    def frontier_xyz(self) -> np.ndarray:
        """``(n, 3)`` integer voxel indices ``(x, y, z)`` of the frontier voxels."""
        f = self.frontier_flat()
        nz, ny, nx = self.shape
        return np.stack([f % nx, (f // nx) % ny, f // (nx * ny)], axis=1)

    def merge(self, other: "VoxelBelief") -> None:
        """Union of knowledge: take every voxel ``other`` knows and this belief does not, then
        re-test the frontier around those voxels only."""
        if other.shape != self.shape:
            raise ValueError(f"cannot merge beliefs of shapes {other.shape} and {self.shape}")
        self.mark_changed(_union(self.known.reshape(-1), other.known.reshape(-1)))

    def copy(self) -> "VoxelBelief":
        """An independent copy."""
        self._compact()
        new = VoxelBelief.__new__(VoxelBelief)
        new.known = self.known.copy()
        new.band = self.band
        new._bits = self._bits.copy()
        new._list = self._list[: max(self._n_list, min(_LIST_MIN, len(self._list)))].copy()
        new._n_list = self._n_list
        new.n_frontier = self.n_frontier
        return new

    def rebuild(self) -> None:
        """Recompute the frontier from the whole map (:func:`frontier_oracle`; a reference)."""
        flat = np.flatnonzero(frontier_oracle(self.known, self.band))
        self._bits[:] = 0
        np.bitwise_or.at(self._bits, flat >> 3, (1 << (flat & 7)).astype(np.uint8))
        self._n_list = 0
        self._reserve(len(flat))
        self._list[: len(flat)] = flat
        self._n_list = self.n_frontier = len(flat)

    def _compact(self) -> None:
        if self._n_list > self.n_frontier:
            self._n_list = _compact(self._bits, self._list, self._n_list)

    def _reserve(self, n: int) -> None:
        n = min(n, self.known.size)
        if n > len(self._list):
            grown = np.empty(max(n, 2 * len(self._list)), dtype=np.int64)
            grown[: self._n_list] = self._list[: self._n_list]
            self._list = grown


def frontier_oracle(known: np.ndarray, band: tuple[int, int]) -> np.ndarray:
    """Full-recompute reference: ``bool [z, y, x]`` of the frontier voxels of ``known``."""
    unknown = np.pad(known < 0, 1, constant_values=False)
    nz, ny, nx = known.shape
    near = np.zeros(known.shape, dtype=bool)
    for axis in range(3):
        for step in (-1, 1):
            sl = [slice(1, 1 + nz), slice(1, 1 + ny), slice(1, 1 + nx)]
            sl[axis] = slice(1 + step, 1 + step + known.shape[axis])
            near |= unknown[tuple(sl)]
    layers = np.zeros(nz, dtype=bool)
    layers[band[0] : band[1] + 1] = True
    return (known == 0) & near & layers[:, None, None]
