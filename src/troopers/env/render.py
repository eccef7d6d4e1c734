"""``rgb_array`` frames: the team's map in the colours of the map figures, with the robots.

numpy only: the map is drawn one block of pixels per cell (unexplored light grey, obstacles not
yet seen darker grey, explored free white, known obstacles black, frontier orange, as in
:data:`troopers.viz.figures.MAP_COLOURS`), north up, and each robot as a square: blue while
active, grey once lost.
"""

from __future__ import annotations

import numpy as np

from ..viz.figures import MAP_LUT, belief_classes

__all__ = ["frame", "ROBOT_RGB", "LOST_RGB"]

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
