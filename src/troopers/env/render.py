"""``rgb_array`` frames: the team's map in the colours of the map figures, with the robots.

numpy only: the map is drawn one block of pixels per cell (unexplored light grey, obstacles not
yet seen darker grey, explored free white, known obstacles black, frontier orange, as in
:data:`troopers.viz.figures.MAP_COLOURS`), north up, and each robot as a square: blue while
active, grey once lost. A 3-D scene is drawn from above (:func:`top_view_classes`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..belief import union_known
from ..viz.figures import MAP_LUT, belief_classes

__all__ = ["frame", "render_frame", "top_view_classes", "ROBOT_RGB", "LOST_RGB"]

ROBOT_RGB = np.array([31, 119, 180], dtype=np.uint8)  # matplotlib's tab:blue, as in the animations
LOST_RGB = np.array([115, 115, 115], dtype=np.uint8)


def frame(known: np.ndarray, occupied: np.ndarray, xy: np.ndarray, active: np.ndarray, scale: int) -> np.ndarray:
    """An RGB frame ``uint8 (rows * scale, cols * scale, 3)`` of the map ``known`` (cells
    ``occupied`` in the ground truth) with the robots at ``xy`` (cell coordinates)."""
    image = MAP_LUT[belief_classes(known, occupied)]
    if scale > 1:
        image = np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)
    h, w = image.shape[:2]
    size = max(2, scale)  # robots at least 2 x 2 pixels
    for i in np.argsort(active, kind="stable"):  # active robots drawn over lost ones
        px = int(np.floor(xy[i, 0] * scale)) - size // 2
        py = int(np.floor(xy[i, 1] * scale)) - size // 2
        image[max(py, 0) : max(py + size, 0), max(px, 0) : max(px + size, 0)] = ROBOT_RGB if active[i] else LOST_RGB
    return np.ascontiguousarray(image[::-1])  # row 0 of the map is the bottom of the picture


def top_view_classes(world: Any, known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A voxel belief ``known`` seen from above as a planar map and its truth (``[y, x]``): a
    column is known once half of its flight band is (:func:`~troopers.viz.space.column_known_fraction`),
    and occupied where a building stands in the band."""
    from ..viz.space import column_known_fraction

    k_lo, k_hi = world.band
    building = world.occupied[k_lo: k_hi + 1].any(axis=0)
    share = np.nan_to_num(column_known_fraction(world, known), nan=1.0)
    return np.where(share >= 0.5, building.astype(np.int8), np.int8(-1)), building


def render_frame(sim: Any, scale: int) -> np.ndarray:
    """The :func:`frame` of a simulation's state, in either dimension."""
    known = union_known(sim.beliefs)
    occupied = sim.world.occupied
    if sim.dimension == 3:
        known, occupied = top_view_classes(sim.world, known)
    return frame(known, occupied, sim.cells[:, :2], sim.active, scale)
