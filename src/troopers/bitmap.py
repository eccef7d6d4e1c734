"""Sets of cells held as one bit per cell, in any dimension: ``uint8 [(cells + 7) // 8]``, bit
``f & 7`` of byte ``f >> 3`` for the flat cell index ``f`` (little-endian, as
``numpy.packbits(mask.ravel(), bitorder="little")``). The frontier sets of the belief maps and
the goals of the planner's searches are held this way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["bitmap", "bit", "set_bit", "clear_bit", "pack", "unpack", "bits_at", "set_bits"]


def bitmap(shape: tuple[int, ...]) -> np.ndarray:
    """An all-zero bitmap for a map of ``shape`` cells."""
    return np.zeros((int(np.prod(shape)) + 7) // 8, dtype=np.uint8)


def pack(mask: np.ndarray) -> np.ndarray:
    """The bitmap of a ``bool`` mask of any shape."""
    return np.packbits(mask.ravel(), bitorder="little")


def unpack(bits: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """The ``bool`` mask of ``shape`` a bitmap holds."""
    return np.unpackbits(bits, count=int(np.prod(shape)), bitorder="little").astype(bool).reshape(shape)


def bits_at(bits: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Whether the bits of the flat cells ``flat`` are set (vectorised)."""
    flat = np.asarray(flat, dtype=np.int64)
    return (bits[flat >> 3] >> (flat & 7)) & 1 == 1


def set_bits(bits: np.ndarray, flat: np.ndarray) -> None:
    """Set the bits of the flat cells ``flat`` (vectorised; cells may share a byte)."""
    flat = np.asarray(flat, dtype=np.int64)
    np.bitwise_or.at(bits, flat >> 3, (1 << (flat & 7)).astype(np.uint8))


@njit(cache=True)
def bit(bits: np.ndarray, f: int) -> bool:
    """Whether the bit of the flat cell ``f`` is set."""
    return (bits[f >> 3] >> (f & 7)) & 1 == 1


@njit(cache=True)
def set_bit(bits: np.ndarray, f: int) -> None:
    bits[f >> 3] |= np.uint8(1 << (f & 7))


@njit(cache=True)
def clear_bit(bits: np.ndarray, f: int) -> None:
    bits[f >> 3] &= np.uint8(~(1 << (f & 7)) & 0xFF)
