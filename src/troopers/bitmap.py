"""Maps of one bit per cell: ``uint8 [row, col // 8]``, bit ``col % 8`` (little-endian, as
``numpy.packbits(..., axis=1, bitorder="little")``). The frontier sets of the belief maps and
the goals of the planner's searches are held this way, and so are the robots' own-sensed cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["bitmap", "bit", "set_bit", "clear_bit", "pack", "unpack", "bits_at", "set_bits"]


def bitmap(shape: tuple[int, int]) -> np.ndarray:
    """An all-zero bitmap for a map of ``shape`` cells."""
    return np.zeros((shape[0], (shape[1] + 7) // 8), dtype=np.uint8)


def pack(mask: np.ndarray) -> np.ndarray:
    """The bitmap of a ``bool [row, col]`` mask."""
    return np.packbits(mask, axis=1, bitorder="little")


def unpack(bits: np.ndarray, width: int) -> np.ndarray:
    """``bool [row, col]`` of a bitmap of ``width`` columns."""
    return np.unpackbits(bits, axis=1, count=width, bitorder="little").astype(bool)


def bits_at(bits: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Whether the bits of the cells ``[rows, cols]`` are set (vectorised)."""
    return (bits[rows, cols >> 3] >> (cols & 7)) & 1 == 1


def set_bits(bits: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> None:
    """Set the bits of the cells ``[rows, cols]`` (vectorised; cells may share a byte)."""
    np.bitwise_or.at(bits, (rows, cols >> 3), (1 << (cols & 7)).astype(np.uint8))


@njit(cache=True)
def bit(bits: np.ndarray, r: int, c: int) -> bool:
    """Whether the bit of cell ``[r, c]`` is set."""
    return (bits[r, c >> 3] >> (c & 7)) & 1 == 1


@njit(cache=True)
def set_bit(bits: np.ndarray, r: int, c: int) -> None:
    bits[r, c >> 3] |= np.uint8(1 << (c & 7))


@njit(cache=True)
def clear_bit(bits: np.ndarray, r: int, c: int) -> None:
    bits[r, c >> 3] &= np.uint8(~(1 << (c & 7)) & 0xFF)
