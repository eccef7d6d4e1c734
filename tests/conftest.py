"""Shared fixtures: random maps and the location of the real maps in ../shared/maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED_MAPS = Path(__file__).resolve().parents[1].parent / "shared" / "maps"


def random_truth(rng: np.random.Generator, h: int, w: int, density: float) -> np.ndarray:
    """An ``int8`` truth (0 free, 1 occupied) with random blocks and a frame."""
    occ = rng.random((h, w)) < density
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ.astype(np.int8)


@pytest.fixture
def shared_maps() -> Path:
    if not SHARED_MAPS.is_dir():
        pytest.skip(f"real maps not found at {SHARED_MAPS} (the project expects ../shared/maps)")
    return SHARED_MAPS
