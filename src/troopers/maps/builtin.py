"""Built-in named scenes, drawn from geometric primitives.

Every scene is rasterised in numpy from rectangles, polygons and partial rings (no image files), at
0.05 m per cell with the origin at ``(0, 0)`` and a one-cell wall frame around the map. All scenes
share three guarantees, checked by the test suite:

* the free space is a single 4-connected component;
* every passage is at least 0.8 m wide (most are 1 m or more);
* the bottom-left deployment region ``[0.3, 1.5] m x [0.3, 1.5] m`` is free.

The ``paper-*`` scenes imitate the environments of Renzaglia & Martinelli (SSRR 2010): figure 2
(many L- and U-shaped obstacles), figures 3-4 (a cup and two L shapes that trap a potential field
in local minima) and figure 6 (two nested C-shaped rings and a bar). They are re-drawn by hand,
not traced, so sizes and positions are approximate.

Examples
--------
>>> g = builtin_map("cup")
>>> g.shape, g.resolution
((200, 200), 0.05)
>>> "paper-fig3" in builtin_names()
True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from functools import lru_cache

import numpy as np

from ..errors import MapFormatError
from ..grid import Grid

__all__ = [
    "BUILTIN_MAPS",
    "DEFAULT_MAP",
    "RESOLUTION",
    "Canvas",
    "builtin_map",
    "builtin_names",
]

RESOLUTION = 0.05
"""Cell side (m) of every built-in scene."""

DEFAULT_MAP = "paper-fig3"
"""The scene used when no map is named."""


class Canvas:
    """A mutable occupancy raster addressed in metres, for drawing scenes.

    Cell ``[r, c]`` covers ``[c * res, (c + 1) * res) x [r * res, (r + 1) * res)`` (row 0 at the
    bottom). Rectangles are snapped to cell edges; polygons and rings fill the cells whose centres
    they contain.

    Parameters
    ----------
    width_m, height_m
        Map size in metres (rounded to whole cells).
    resolution
        Cell side in metres.

    Examples
    --------
    >>> cv = Canvas(1.0, 0.5, 0.1)
    >>> int(cv.frame().rect(0.3, 0.1, 0.5, 0.4).occupied.sum())
    32
    """

    def __init__(self, width_m: float, height_m: float, resolution: float = RESOLUTION) -> None:
        if not resolution > 0:
            raise ValueError(f"resolution must be > 0, got {resolution}")
        self.resolution = float(resolution)
        self.cols = max(1, int(round(width_m / resolution)))
        self.rows = max(1, int(round(height_m / resolution)))
        self.occupied = np.zeros((self.rows, self.cols), dtype=np.bool_)
        cx = (np.arange(self.cols) + 0.5) * self.resolution
        cy = (np.arange(self.rows) + 0.5) * self.resolution
        self._x, self._y = np.meshgrid(cx, cy)

    def _cell(self, v: float) -> int:
        return int(round(v / self.resolution))

    def frame(self, thickness: int = 1) -> Canvas:
        """Mark a border ``thickness`` cells wide as occupied."""
        t = int(thickness)
        self.occupied[:t, :] = True
        self.occupied[-t:, :] = True
        self.occupied[:, :t] = True
        self.occupied[:, -t:] = True
        return self

    def rect(self, x0: float, y0: float, x1: float, y1: float, value: bool = True) -> Canvas:
        """Set the axis-aligned rectangle ``[x0, x1) x [y0, y1)`` (metres) to ``value``."""
        c0, c1 = sorted((self._cell(x0), self._cell(x1)))
        r0, r1 = sorted((self._cell(y0), self._cell(y1)))
        self.occupied[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = value
        return self

    def polygon(self, points: Sequence[tuple[float, float]], value: bool = True) -> Canvas:
        """Set the cells whose centres lie inside the polygon ``points`` (metres, even-odd rule)."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[0] < 3 or pts.shape[1] != 2:
            raise ValueError("a polygon needs at least three (x, y) vertices")
        x, y = self._x, self._y
        inside = np.zeros(x.shape, dtype=np.bool_)
        xj, yj = pts[-1]
        for xi, yi in pts:
            if yi != yj:
                crosses = (yi > y) != (yj > y)
                x_at = (xj - xi) * (y - yi) / (yj - yi) + xi
                inside ^= crosses & (x < x_at)
            xj, yj = xi, yi
        self.occupied[inside] = value
        return self

    def rotated_rect(
        self,
        cx: float,
        cy: float,
        u0: float,
        u1: float,
        v0: float,
        v1: float,
        angle_deg: float,
        value: bool = True,
    ) -> Canvas:
        """Set a rectangle given in a frame rotated by ``angle_deg`` about ``(cx, cy)``.

        The rectangle spans ``[u0, u1]`` along the rotated x axis and ``[v0, v1]`` along the
        rotated y axis.
        """
        a = math.radians(angle_deg)
        ux, uy = math.cos(a), math.sin(a)
        vx, vy = -uy, ux
        corners = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
        return self.polygon([(cx + u * ux + v * vx, cy + u * uy + v * vy) for u, v in corners], value)

    def ring(
        self,
        cx: float,
        cy: float,
        r_in: float,
        r_out: float,
        gaps: Iterable[tuple[float, float]] = (),
        value: bool = True,
    ) -> Canvas:
        """Set an annulus with openings.

        Parameters
        ----------
        cx, cy
            Centre (metres).
        r_in, r_out
            Inner and outer radius (metres); cells with centre distance in ``[r_in, r_out]``.
        gaps
            ``(direction_deg, width_m)`` pairs: an opening centred on that direction (degrees
            counter-clockwise from +x) whose chord at the *inner* radius (its narrowest point) is
            ``width_m`` wide. The opening's sides are radial, so it widens outwards.
        value
            What to write.
        """
        dx, dy = self._x - cx, self._y - cy
        dist = np.hypot(dx, dy)
        mask = (dist >= r_in) & (dist <= r_out)
        ang = np.arctan2(dy, dx)
        for direction, width in gaps:
            half = math.asin(min(1.0, width / (2.0 * r_in)))
            diff = np.angle(np.exp(1j * (ang - math.radians(direction))))
            mask &= np.abs(diff) > half
        self.occupied[mask] = value
        return self

    def to_grid(self, name: str) -> Grid:
        """Freeze the drawing into a :class:`~troopers.grid.Grid` with origin ``(0, 0)``."""
        return Grid(self.occupied.copy(), resolution=self.resolution, origin=(0.0, 0.0), name=name)


def _cup(cv: Canvas, cx: float, cy: float, inner_w: float, depth: float, t: float, angle: float) -> None:
    """Draw a U (cup) of wall thickness ``t`` centred at ``(cx, cy)``, opening towards ``angle``."""
    half = inner_w / 2.0 + t
    # base across the bottom, arms along the opening direction
    cv.rotated_rect(cx, cy, -depth / 2.0, -depth / 2.0 + t, -half, half, angle)
    cv.rotated_rect(cx, cy, -depth / 2.0, depth / 2.0, -half, -half + t, angle)
    cv.rotated_rect(cx, cy, -depth / 2.0, depth / 2.0, half - t, half, angle)


def paper_fig2() -> Grid:
    """10 m x 10 m with several L- and U-shaped obstacles (after the paper's figure 2)."""
    cv = Canvas(10.0, 10.0).frame()
    t = 0.3
    # L near the start, corner at bottom-left
    cv.rect(2.5, 2.5, 2.5 + t, 5.5).rect(2.5, 2.5, 4.5, 2.5 + t)
    # U opening upwards, bottom right
    cv.rect(5.8, 1.2, 8.3, 1.2 + t).rect(5.8, 1.2, 5.8 + t, 3.2).rect(8.3 - t, 1.2, 8.3, 3.2)
    # U opening to the left, right side
    cv.rect(8.9 - t, 4.4, 8.9, 6.9).rect(6.7, 6.9 - t, 8.9, 6.9).rect(6.7, 4.4, 8.9, 4.4 + t)
    # inverted L (a hook) top left
    cv.rect(1.2, 7.5, 4.0, 7.5 + t).rect(4.0 - t, 6.9, 4.0, 7.5 + t)
    # L top middle
    cv.rect(5.0, 8.4, 7.5, 8.4 + t).rect(5.0, 7.6, 5.0 + t, 8.4 + t)
    # U opening downwards in the middle
    cv.rect(4.1, 5.6, 5.7, 5.6 + t).rect(4.1, 4.0, 4.1 + t, 5.6 + t).rect(5.7 - t, 4.0, 5.7, 5.6 + t)
    return cv.to_grid("paper-fig2")


def paper_fig3() -> Grid:
    """10 m x 10 m: a large cup opening away from the start corner and two L shapes.

    The cup is tilted 45 degrees so that it opens towards the top-right, away from the deployment
    corner; a potential field pulling robots towards the far side of the map traps them against
    its base. The same scene serves the paper's figures 3 and 4.
    """
    cv = Canvas(10.0, 10.0).frame()
    _cup(cv, 5.0, 5.0, inner_w=2.5, depth=3.0, t=0.35, angle=45.0)
    t = 0.35
    # L bottom right
    cv.rect(6.5, 1.5, 9.0, 1.5 + t).rect(6.5, 1.5, 6.5 + t, 3.5)
    # L top left (mirror image)
    cv.rect(1.5, 6.5, 1.5 + t, 9.0).rect(1.5, 6.5, 3.5, 6.5 + t)
    return cv.to_grid("paper-fig3")


def paper_fig6() -> Grid:
    """10 m x 10 m: two nested C-shaped rings and a bar (after the paper's figure 6)."""
    cv = Canvas(10.0, 10.0).frame()
    cv.ring(5.6, 5.6, 2.8, 3.1, gaps=[(225.0, 1.6)])
    cv.ring(5.6, 5.6, 1.4, 1.7, gaps=[(45.0, 1.3)])
    cv.rect(1.0, 3.0, 1.3, 8.8)
    return cv.to_grid("paper-fig6")


def cup() -> Grid:
    """10 m x 10 m with one large cup (U) in the middle, opening upwards."""
    cv = Canvas(10.0, 10.0).frame()
    t = 0.35
    cv.rect(2.5, 3.0, 7.5, 3.0 + t).rect(2.5, 3.0, 2.5 + t, 7.5).rect(7.5 - t, 3.0, 7.5, 7.5)
    return cv.to_grid("cup")


def rings() -> Grid:
    """10 m x 10 m with three nested rings, their openings on alternating sides."""
    cv = Canvas(10.0, 10.0).frame()
    cv.ring(5.0, 5.0, 1.0, 1.25, gaps=[(0.0, 1.1)])
    cv.ring(5.0, 5.0, 2.25, 2.5, gaps=[(180.0, 1.1)])
    cv.ring(5.0, 5.0, 3.5, 3.75, gaps=[(90.0, 1.1)])
    return cv.to_grid("rings")


def office() -> Grid:
    """12 m x 8 m: a corridor with four rooms below and three above, 1 m doors."""
    cv = Canvas(12.0, 8.0).frame()
    w = 0.1
    lo, hi = 3.3, 4.8  # corridor between y = lo + w and y = hi
    cv.rect(0.0, lo, 12.0, lo + w).rect(0.0, hi, 12.0, hi + w)
    # rooms below, walls at x = 3, 6, 9; a door into the corridor for each
    for x in (3.0, 6.0, 9.0):
        cv.rect(x, 0.0, x + w, lo)
    for x0 in (0.0, 3.0, 6.0, 9.0):
        cv.rect(x0 + 1.0, lo, x0 + 2.0, lo + w, value=False)
    # a door between the two left rooms below
    cv.rect(3.0, 0.8, 3.0 + w, 1.8, value=False)
    # rooms above, walls at x = 4, 8
    for x in (4.0, 8.0):
        cv.rect(x, hi, x + w, 8.0)
    for x0 in (0.0, 4.0, 8.0):
        cv.rect(x0 + 1.5, hi, x0 + 2.5, hi + w, value=False)
    cv.frame()
    return cv.to_grid("office")


def open_area() -> Grid:
    """10 m x 10 m with nothing but the frame."""
    return Canvas(10.0, 10.0).frame().to_grid("open")


BUILTIN_MAPS: dict[str, Callable[[], Grid]] = {
    "paper-fig2": paper_fig2,
    "paper-fig3": paper_fig3,
    "paper-fig6": paper_fig6,
    "cup": cup,
    "rings": rings,
    "office": office,
    "open": open_area,
}
"""Scene name -> function building it."""


def builtin_names() -> list[str]:
    """Names of the built-in scenes, in a stable order.

    Returns
    -------
    list of str
        The keys of :data:`BUILTIN_MAPS`.
    """
    return list(BUILTIN_MAPS)


@lru_cache(maxsize=None)
def _build(name: str) -> Grid:
    return BUILTIN_MAPS[name]()


def builtin_map(name: str) -> Grid:
    """Build (once, then cached) the built-in scene ``name``.

    Parameters
    ----------
    name
        One of :func:`builtin_names`.

    Returns
    -------
    Grid
        The scene; its array is read-only, so sharing the cached object is safe.

    Raises
    ------
    MapFormatError
        When ``name`` is not a built-in scene (the message lists the names).
    """
    if name not in BUILTIN_MAPS:
        raise MapFormatError(
            f"unknown built-in map {name!r}; built-in maps are: {', '.join(builtin_names())}"
        )
    return _build(name)
