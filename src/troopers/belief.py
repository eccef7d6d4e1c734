"""A sub-team's belief map with an incrementally maintained frontier set.

Cells are unknown / free / occupied (``int8`` -1 / 0 / 1, docs/model.md). A *frontier cell* is
a known-free cell with at least one unknown 8-neighbour (Yamauchi 1997; Renzaglia & Martinelli
2010, section II) through which a robot could pass: a diagonal unknown neighbour whose two side
cells are both known occupied does not count. Robots never cut corners, so such a cell (the inside
corner of an L-shaped wall, say) can neither be entered nor seen from the free cell; counting it
would leave a frontier in every concave corner that only a robot standing in the corner could
resolve. Cells outside the map are known occupied.

The frontier set is a bitmap (one bit per cell, :mod:`troopers.bitmap`) with a list of its cells,
so that adding, removing and listing cost only the cells touched: after a scan only the newly
known cells and their 8 neighbours are re-tested. A cell that stops being a frontier never
becomes one again (knowledge only grows), so its list entry is left in place and dropped when the
list is next compacted. A coarse count of frontier cells per :data:`BUCKET` x :data:`BUCKET`
block lets :func:`nearest_frontier` search outward from a point and stop early, so a query costs
what lies near the point, not the size of the frontier set. A sub-team's map thus holds 1 byte
(the map) and 1 bit (the frontier) per cell.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bitmap import bit, bitmap, bits_at, clear_bit, pack, set_bit, unpack
from .grid import UNKNOWN

__all__ = ["union_known", "BeliefMap", "frontier_mask", "nearest_frontier", "BUCKET"]

BUCKET = 8  # cells per side of the blocks whose frontier cells are counted
_BRUTE_MAX = 512  # up to this many frontier cells a query scans the list instead
_LIST_MIN = 1 << 12  # first capacity of the frontier list
_CHUNK = 1 << 12  # changed cells re-tested per kernel call


@njit(cache=True)
def _occupied_or_outside(known: np.ndarray, r: int, c: int) -> bool:
    h, w = known.shape
    return r < 0 or r >= h or c < 0 or c >= w or known[r, c] == 1


@njit(cache=True)
def _is_frontier(known: np.ndarray, r: int, c: int) -> bool:
    if known[r, c] != 0:
        return False
    h, w = known.shape
    for dr in range(-1, 2):
        rr = r + dr
        if rr < 0 or rr >= h:
            continue
        for dc in range(-1, 2):
            cc = c + dc
            if cc < 0 or cc >= w or known[rr, cc] >= 0:
                continue
            if dr == 0 or dc == 0:
                return True
            if not (_occupied_or_outside(known, r, cc) and _occupied_or_outside(known, rr, c)):
                return True
    return False


@njit(cache=True)
def _retest(known: np.ndarray, fr_bits: np.ndarray, fr_list: np.ndarray, counts: np.ndarray, n_list: int,
            r: int, c: int) -> tuple[int, int]:
    """Re-test ``[r, c]``; returns the change of (list entries, frontier cells)."""
    now = _is_frontier(known, r, c)
    was = bit(fr_bits, r, c)
    if now and not was:
        set_bit(fr_bits, r, c)
        fr_list[n_list] = r * known.shape[1] + c
        counts[r // BUCKET, c // BUCKET] += 1
        return 1, 1
    if was and not now:  # its list entry stays until the list is compacted
        clear_bit(fr_bits, r, c)
        counts[r // BUCKET, c // BUCKET] -= 1
        return 0, -1
    return 0, 0


@njit(cache=True)
def update_frontiers(
    known: np.ndarray, fr_bits: np.ndarray, fr_list: np.ndarray, counts: np.ndarray, n_list: int, n_fr: int,
    cells: np.ndarray, n_cells: int,
) -> tuple[int, int]:
    """Re-test the frontier status of ``cells[:n_cells]`` (flat indices) and their neighbours;
    returns the new numbers of list entries and of frontier cells."""
    h, w = known.shape
    for k in range(n_cells):
        r0 = cells[k] // w
        c0 = cells[k] % w
        for r in range(max(0, r0 - 1), min(h, r0 + 2)):
            for c in range(max(0, c0 - 1), min(w, c0 + 2)):
                d_list, d_fr = _retest(known, fr_bits, fr_list, counts, n_list, r, c)
                n_list += d_list
                n_fr += d_fr
    return n_list, n_fr


@njit(cache=True)
def _compact(fr_bits: np.ndarray, fr_list: np.ndarray, n_list: int, w: int) -> int:
    """Drop the entries of cells that are no longer frontiers, keeping the order; returns the count."""
    n = 0
    for k in range(n_list):
        f = fr_list[k]
        if bit(fr_bits, f // w, f % w):
            fr_list[n] = f
            n += 1
    return n


@njit(cache=True)
def _union(dst: np.ndarray, src: np.ndarray) -> np.ndarray:
    """Take into ``dst`` what only ``src`` knows; returns the flat indices of the cells taken."""
    h, w = dst.shape
    changed = np.empty(64, dtype=np.int64)
    n = 0
    for r in range(h):
        for c in range(w):
            if dst[r, c] < 0 and src[r, c] >= 0:
                dst[r, c] = src[r, c]
                if n == changed.shape[0]:
                    changed = np.concatenate((changed, np.empty(n, dtype=np.int64)))
                changed[n] = r * w + c
                n += 1
    return changed[:n]


@njit(cache=True)
def nearest_frontier(fr_bits: np.ndarray, fr_list: np.ndarray, n_list: int, counts: np.ndarray, w: int,
                     qx: float, qy: float, resolution: float) -> int:
    """The frontier cell whose centre is closest to the point ``(qx, qy)`` [m], or -1 if none;
    of equally close ones the lowest flat index.

    The same cell as a scan of the whole frontier that computes the squared distance in metres
    the same way: a short list (``fr_list[:n_list]``, which may hold cells that are no longer
    frontiers) is scanned; otherwise the blocks are visited ring by ring outward from the point's
    block, skipping empty blocks, until no unvisited block can hold a closer cell.
    """
    h = fr_bits.shape[0]
    best = np.inf
    best_f = -1
    if n_list <= _BRUTE_MAX:
        for k in range(n_list):
            f = fr_list[k]
            if not bit(fr_bits, f // w, f % w):
                continue
            d2 = ((f % w + 0.5) * resolution - qx) ** 2 + ((f // w + 0.5) * resolution - qy) ** 2
            if d2 < best or (d2 == best and f < best_f):
                best = d2
                best_f = f
        return best_f
    bh, bw = counts.shape
    side = BUCKET * resolution
    bx = min(max(int(math.floor(qx / side)), 0), bw - 1)
    by = min(max(int(math.floor(qy / side)), 0), bh - 1)
    for ring in range(max(bh, bw) + 1):
        if ring > 0 and best_f >= 0:
            # every block of this ring lies at least this far (less a rounding margin) from q
            gap = min(qx - (bx - ring + 1) * side, (bx + ring) * side - qx,
                      qy - (by - ring + 1) * side, (by + ring) * side - qy)
            if gap > 0 and gap * gap > best * (1 + 1e-9) + 1e-12:
                break
        if bx - ring < 0 and by - ring < 0 and bx + ring >= bw and by + ring >= bh:
            break
        for j in range(by - ring, by + ring + 1):
            if j < 0 or j >= bh:
                continue
            edge = j == by - ring or j == by + ring
            step = 1 if edge else 2 * ring
            for i in range(bx - ring, bx + ring + 1, max(step, 1)):
                if i < 0 or i >= bw or counts[j, i] == 0:
                    continue
                for r in range(j * BUCKET, min((j + 1) * BUCKET, h)):
                    py = (r + 0.5) * resolution
                    for c in range(i * BUCKET, min((i + 1) * BUCKET, w)):
                        if not bit(fr_bits, r, c):
                            continue
                        d2 = ((c + 0.5) * resolution - qx) ** 2 + (py - qy) ** 2
                        f = r * w + c
                        if d2 < best or (d2 == best and f < best_f):
                            best = d2
                            best_f = f
    return best_f


class BeliefMap:
    """What one sub-team knows: the ``int8`` map and its frontier set.

    Examples
    --------
    >>> b = BeliefMap((3, 4))
    >>> b.known[1, 1] = 0
    >>> b.mark_changed(np.array([1 * 4 + 1]))
    >>> b.frontier_rc().tolist()
    [[1, 1]]
    """

    def __init__(self, shape: tuple[int, int]):
        h, w = shape
        self.known = np.full((h, w), UNKNOWN, dtype=np.int8)
        self._fr_bits = bitmap((h, w))
        self._fr_list = np.empty(min(h * w, _LIST_MIN), dtype=np.int32)  # grows as needed
        self._n_list = 0  # entries of the list, some of cells no longer frontiers
        self._counts = np.zeros(((h + BUCKET - 1) // BUCKET, (w + BUCKET - 1) // BUCKET), dtype=np.int32)
        self.n_frontier = 0

    @property
    def shape(self) -> tuple[int, int]:
        return self.known.shape  # type: ignore[return-value]

    def mark_changed(self, cells: np.ndarray, n: int | None = None) -> None:
        """Re-test the frontier around flat cell indices that just became known."""
        n = len(cells) if n is None else n
        if self._n_list > 2 * self.n_frontier + _LIST_MIN:
            self._compact()
        for lo in range(0, n, _CHUNK):  # (in chunks, so that the list grows with the frontier only)
            k = min(_CHUNK, n - lo)
            self._reserve(self._n_list + 9 * k)  # each re-tested cell can add at most itself
            self._n_list, self.n_frontier = update_frontiers(self.known, self._fr_bits, self._fr_list, self._counts,
                                                             self._n_list, self.n_frontier, cells[lo:], k)

    def is_frontier(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Frontier status of the given cells (vectorised look-up)."""
        return bits_at(self._fr_bits, rows, cols)

    def frontier_at(self, flat: np.ndarray) -> np.ndarray:
        """Frontier status of the flat cells ``flat`` (``row * cols + col``)."""
        flat = np.asarray(flat, dtype=np.int64)
        w = self.known.shape[1]
        return bits_at(self._fr_bits, flat // w, flat % w)

    @property
    def frontier_bits(self) -> np.ndarray:
        """``uint8 [row, col // 8]``: bit ``col % 8`` set for frontier cells (:mod:`troopers.bitmap`)."""
        return self._fr_bits

    def frontier_map(self) -> np.ndarray:
        """``bool [row, col]``: the frontier cells (a new array)."""
        return unpack(self._fr_bits, self.shape[1])

    @property
    def frontier_set(self) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
        """``(frontier bits, list, entries, block counts)``: the arrays kernels such as
        :func:`nearest_frontier` read (views; do not modify); the list's first ``entries`` hold
        every frontier cell, and may hold cells that are no longer frontiers."""
        return self._fr_bits, self._fr_list, self._n_list, self._counts

    def frontier_flat(self) -> np.ndarray:
        """Flat indices of the frontier cells, in the order they became frontiers (a view; do
        not modify)."""
        self._compact()
        return self._fr_list[: self.n_frontier]

    def frontier_rc(self) -> np.ndarray:
        """``(n, 2)`` array of ``(row, col)`` of the frontier cells."""
        flat = self.frontier_flat()
        w = self.shape[1]
        return np.stack([flat // w, flat % w], axis=1)

    def nearest(self, qx: float, qy: float, resolution: float) -> int:
        """Flat index of the frontier cell closest to ``(qx, qy)`` [m] (:func:`nearest_frontier`)."""
        return int(nearest_frontier(self._fr_bits, self._fr_list, self._n_list, self._counts, self.shape[1],
                                    qx, qy, resolution))

    def _compact(self) -> None:
        if self._n_list > self.n_frontier:
            self._n_list = _compact(self._fr_bits, self._fr_list, self._n_list, self.shape[1])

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
        self.mark_changed(_union(self.known, other.known))

    def rebuild_frontiers(self) -> None:
        """Recompute the frontier set from the whole map with :func:`frontier_mask` (a reference)."""
        mask = frontier_mask(self.known)
        flat = np.flatnonzero(mask).astype(np.int32)
        self._fr_bits[...] = pack(mask)
        self._n_list = self.n_frontier = 0
        self._reserve(len(flat))
        self._fr_list[: len(flat)] = flat
        self._counts[...] = 0
        np.add.at(self._counts, (flat // self.shape[1] // BUCKET, flat % self.shape[1] // BUCKET), 1)
        self._n_list = self.n_frontier = len(flat)

    def copy(self) -> "BeliefMap":
        self._compact()
        new = BeliefMap.__new__(BeliefMap)
        new.known = self.known.copy()
        new._fr_bits = self._fr_bits.copy()
        new._fr_list = self._fr_list[: max(self._n_list, min(_LIST_MIN, len(self._fr_list)))].copy()
        new._n_list = self._n_list
        new._counts = self._counts.copy()
        new.n_frontier = self.n_frontier
        return new


def frontier_mask(known: np.ndarray) -> np.ndarray:
    """Full-map reference: boolean mask of frontier cells of an ``int8`` belief (tests only)."""
    h, w = known.shape
    unknown = np.pad(known < 0, 1, constant_values=False)
    blocked = np.pad(known == 1, 1, constant_values=True)
    out = np.zeros((h, w), dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            u = unknown[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
            if dr and dc:
                sealed = blocked[1 : 1 + h, 1 + dc : 1 + dc + w] & blocked[1 + dr : 1 + dr + h, 1 : 1 + w]
                u = u & ~sealed
            out |= u
    return (known == 0) & out


def union_known(beliefs: list) -> np.ndarray:
    """What any sub-team knows (the maps never disagree on a known cell: the world is static)."""
    known = beliefs[0].known.copy()
    for b in beliefs[1:]:
        np.maximum(known, b.known, out=known)
    return known
