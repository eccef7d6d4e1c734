"""Map geometry: an occupancy grid with resolution and origin, and world <-> cell transforms.

Conventions follow ROS ``nav_msgs/OccupancyGrid``: the array is indexed ``[row, col]`` with
row 0 at the bottom (smallest y), ``origin`` is the world pose (metres) of the lower-left corner
of cell ``[0, 0]``, and everything outside the array is occupied.

Inside the simulator positions are kept in *cell coordinates*: continuous ``(x, y)`` in units of
cells measured from the origin, so that cell ``[r, c]`` covers ``[c, c + 1) x [r, r + 1)``.
Every geometric test then works on integer cell boundaries, which is what keeps line of sight,
path shortening and motion clipping consistent with one another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["UNKNOWN", "FREE", "OCCUPIED", "Grid"]

UNKNOWN = np.int8(-1)
FREE = np.int8(0)
OCCUPIED = np.int8(1)


@dataclass(frozen=True, eq=False)
class Grid:
    """A ground-truth occupancy grid.

    Parameters
    ----------
    occupied
        Boolean array ``[row, col]``, True where a cell is an obstacle; row 0 is the bottom.
    resolution
        Cell side in metres.
    origin
        World ``(x, y)`` in metres of the lower-left corner of cell ``[0, 0]``.
    name
        A label for reports.

    Examples
    --------
    >>> g = Grid(np.zeros((20, 40), bool), resolution=0.5, origin=(-1.0, 2.0))
    >>> g.width_m, g.height_m
    (20.0, 10.0)
    >>> g.world_to_cell(0.1, 2.6)
    (1, 2)
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    name: str = "map"

    def __post_init__(self) -> None:
        occ = np.ascontiguousarray(self.occupied, dtype=np.bool_)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"occupancy grid must be a non-empty 2-D array, got shape {occ.shape}")
        if not (self.resolution > 0 and np.isfinite(self.resolution)):
            raise ValueError(f"resolution must be > 0 (metres per cell), got {self.resolution}")
        occ.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def band(self) -> None:
        """A planar map has no flight band (a voxel scene's :attr:`~troopers.space.world.VoxelWorld.band`)."""
        return None

    @property
    def width_m(self) -> float:
        return self.occupied.shape[1] * self.resolution

    @property
    def height_m(self) -> float:
        return self.occupied.shape[0] * self.resolution

    @property
    def free(self) -> np.ndarray:
        """Boolean mask of free cells."""
        return ~self.occupied

    def to_cell_coords(self, xy: np.ndarray) -> np.ndarray:
        """World metres ``(..., 2)`` -> continuous cell coordinates ``(..., 2)``."""
        xy = np.asarray(xy, dtype=np.float64)
        return (xy - np.asarray(self.origin)) / self.resolution

    def to_world(self, cxy: np.ndarray) -> np.ndarray:
        """Continuous cell coordinates ``(..., 2)`` -> world metres ``(..., 2)``."""
        cxy = np.asarray(cxy, dtype=np.float64)
        return cxy * self.resolution + np.asarray(self.origin)

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The ``(row, col)`` of the cell containing world point ``(x, y)`` (may lie outside)."""
        cx, cy = self.to_cell_coords(np.array([x, y]))
        return int(np.floor(cy)), int(np.floor(cx))

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """World ``(x, y)`` of the centre of cell ``[row, col]``."""
        x, y = self.to_world(np.array([col + 0.5, row + 0.5]))
        return float(x), float(y)

    def inside(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    def is_free_world(self, x: float, y: float) -> bool:
        """True when world point ``(x, y)`` lies in a free cell of the map."""
        r, c = self.world_to_cell(x, y)
        return self.inside(r, c) and not self.occupied[r, c]
