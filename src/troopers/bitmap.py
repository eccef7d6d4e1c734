"""Maps of one bit per cell: ``uint8 [row, col // 8]``, bit ``col % 8`` (little-endian, as
``numpy.packbits(..., axis=1, bitorder="little")``). The frontier sets of the belief maps and
the goals of the planner's searches are held this way, and so are the robots' own-sensed cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["bitmap", "bit", "set_bit", "clear_bit", "unpack"]


def bitmap(shape: tuple[int, int]) -> np.ndarray:
    """An all-zero bitmap for a map of ``shape`` cells."""
    return np.zeros((shape[0], (shape[1] + 7) // 8), dtype=np.uint8)


def unpack(bits: np.ndarray, width: int) -> np.ndarray:
    """``bool [row, col]`` of a bitmap of ``width`` columns."""
    return np.unpackbits(bits, axis=1, count=width, bitorder="little").astype(bool)


@njit(cache=True, inline="always")
def bit(bits: np.ndarray, r: int, c: int) -> bool:
    """Whether the bit of cell ``[r, c]`` is set."""
    return (bits[r, c >> 3] >> (c & 7)) & 1 == 1


@njit(cache=True, inline="always")
def set_bit(bits: np.ndarray, r: int, c: int) -> None:
    bits[r, c >> 3] |= np.uint8(1 << (c & 7))


@njit(cache=True, inline="always")
def clear_bit(bits: np.ndarray, r: int, c: int) -> None:
    bits[r, c >> 3] &= np.uint8(~(1 << (c & 7)) & 0xFF)
