"""The paper's figures for one run: the final map (Renzaglia & Martinelli 2010, fig. 1: explored,
unexplored, frontier; the starts as black dots, the trajectories) and the explored fraction over
time (figs. 5 and 7); and the ground-truth preview of ``troopers maps show``.

The map figure draws each robot in its own colour with its id; a robot's segments driven as a
leader (section III-A and the local leaders of III-C) are thick and solid, those driven as a
trooper (III-B) thin and dashed; a lost robot is a cross where it was lost. Functions take
``ax=None`` and return their artists; the ``save_*`` functions draw on a plain ``Figure`` (Agg
canvas), so writing figures never imports ``matplotlib.pyplot``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..belief import frontier_mask
from .style import MAP_COLOURS, MAP_LAYERS, MAP_LUT, layer_handles, line_handle, map_layout, marker_handle, new_figure, range_text, robot_colours, save_png, wrap

if TYPE_CHECKING:
    from ..compare import Comparison
    from ..grid import Grid
    from ..metrics import Result

__all__ = ["PlannedPaths", "plot_trajectories", "plot_map", "plot_coverage", "coverage_axes", "save_figures", "save_map_preview",
           "save_comparison_figure", "map_handles", "map_title", "lost_steps", "belief_classes",
           "block_classes", "map_extent", "MAP_COLOURS", "MAP_LAYERS", "MAP_LUT"]

MAP_MAX_PIXELS = 2000  # a map figure's image has at most this many pixels a side (blocks of cells)
ROBOT_ENTRIES = 10  # a legend names each robot's colour up to this many robots
LEADER_STYLE = {"lw": 2.0, "ls": "-", "solid_capstyle": "round"}
TROOPER_STYLE = {"lw": 0.9, "ls": (0, (3.0, 1.6))}
PLAIN_STYLE = {"lw": 1.0, "ls": "-"}  # a strategy without roles
FILLED = "0.55"  # the fill of a legend's marker that the map fills with each robot's colour
ID_OFFSET = (7, 6)  # points from a robot's final marker to its id: clear of a leader's star


def _axes(ax: Any, size: tuple[float, float] = (6, 6)) -> Any:
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=size)
    return ax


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


def _show_classes(ax: Any, grid: Any, classes: np.ndarray) -> tuple[Any, np.ndarray]:
    """Draw a class image of ``grid`` in metres, in blocks of cells on large maps; returns the
    image and the classes it shows."""
    factor = -(-max(grid.shape) // MAP_MAX_PIXELS)  # a large map costs no more memory than a small one
    blocks = block_classes(classes, factor)
    x0, x1, y0, y1 = map_extent(grid)
    cell = grid.resolution * factor
    image = ax.imshow(MAP_LUT[blocks], origin="lower", interpolation="nearest",
                      extent=(x0, x0 + blocks.shape[1] * cell, y0, y0 + blocks.shape[0] * cell))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return image, blocks


class PlannedPaths:
    """The planned paths left of the robots that follow one, dotted in each robot's colour from
    the robot to its target, and the target as a diamond: the artists an animation redraws
    every frame (:meth:`troopers.loop.TeamLoop.planned_paths` gives what they show)."""

    def __init__(self, ax: Any, colours: Sequence[Any]) -> None:
        from matplotlib.collections import LineCollection

        self.colours = colours
        self.lines = ax.add_collection(LineCollection([], linewidths=1.4, linestyles=(0, (1.0, 1.5)), zorder=3))
        self.targets = ax.scatter([], [], marker="D", s=46, facecolors="none", linewidths=1.6, zorder=4)

    def show(self, xy: np.ndarray, paths: dict[int, np.ndarray] | None, lost: np.ndarray) -> None:
        """Draw ``paths`` (robot -> way points left, metres; only x and y are drawn) from the
        robots at ``xy``; a lost robot's is not drawn."""
        plans = {i: np.asarray(p)[:, :2] for i, p in (paths or {}).items() if not lost[i] and len(p)}
        self.lines.set_segments([np.vstack([xy[i, :2], p]) for i, p in plans.items()])
        self.lines.set_colors([self.colours[i] for i in plans])
        self.targets.set_offsets(np.array([p[-1] for p in plans.values()]).reshape(-1, 2))
        self.targets.set_edgecolors([self.colours[i] for i in plans])


def lost_steps(result: "Result") -> np.ndarray:
    """Per robot, the first step at which it was lost (``teams == -1``), or -1 if never.

    >>> r = type("R", (), {"teams": np.array([[0, 0], [0, -1], [0, -1]])})()
    >>> lost_steps(r).tolist()
    [-1, 1]
    """
    teams = getattr(result, "teams", None)
    if teams is None:  # a result without sub-teams: from the events
        since = np.full(result.trajectories.shape[1], -1)
        for e in getattr(result, "events", []):
            if e.get("kind") == "lost" and since[e["robot"]] < 0:
                since[e["robot"]] = int(np.searchsorted(result.t, e["t"] - 1e-9))
        return since
    gone = np.asarray(teams) < 0
    return np.where(gone.any(axis=0), gone.argmax(axis=0), -1)


def _runs(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """The points (any dimension) of the runs of selected segments (``segments[k]``: from point k
    to k+1), with a NaN row between runs, so that one line draws them all.

    >>> _runs(np.arange(8.0).reshape(4, 2), np.array([True, False, True])).tolist()[:2]
    [[0.0, 1.0], [2.0, 3.0]]
    """
    edges = np.diff(np.concatenate([[0], segments.astype(np.int8), [0]]))
    pieces = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        pieces += [points[a : b + 1], np.full((1, points.shape[1]), np.nan)]
    return np.concatenate(pieces) if pieces else np.empty((0, points.shape[1]))


def map_title(summary: dict, state: str | None = None, width: int = 200) -> str:
    """Strategy, map, team size, sensor and communication range; then how the run ended
    (``state`` replaces the termination reason) and the explored fraction at its end. Lines
    longer than ``width`` characters are broken.

    >>> print(map_title({"strategy": "leader", "map": "office", "robots": 3, "sensor_range": 2.0,
    ...                  "comm_range": 8.0, "termination": "complete", "explored_fraction": 1.0,
    ...                  "sim_time": 37.5}, width=60))
    leader on office:
    3 robots, sensor range 2 m, comm. range 8 m
    complete, 100.0 % explored at t = 37.5 s
    """
    s = summary
    head = f"{s['strategy']} on {s['map']}:"
    first = f"{head} {range_text(s)}" if len(head) + len(range_text(s)) < width else f"{head}\n{range_text(s)}"
    end = f"{state or s['termination']}, {100 * s['explored_fraction']:.1f} % explored at t = {s['sim_time']:g} s"
    return wrap(f"{first}\n{end}", width)


def map_handles(result: "Result", classes: Sequence[int] | None = None) -> list[Any]:
    """Legend entries for what :func:`plot_map` draws for ``result`` (the layers in ``classes``)."""
    n = result.trajectories.shape[1]
    roles = np.asarray(result.roles)[1:]
    handles = layer_handles(classes)
    if (roles == 1).any():
        handles.append(line_handle("driven as leader", **LEADER_STYLE))
        if (roles != 1).any():
            handles.append(line_handle("driven as trooper", **TROOPER_STYLE))
    else:
        handles.append(line_handle("trajectory (no leader roles)", **PLAIN_STYLE))
    handles.append(marker_handle("o", "start", "black", 4.5))
    handles.append(marker_handle("o", "final position", FILLED, 6.5))  # (filled with the robot's colour)
    if (np.asarray(result.roles)[-1] == 1).any():
        handles.append(marker_handle("*", "leader at the end", FILLED, 11))
    if (lost_steps(result) >= 0).any():
        handles.append(marker_handle("X", "lost here", FILLED, 8))
    if n <= ROBOT_ENTRIES:
        handles += [line_handle(f"robot {i}", c, lw=3) for i, c in enumerate(robot_colours(n))]
    return handles


def _legend(ax: Any, handles: list[Any], n_robots: int, where: str) -> Any:
    title = None if n_robots <= ROBOT_ENTRIES else "a colour per robot, id beside it"
    if where == "outside":
        return ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.03, 1.0), fontsize=7,
                         title=title, title_fontsize=7, frameon=False, borderaxespad=0.0)
    return ax.legend(handles=handles, loc="upper right", fontsize=6.5, title=title, title_fontsize=6.5,
                     framealpha=0.85)


def plot_trajectories(result: "Result", ax: Any = None) -> list[Any]:
    """Each robot's trajectory in the x-y plane (a 3-D run's seen from above), leader and trooper
    segments told apart, its start, final position (a star for a leader, a cross where a robot was
    lost) and id, one colour per robot; artists with a ``gid`` as :func:`plot_map` lists."""
    ax = _axes(ax)
    artists: list[Any] = []
    traj = result.trajectories
    n = traj.shape[1]
    colours = robot_colours(n)
    roles = np.asarray(result.roles)
    led = roles[1:] == 1  # a step's role is the one it was driven with
    lost = lost_steps(result)
    for i, colour in enumerate(colours):
        end = lost[i] if lost[i] >= 0 else len(traj) - 1
        points, seg = traj[: end + 1, i, :2], led[:end, i]
        if led.any():
            artists += ax.plot(*_runs(points, ~seg).T, color=colour, alpha=0.9, zorder=2, gid=f"trooper {i}",
                               **TROOPER_STYLE)
            artists += ax.plot(*_runs(points, seg).T, color=colour, alpha=0.9, zorder=2, gid=f"leader {i}",
                               **LEADER_STYLE)
        else:
            artists += ax.plot(points[:, 0], points[:, 1], color=colour, alpha=0.9, zorder=2, gid=f"robot {i}",
                               **PLAIN_STYLE)
    final = traj[np.where(lost >= 0, lost, len(traj) - 1), np.arange(n)]
    gone, leads = lost >= 0, (roles[-1] == 1) & (lost < 0)
    artists.append(ax.scatter(traj[0, :, 0], traj[0, :, 1], c="black", s=10, zorder=3, gid="start"))
    for mask, marker, size, gid in ((~gone & ~leads, "o", 30, "final"), (leads, "*", 150, "leader"),
                                    (gone, "X", 60, "lost")):
        if mask.any():
            artists.append(ax.scatter(final[mask, 0], final[mask, 1], marker=marker, s=size, zorder=4, gid=gid,
                                      c=[colours[i] for i in np.flatnonzero(mask)], edgecolors="black",
                                      linewidths=0.7))
    for i in range(n):
        artists.append(ax.annotate(str(i), final[i, :2], xytext=ID_OFFSET, textcoords="offset points", fontsize=7,
                                   fontweight="bold", color=colours[i], zorder=5, gid=f"id {i}",
                                   bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.7}))
    return artists


def plot_map(result: "Result", ax: Any = None, legend: str | None = "inside", state: str | None = None) -> list[Any]:
    """Final belief with each robot's trajectory, start, final position and id (one colour per
    robot), leader and trooper segments told apart, lost robots where they were lost.

    ``legend`` is ``"inside"`` (upper right), ``"outside"`` (right of the axes) or None (the
    caller draws one from :func:`map_handles`); ``state`` replaces the termination in the title.
    Artists carry a ``gid``: ``"leader i"`` / ``"trooper i"`` (or ``"robot i"``) lines, ``"start"``,
    ``"final"``, ``"leader"`` and ``"lost"`` markers, ``"id i"`` labels.
    """
    ax = _axes(ax)
    g = result.grid
    image, blocks = _show_classes(ax, g, belief_classes(result.belief, g.occupied))
    artists: list[Any] = [image]
    artists += plot_trajectories(result, ax)
    n = result.trajectories.shape[1]
    width_in = ax.get_position().width * ax.figure.get_figwidth()
    ax.set_title(map_title(result.summary, state, max(30, int(width_in * 14))), fontsize=8.5)
    if legend is not None:
        artists.append(_legend(ax, map_handles(result, np.unique(blocks)), n, legend))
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
    ax = _axes(ax, (6, 3.5))
    artists = ax.plot(result.t, 100 * result.explored, lw=1.5, label=label or result.summary["strategy"])
    coverage_axes(ax)
    ax.set_title(f"{result.summary['strategy']} on {result.summary['map']}: {range_text(result.summary)}",
                 fontsize=8.5)
    return artists


def _map_figure(width_m: float, height_m: float, entries: int) -> tuple[Any, Any]:
    """A figure and axes shaped like the map, with room for a legend of ``entries`` on the right."""
    size, rect = map_layout(width_m, height_m, min_height=0.45 + 0.19 * entries)
    fig = new_figure(size)
    return fig, fig.add_axes(rect)


def save_figures(result: "Result", out_dir: str | Path) -> list[Path]:
    """Write ``map.png`` (shaped like the map) and ``coverage.png`` into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    g = result.grid
    fig, ax = _map_figure(g.width_m, g.height_m, len(map_handles(result)))
    plot_map(result, ax=ax, legend="outside")
    written = [save_png(fig, out / "map.png", dpi=120)]
    fig = new_figure((6, 3.5))
    plot_coverage(result, ax=fig.add_axes((0.11, 0.14, 0.86, 0.77)))  # fixed margins: no layout pass
    written.append(save_png(fig, out / "coverage.png", dpi=120))
    return written


def save_map_preview(grid: "Grid", start_xy: tuple[float, float] | None, path: str | Path, dpi: int = 110) -> Path:
    """Write the ground truth of ``grid`` (free, obstacle) in metres to ``path`` with a legend,
    marking ``start_xy`` (the default start, :func:`troopers.scenario.auto_start`) when given."""
    from matplotlib.patches import Patch

    fig, ax = _map_figure(grid.width_m, grid.height_m, 3)
    _show_classes(ax, grid, np.where(grid.occupied, np.uint8(3), np.uint8(2)))
    handles = [Patch(fc=MAP_COLOURS["explored free"], ec="0.55", lw=0.6, label="free"),
               Patch(fc=MAP_COLOURS["obstacle"], ec="0.55", lw=0.6, label="obstacle")]
    if start_xy is not None:
        ax.plot(*start_xy, ls="", marker="P", ms=11, mfc=robot_colours(3)[2], mec="white", mew=1.0, zorder=3)
        handles.append(marker_handle("P", f"default start ({start_xy[0]:.1f}, {start_xy[1]:.1f})",
                                     robot_colours(3)[2], 10, "white"))
    ax.set_title(f"{grid.name}: {grid.width_m:g} m x {grid.height_m:g} m, {grid.resolution:g} m/cell", fontsize=9)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.03, 1.0), fontsize=7.5, frameon=False,
              borderaxespad=0.0)
    return save_png(fig, path, dpi=dpi)


def plot_result(result: "Result", axes: Any = None) -> list[Any]:
    """The final map and the explored fraction over time side by side (``axes``: two axes, or
    None for a new figure); returns the artists.

    >>> import troopers
    >>> from troopers.viz import plot_result
    >>> len(plot_result(troopers.run(map="open", robots=2, t_max=5.0))) >= 4
    True
    """
    if axes is None:
        fig = new_figure((11, 5))
        axes = fig.subplots(1, 2)
    return plot_map(result, ax=axes[0]) + plot_coverage(result, ax=axes[1])


def save_comparison_figure(result: "Comparison", path: str | Path, title: str, dpi: int = 120) -> Path:
    """Write :meth:`~troopers.compare.Comparison.plot` (mean and min-max band per strategy) to ``path``."""
    fig = new_figure((7, 4))
    ax = fig.add_subplot()
    result.plot(ax=ax)
    ax.set_title(wrap(title, 80), fontsize=9)
    fig.tight_layout()
    return save_png(fig, path, dpi=dpi)
