"""The paper's figures for one run: the final map (Renzaglia & Martinelli 2010, fig. 1: explored,
unexplored, frontier; starts as black dots, final positions in blue, trajectories in red) and the
explored fraction over time (figs. 5 and 7). Functions take ``ax=None`` and return their artists.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..belief import frontier_mask

if TYPE_CHECKING:
    from ..metrics import Result

__all__ = ["plot_map", "plot_coverage", "coverage_axes", "save_figures", "belief_classes", "block_classes",
           "map_extent", "MAP_COLOURS", "MAP_LAYERS", "MAP_LUT"]


def _axes(ax: Any) -> Any:
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6, 6))
    return ax


#: Colours of the map layers, shared by every map figure and the animations.
MAP_COLOURS = {
    "unexplored": (0.78, 0.78, 0.80),
    "unexplored obstacle": (0.55, 0.55, 0.58),
    "explored free": (1.0, 1.0, 1.0),
    "obstacle": (0.05, 0.05, 0.05),
    "frontier": (1.0, 0.55, 0.0),
}


#: The layers of :data:`MAP_COLOURS` in the order of :func:`belief_classes` (later ones matter more).
MAP_LAYERS = ("unexplored", "unexplored obstacle", "explored free", "obstacle", "frontier")

#: The colours of :data:`MAP_LAYERS` as ``uint8`` RGB, indexed by class.
MAP_LUT = np.array([[round(255 * v) for v in MAP_COLOURS[k]] for k in MAP_LAYERS], dtype=np.uint8)

MAP_MAX_PIXELS = 2000  # a map figure's image has at most this many pixels a side (blocks of cells)


def belief_classes(known: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """Per cell, the index in :data:`MAP_LAYERS` of what a map figure shows there (``uint8``).

    >>> belief_classes(np.array([[0, -1, -1, 1]], np.int8), np.array([[False, False, True, True]])).tolist()
    [[4, 0, 1, 3]]
    """
    classes = np.where(known == 0, np.uint8(2), np.uint8(0))
    classes[(known < 0) & occupied] = 1
    classes[known == 1] = 3
    classes[frontier_mask(known)] = 4
    return classes


def block_classes(classes: np.ndarray, factor: int) -> np.ndarray:
    """Shrink a class image by ``factor``; each block shows its most important layer, so that
    frontiers and walls thinner than a pixel stay visible on large maps.

    >>> block_classes(np.array([[0, 0, 2], [4, 0, 2]], np.uint8), 2).tolist()
    [[4, 2]]
    """
    if factor <= 1:
        return classes
    h, w = classes.shape
    padded = np.zeros((-(-h // factor) * factor, -(-w // factor) * factor), dtype=classes.dtype)
    padded[:h, :w] = classes
    return padded.reshape(padded.shape[0] // factor, factor, -1, factor).max(axis=(1, 3))


def map_extent(grid: Any) -> tuple[float, float, float, float]:
    """``imshow`` extent of a grid in world metres: ``(x0, x1, y0, y1)``."""
    x0, y0 = grid.origin
    return (x0, x0 + grid.width_m, y0, y0 + grid.height_m)


def plot_map(result: "Result", ax: Any = None) -> list[Any]:
    """Final belief with trajectories, starts (black), final positions (blue) and leaders (star)."""
    ax = _axes(ax)
    g = result.grid
    factor = -(-max(g.shape) // MAP_MAX_PIXELS)  # blocks of cells, so a large map costs no more memory
    image = MAP_LUT[block_classes(belief_classes(result.belief, g.occupied), factor)]
    x0, _, y0, _ = map_extent(g)
    cell = g.resolution * factor
    artists = [ax.imshow(image, origin="lower", interpolation="nearest",
                         extent=(x0, x0 + image.shape[1] * cell, y0, y0 + image.shape[0] * cell))]
    ax.set_xlim(*map_extent(g)[:2])
    ax.set_ylim(*map_extent(g)[2:])
    traj = result.trajectories
    for i in range(traj.shape[1]):
        artists += ax.plot(traj[:, i, 0], traj[:, i, 1], color="tab:red", lw=1.0, alpha=0.9)
    artists.append(ax.scatter(traj[0, :, 0], traj[0, :, 1], c="black", s=18, zorder=3, label="start"))
    artists.append(ax.scatter(traj[-1, :, 0], traj[-1, :, 1], c="tab:blue", s=24, zorder=3, label="final"))
    leaders = result.roles[-1] == 1
    if leaders.any():
        artists.append(ax.scatter(traj[-1, leaders, 0], traj[-1, leaders, 1], marker="*", s=140,
                                  facecolors="none", edgecolors="tab:blue", zorder=4, label="leader"))
    s = result.summary
    ax.set_title(f"{s['strategy']} on {s['map']}: {s['termination']}, "
                 f"{100 * s['explored_fraction']:.1f} % at t = {s['sim_time']:g} s", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    return artists


def coverage_axes(ax: Any) -> None:
    """Label axes for explored fraction (%) over simulated time (s)."""
    ax.set_xlabel("time (s)")
    ax.set_ylabel("explored (%)")
    ax.set_ylim(0, 101)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)


def plot_coverage(result: "Result", ax: Any = None, label: str | None = None) -> list[Any]:
    """Explored fraction of the reachable free area over simulated time (as the paper's fig. 5)."""
    ax = _axes(ax)
    artists = ax.plot(result.t, 100 * result.explored, lw=1.5, label=label or result.summary["strategy"])
    coverage_axes(ax)
    return artists


def save_figures(result: "Result", out_dir: str | Path) -> list[Path]:
    """Write ``map.png`` and ``coverage.png`` into ``out_dir``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._files import atomic_save_figure

    out = Path(out_dir)
    written = []
    for name, plot, size in (("map.png", plot_map, (6, 6)), ("coverage.png", plot_coverage, (6, 3.5))):
        fig, ax = plt.subplots(figsize=size)
        plot(result, ax=ax)
        fig.tight_layout()
        written.append(atomic_save_figure(fig, out / name, dpi=120))
    return written
