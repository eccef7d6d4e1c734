"""Figures and animations of a 3-D run (:mod:`troopers.space`): a MAV swarm over a voxel city.

The top view (:func:`plot_city_top`) shows the scene as a map of building heights in metres
(grey levels, white streets), lays a sand-coloured haze over what the team has not yet seen and
draws each MAV's trajectory in x-y as the planar
map figure does (:func:`~troopers.viz.figures.plot_map`): one colour per MAV, segments flown as a
leader thick and solid, as a trooper thin and dashed; starts as black dots, final positions as
dots or stars. A column counts as seen in the share of its flyable voxels (those in the flight
band, not inside a building) that the team knows: a column all of whose flyable voxels are
known is drawn in its plain height colour, one the team knows nothing of under an opaque haze.
:func:`plot_trajectories_3d` draws the trajectories in 3-D over the buildings (a light stepped
surface over blocks of columns, at most :data:`BARS_PER_SIDE` a side, so that a large city draws
quickly).

An animation is recorded as the planar one is (:mod:`troopers.snapshots`): a
:class:`SpaceRecorder` is an ``on_step`` callback of
:meth:`~troopers.space.sim.SpaceSimulation.run` that keeps, every few steps, the known share of
each column (a 2-D ``uint8`` image, never the 3-D belief) with the poses, roles and sub-teams;
:func:`animate_space` writes a GIF of its frames: the known columns filling in, each MAV with the
horizontal wedge of its cone sensor about its yaw, and a small 3-D view of the trajectories.

Nothing here is imported by the simulator; matplotlib is imported when a function is called.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010: fig. 1 (the map figure) and section V (a MAV swarm with cone
sensors over an urban-like environment).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .figures import LEADER_STYLE, PLAIN_STYLE, ROBOT_ENTRIES, TROOPER_STYLE, PlannedPaths, lost_steps, map_title, plot_trajectories
from .style import chars_across, line_handle, map_layout, marker_handle, new_figure, range_text, robot_colours, save_png, sensor_text, wrap

if TYPE_CHECKING:
    from ..metrics import Result
    from ..space.sim import SpaceSimulation
    from ..space.world import VoxelWorld

__all__ = ["replay_space_run", "plot_city_top", "plot_trajectories_3d", "save_space_figures", "column_known_fraction",
           "SpaceRecorder", "SpaceFrames", "animate_space", "sensor_text", "height_cmap", "step_surface",
           "HEIGHT_CMAP", "UNSEEN_COLOUR", "BARS_PER_SIDE", "TOP_MAX_PIXELS"]

#: The colour map of building heights: white streets to dark grey towers (grey levels, so that
#: no height is mistaken for a MAV's colour).
HEIGHT_CMAP = "troopers_heights"
#: The colour of the haze over what the team has not yet seen (a pale sand, unlike any grey).
UNSEEN_COLOUR = (0.93, 0.78, 0.50)
#: The 3-D view draws at most this many blocks of columns along each side.
BARS_PER_SIDE = 48
#: A top view's image has at most this many pixels a side (blocks of columns, each the highest).
TOP_MAX_PIXELS = 1000
#: A frame of an animation keeps at most this many columns a side (blocks averaged).
FRAME_MAX_COLUMNS = 240
UNSEEN_ALPHA = 0.75  # opacity of the haze over a column the team knows nothing of
SPACE_FRAMES = 120  # frames an animation keeps by default


# ------------------------------------------------------------------------------------- helpers
def _world_of(result_or_world: Any) -> tuple["VoxelWorld", Any]:
    """The scene and the result (None for a bare scene)."""
    from ..space.world import VoxelWorld

    if isinstance(result_or_world, VoxelWorld):
        return result_or_world, None
    grid = getattr(result_or_world, "grid", None)
    if not isinstance(grid, VoxelWorld):
        raise TypeError(f"expected a VoxelWorld or a 3-D result, got {type(result_or_world).__name__}")
    return grid, result_or_world


def _block_reduce(a: np.ndarray, factor: int, how: str) -> np.ndarray:
    """``a`` ``[y, x]`` shrunk by ``factor`` along both axes: the block's ``"max"`` or ``"mean"``
    (edge blocks over the columns they hold).

    >>> _block_reduce(np.arange(6.0).reshape(2, 3), 2, "max").tolist()
    [[4.0, 5.0]]
    >>> _block_reduce(np.arange(6.0).reshape(2, 3), 2, "mean").tolist()
    [[2.0, 3.5]]
    """
    if factor <= 1:
        return a
    h, w = a.shape
    hh, ww = -(-h // factor) * factor, -(-w // factor) * factor
    if how == "max":
        padded = np.full((hh, ww), -np.inf)
        padded[:h, :w] = a
        return padded.reshape(hh // factor, factor, ww // factor, factor).max(axis=(1, 3))
    padded = np.zeros((hh, ww))
    weight = np.zeros((hh, ww))
    padded[:h, :w] = a
    weight[:h, :w] = 1.0
    s = padded.reshape(hh // factor, factor, ww // factor, factor).sum(axis=(1, 3))
    n = weight.reshape(hh // factor, factor, ww // factor, factor).sum(axis=(1, 3))
    return s / n


def column_known_fraction(world: "VoxelWorld", known: np.ndarray | list[np.ndarray]) -> np.ndarray:
    """Per column ``[y, x]``, the share of its flyable voxels that is known (``known >= 0``);
    ``nan`` for a column with no flyable voxel (a building through the band's ceiling).

    ``known`` is an ``int8 [z, y, x]`` belief (-1 unknown) or a list of them (the sub-teams'
    beliefs; a voxel any of them knows counts).

    Examples
    --------
    >>> from troopers.space import VoxelWorld
    >>> occ = np.zeros((4, 2, 3), bool); occ[0] = True; occ[:, :, 2] = True
    >>> w = VoxelWorld(occ, 1.0, floor=1.0)              # layers 1-3 flyable, but for column x = 2
    >>> known = np.full((4, 2, 3), -1, np.int8); known[1:3, :, 0] = 0; known[1, :, 1] = 0
    >>> column_known_fraction(w, known).round(3).tolist()
    [[0.667, 0.333, nan], [0.667, 0.333, nan]]
    """
    k_lo, k_hi = world.band
    beliefs = known if isinstance(known, (list, tuple)) else [known]
    seen = np.asarray(beliefs[0])[k_lo: k_hi + 1] >= 0
    for b in beliefs[1:]:
        seen |= np.asarray(b)[k_lo: k_hi + 1] >= 0
    fly = world.flyable[k_lo: k_hi + 1]
    seen &= fly
    count = np.uint16 if k_hi - k_lo < 65535 else np.int64  # summing bytes: a third of the time of bools
    total = fly.view(np.uint8).sum(axis=0, dtype=count)
    got = seen.view(np.uint8).sum(axis=0, dtype=count)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, got / np.maximum(total, 1), np.nan)


def _unseen_rgba(fraction: np.ndarray) -> np.ndarray:
    """An RGBA overlay: the haze of :data:`UNSEEN_COLOUR`, as opaque as the column is unknown."""
    rgba = np.empty((*fraction.shape, 4))
    rgba[..., :3] = UNSEEN_COLOUR
    rgba[..., 3] = UNSEEN_ALPHA * np.nan_to_num(1.0 - fraction, nan=0.0)
    return rgba


def _title(result: "Result", width: int) -> str:
    return wrap(map_title(result.summary, width=10_000), width)


def height_cmap() -> Any:
    """The colour map :data:`HEIGHT_CMAP`: matplotlib's ``Greys`` from 0.03 to 0.8 (the tallest
    building a dark grey, not black)."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    return ListedColormap(colormaps["Greys"](np.linspace(0.03, 0.8, 256)), name=HEIGHT_CMAP)


def _inches(fig: Any, dx: float) -> Any:
    """A shift of ``dx`` inches to the right (added to an axes transform)."""
    from matplotlib.transforms import ScaledTranslation

    return ScaledTranslation(dx, 0.0, fig.dpi_scale_trans)


def _axes2d(ax: Any, size: tuple[float, float]) -> Any:
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=size)
    return ax


# ------------------------------------------------------------------------------------ top view
def plot_city_top(result_or_world: "Result | VoxelWorld", ax: Any = None, legend: str | None = "outside",
                  colorbar: bool = True) -> list[Any]:
    """Top view of a 3-D scene or run: building heights, what is unexplored, the trajectories.

    Parameters
    ----------
    result_or_world
        A 3-D :class:`~troopers.metrics.Result` (its scene, final belief and trajectories),
        or a bare :class:`~troopers.space.world.VoxelWorld` (the heights only).
    ax
        The axes to draw on (None: a new pyplot figure).
    legend
        ``"outside"`` (right of the axes), ``"inside"`` (upper right) or None.
    colorbar
        Draw a colour bar of the heights (in metres) beside the axes.

    Returns
    -------
    list
        The artists; they carry a ``gid``: ``"heights"`` (the height image), ``"unseen"`` (the
        haze over the unexplored part), ``"leader i"`` / ``"trooper i"`` (or ``"robot i"``)
        lines, ``"start"``, ``"final"``, ``"leader"`` and ``"lost"`` markers, ``"id i"`` labels,
        ``"colorbar"`` and ``"legend"``.

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> from troopers.space import city
    >>> from troopers.viz.style import new_figure
    >>> ax = new_figure((5, 4)).add_subplot()
    >>> artists = plot_city_top(city(0, nx=80, ny=60, nz=20), ax=ax)
    >>> [a.get_gid() for a in artists]
    ['heights', 'colorbar']
    """
    from matplotlib.patches import Patch

    world, result = _world_of(result_or_world)
    ax = _axes2d(ax, (7, 6))
    sx, sy, _ = world.size_m
    heights = world.heights()
    factor = -(-max(heights.shape) // TOP_MAX_PIXELS)
    shown = _block_reduce(heights, factor, "max")
    ext = (0.0, shown.shape[1] * factor * world.resolution, 0.0, shown.shape[0] * factor * world.resolution)
    image = ax.imshow(shown, origin="lower", interpolation="nearest", cmap=height_cmap(), extent=ext,
                      vmin=0.0, vmax=max(world.top, 1e-9), gid="heights")
    artists: list[Any] = [image]
    ax.set_xlim(0, sx)
    ax.set_ylim(0, sy)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    handles: list[Any] = []
    if result is not None and result.belief is not None:
        frac = _block_reduce(column_known_fraction(world, result.belief), factor, "mean")
        artists.append(ax.imshow(_unseen_rgba(frac), origin="lower", interpolation="nearest", extent=ext,
                                 zorder=1, gid="unseen"))
        handles.append(Patch(fc=UNSEEN_COLOUR, ec="0.55", lw=0.6, alpha=UNSEEN_ALPHA,
                             label="not yet seen (as opaque as the\nshare of a column unknown)"))
    if result is not None:
        artists += plot_trajectories(result, ax)
        handles += _trajectory_handles(result)
        width_in = ax.get_position().width * ax.figure.get_figwidth()
        ax.set_title(_title(result, max(30, int(width_in * 14))), fontsize=8.5)
    else:
        ax.set_title(f"{world.name}: {sx:g} m x {sy:g} m x {world.top:g} m, {world.resolution:g} m voxels, "
                     f"band {world.floor:g}-{world.ceiling if world.ceiling is not None else world.top:g} m",
                     fontsize=8.5)
    fig = ax.figure
    if colorbar:  # in its own axes just right of the map's, so the map keeps its shape
        cax = ax.inset_axes((1.0, 0.0, 0.035, 1.0), transform=ax.transAxes + _inches(fig, 0.12))
        bar = fig.colorbar(image, cax=cax)
        bar.set_label("height of the top (m)", fontsize=8)
        bar.ax.tick_params(labelsize=7)
        bar.ax.set_gid("colorbar")
        artists.append(bar.ax)
    if legend is not None and handles:
        n = result.trajectories.shape[1]
        title = None if n <= ROBOT_ENTRIES else "a colour per MAV, id beside it"
        if legend == "outside":
            lg = ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0),
                           bbox_transform=ax.transAxes + _inches(fig, 1.0 if colorbar else 0.15), fontsize=7,
                           title=title, title_fontsize=7, frameon=False, borderaxespad=0.0)
        else:
            lg = ax.legend(handles=handles, loc="upper right", fontsize=6.5, title=title, title_fontsize=6.5,
                           framealpha=0.85)
        lg.set_gid("legend")
        artists.append(lg)
    return artists


def _trajectory_handles(result: "Result") -> list[Any]:
    n = result.trajectories.shape[1]
    roles = np.asarray(result.roles)
    handles = []
    if (roles[1:] == 1).any():
        handles.append(line_handle("flown as leader", **LEADER_STYLE))
        if (roles[1:] != 1).any():
            handles.append(line_handle("flown as trooper", **TROOPER_STYLE))
    else:
        handles.append(line_handle("trajectory (no leader roles)", **PLAIN_STYLE))
    handles.append(marker_handle("o", "start", "black", 4.5))
    handles.append(marker_handle("o", "final position", "white", 6.5))
    if (roles[-1] == 1).any():
        handles.append(marker_handle("*", "leader at the end", "white", 11))
    if (lost_steps(result) >= 0).any():
        handles.append(marker_handle("X", "lost here", "white", 8))
    if n <= ROBOT_ENTRIES:
        handles += [line_handle(f"MAV {i}", c, lw=3) for i, c in enumerate(robot_colours(n))]
    return handles


# ------------------------------------------------------------------------------------- 3-D view
def _z_stretch(world: "VoxelWorld", least: float = 0.3) -> float:
    """How much the 3-D view stretches heights so that its box is at least ``least`` times as
    high as its longer side (1 when the scene is tall enough)."""
    sx, sy, sz = world.size_m
    return max(1.0, least * max(sx, sy) / sz)


def step_surface(world: "VoxelWorld", per_side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scene's heights as a stepped surface ``(X, Y, Z)`` for ``plot_surface``: blocks of
    columns (the block's highest top), at most ``per_side`` a side, each a flat top at its
    height joined to its neighbours by vertical walls (every inner edge is there twice).

    >>> from troopers.space import VoxelWorld
    >>> occ = np.zeros((4, 2, 2), bool); occ[:3, :, 1] = True
    >>> X, Y, Z = step_surface(VoxelWorld(occ, 1.0), 8)
    >>> X[0].tolist(), Z[0].tolist()
    ([0.0, 1.0, 1.0, 2.0], [0.0, 0.0, 3.0, 3.0])
    """
    heights = world.heights()
    factor = max(1, -(-max(heights.shape) // per_side))
    tops = _block_reduce(heights, factor, "max")
    sx, sy, _ = world.size_m
    edge = factor * world.resolution
    xe = np.minimum(np.arange(tops.shape[1] + 1) * edge, sx)
    ye = np.minimum(np.arange(tops.shape[0] + 1) * edge, sy)
    X, Y = np.meshgrid(np.repeat(xe, 2)[1:-1], np.repeat(ye, 2)[1:-1])
    return X, Y, tops.repeat(2, axis=0).repeat(2, axis=1)


def _draw_buildings(ax: Any, world: "VoxelWorld", per_side: int, alpha: float = 0.45) -> Any:
    """The buildings as a light stepped surface (:func:`step_surface`); antialiased, since without
    it the translucent quads leave seams along their edges."""
    X, Y, Z = step_surface(world, per_side)
    return ax.plot_surface(X, Y, Z, rstride=1, cstride=1, color="0.78", alpha=alpha, linewidth=0,
                           edgecolor="none", antialiased=True, shade=True)


def plot_trajectories_3d(result: "Result", ax: Any = None, buildings: bool = True,
                         per_side: int = BARS_PER_SIDE) -> list[Any]:
    """The MAVs' trajectories in 3-D over the buildings.

    The buildings are a light stepped surface over blocks of columns (each as high as the
    block's highest top, :func:`step_surface`), at most ``per_side`` blocks a side, so a large
    city draws in about the time a small one does.
    The axes keep the scene's proportions in x and y; heights are stretched when the scene is
    flat (the z label says by how much), so that the box is at least 0.3 times as high as wide.

    Parameters
    ----------
    result
        A 3-D :class:`~troopers.metrics.Result`.
    ax
        A 3-D axes (``projection="3d"``), or None: a new pyplot figure.
    buildings
        Draw the buildings.
    per_side
        The most blocks of columns drawn along each side.

    Returns
    -------
    list
        The artists, with a ``gid``: ``"buildings"``, ``"robot i"`` lines, ``"start"``,
        ``"final"`` markers, ``"id i"`` labels.
    """
    world, result = _world_of(result)
    if result is None:
        raise TypeError("plot_trajectories_3d needs a 3-D result, not a bare scene")
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.figure(figsize=(7, 6)).add_subplot(projection="3d")
    sx, sy, sz = world.size_m
    stretch = _z_stretch(world)
    artists: list[Any] = []
    if buildings:
        surface = _draw_buildings(ax, world, per_side)
        surface.set_gid("buildings")
        artists.append(surface)
    traj = result.trajectories
    n = traj.shape[1]
    colours = robot_colours(n)
    lost = lost_steps(result)
    for i, colour in enumerate(colours):
        end = lost[i] if lost[i] >= 0 else len(traj) - 1
        p = traj[: end + 1, i]
        artists += ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colour, lw=1.1, alpha=0.95, gid=f"robot {i}")
    final = traj[np.where(lost >= 0, lost, len(traj) - 1), np.arange(n)]
    artists.append(ax.scatter(*traj[0].T, c="black", s=10, depthshade=False, gid="start"))
    artists.append(ax.scatter(*final.T, c=colours, s=28, edgecolors="black", linewidths=0.6, depthshade=False,
                              gid="final"))
    lift = 0.03 * sz  # an id just above its MAV's final position
    for i, colour in enumerate(colours):
        artists.append(ax.text(final[i, 0], final[i, 1], final[i, 2] + lift, str(i), color=colour, fontsize=7,
                               fontweight="bold", gid=f"id {i}"))
    ax.set_xlim(0, sx)
    ax.set_ylim(0, sy)
    ax.set_zlim(0, sz)
    ax.set_box_aspect((sx, sy, sz * stretch))
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.set_zlabel("z (m)" + (f", drawn x{stretch:.1f}" if stretch > 1.0 + 1e-9 else ""), fontsize=8)
    ax.tick_params(labelsize=7)
    ax.view_init(elev=32, azim=-60)
    ax.set_title(_title(result, 70), fontsize=8.5)
    return artists


# ----------------------------------------------------------------------------------- the files
def save_space_figures(result: "Result", out_dir: str | Path) -> list[Path]:
    """Write ``map.png`` (the top view, shaped like the scene), ``map3d.png`` (the 3-D view) and
    ``coverage.png`` (the explored fraction over time) into ``out_dir``; returns their paths.

    The names are those of a planar run's figures (:func:`~troopers.viz.figures.save_figures`)
    where they mean the same; ``map3d.png`` is new.
    """
    from .figures import plot_coverage

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    world, _ = _world_of(result)
    sx, sy, _ = world.size_m
    entries = len(_trajectory_handles(result)) + 1
    size, rect = map_layout(sx, sy, side=3.1, min_height=0.6 + 0.21 * entries)
    fig = new_figure(size)
    plot_city_top(result, ax=fig.add_axes(rect), legend="outside")
    written = [save_png(fig, out / "map.png", dpi=120)]
    fig = new_figure((7.5, 6.5))
    ax3 = fig.add_axes((0.0, 0.02, 0.95, 0.9), projection="3d")
    plot_trajectories_3d(result, ax=ax3)
    n = result.trajectories.shape[1]
    handles = [marker_handle("o", "start", "black", 4), marker_handle("o", "final position (id beside it)", "0.55", 6)]
    if n <= 10:
        handles += [line_handle(f"MAV {i}", c, lw=2) for i, c in enumerate(robot_colours(n))]
    ax3.legend(handles=handles, loc="upper left", fontsize=6.5, frameon=False)
    written.append(save_png(fig, out / "map3d.png", dpi=120))
    fig = new_figure((6, 3.5))
    plot_coverage(result, ax=fig.add_axes((0.11, 0.14, 0.86, 0.77)))
    written.append(save_png(fig, out / "coverage.png", dpi=120))
    return written


# ---------------------------------------------------------------------------------- animation
@dataclass
class SpaceFrames:
    """Frames of a 3-D run for an animation: per frame the known share of each column (``uint8``,
    0-255, a block of ``factor`` x ``factor`` columns per pixel, 255 also where a block has no
    flyable voxel) and the poses.

    Attributes
    ----------
    world
        The scene.
    factor
        Columns per frame pixel along each side.
    steps, t, explored
        Step, simulated time [s] and explored fraction of each frame.
    known
        ``uint8 [y, x]`` per frame.
    pos, yaw, pitch
        ``(n, 3)`` metres and ``(n,)`` radians per frame.
    roles, teams
        ``(n,)`` per frame (1 for a leader; -1 for a lost MAV).
    summary
        The run's summary keys an animation's title needs (strategy, map, MAVs, sensor).
    tracks
        ``(steps + 1, n, 3)`` metres: every step's positions, set by :meth:`SpaceRecorder.finish`,
        so the trails are the paths flown, not lines between frames (None: between frames).
    links
        ``(k, 2)`` pairs per frame: the radio links the run recorded at the frame's step
        (:meth:`troopers.loop.TeamLoop.links`).
    paths
        Per frame, ``robot -> way points left (k, 3)`` in metres of the MAVs that follow a planned
        path (:meth:`troopers.loop.TeamLoop.planned_paths`), the last way point being the target.
    """

    world: "VoxelWorld"
    factor: int
    steps: list[int] = field(default_factory=list)
    t: list[float] = field(default_factory=list)
    explored: list[float] = field(default_factory=list)
    known: list[np.ndarray] = field(default_factory=list)
    pos: list[np.ndarray] = field(default_factory=list)
    yaw: list[np.ndarray] = field(default_factory=list)
    pitch: list[np.ndarray] = field(default_factory=list)
    roles: list[np.ndarray] = field(default_factory=list)
    teams: list[np.ndarray] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    tracks: np.ndarray | None = None
    links: list[np.ndarray] = field(default_factory=list)
    paths: list[dict[int, np.ndarray]] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.steps)

    def nbytes(self) -> int:
        """Bytes the frames hold (the images and the poses)."""
        return sum(a.nbytes for name in ("known", "pos", "yaw", "pitch", "roles", "teams")
                   for a in getattr(self, name))


_FRAME_LISTS = ("steps", "t", "explored", "known", "pos", "yaw", "pitch", "roles", "teams", "links", "paths")


class SpaceRecorder:
    """``on_step`` callback of :meth:`~troopers.space.sim.SpaceSimulation.run` keeping at most
    ``max_frames`` evenly spaced frames of a 3-D run (:class:`SpaceFrames`).

    A frame holds the known share of each column (an image of at most
    :data:`FRAME_MAX_COLUMNS` pixels a side) and the poses, never a 3-D belief, so the memory
    stays bounded by ``max_frames`` images whatever the scene's height and the mission's length.
    It starts with a frame every ``every`` steps, or every ``max_steps // (4 max_frames)`` steps
    of the simulation it first sees if that is more (so a run to its time limit halves its frames
    at most twice); when more than ``max_frames`` are kept, every second one is dropped and the
    interval doubles. Call :meth:`finish` with the run's result to add the final state.

    Examples
    --------
    >>> from troopers.params import SimConfig
    >>> from troopers.space import VoxelWorld
    >>> from troopers.space.sim import SpaceSimulation
    >>> occ = np.zeros((6, 12, 12), bool); occ[0] = True
    >>> sim = SpaceSimulation(VoxelWorld(occ, 0.5, floor=0.5), 2, "nearest", SimConfig(sensor_range=3.0, t_max=10.0))
    >>> rec = SpaceRecorder(max_frames=8)
    >>> frames = rec.finish(sim.run(seed=1, on_step=rec))
    >>> 4 <= len(frames) <= 9 and frames.steps[-1] == sim.steps
    True
    """

    def __init__(self, max_frames: int = SPACE_FRAMES, every: int = 1, max_columns: int = FRAME_MAX_COLUMNS) -> None:
        if max_frames < 2 or every < 1 or max_columns < 1:
            raise ValueError("max_frames must be >= 2, every >= 1 and max_columns >= 1")
        self.max_frames = max_frames
        self.every = every
        self.max_columns = max_columns
        self._auto = True
        self.frames: SpaceFrames | None = None
        self._sim: Any = None

    def __call__(self, sim: "SpaceSimulation") -> None:
        self._sim = sim  # (its final state gives the last frame's links)
        if self.frames is None and self._auto:
            # a run to its time limit thins at most twice: a frame costs a pass over the belief
            self.every = max(self.every, sim.max_steps // (4 * self.max_frames))
            self._auto = False
        if sim.steps % self.every == 0 and sim.beliefs:
            self._capture(sim.world, sim.steps, sim.t, sim.explored_fraction, [b.known for b in sim.beliefs],
                          sim.pos_m, sim.yaw, sim.pitch, sim.roles, sim.labels, sim.links(), sim.planned_paths())
            if self.frames is not None and not self.frames.summary:
                self.frames.summary = {"strategy": sim.policy.name, "map": sim.world.name,
                                       "robots": sim.n_robots, "sensor_range": sim.config.sensor_range,
                                       "sensor_fov_deg": [sim.h_fov, sim.v_fov]}

    def _capture(self, world: "VoxelWorld", step: int, t: float, explored: float, beliefs: list[np.ndarray],
                 pos: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, roles: np.ndarray, teams: np.ndarray,
                 links: np.ndarray | None, paths: dict[int, np.ndarray] | None, thin: bool = True) -> None:
        if self.frames is None:
            self.frames = SpaceFrames(world, max(1, -(-max(world.shape[1:]) // self.max_columns)))
        f = self.frames
        frac = _block_reduce(np.nan_to_num(column_known_fraction(world, beliefs), nan=1.0), f.factor, "mean")
        for name, value in zip(_FRAME_LISTS, (int(step), float(t), float(explored),
                                              np.round(255 * frac).astype(np.uint8),
                                              np.array(pos, dtype=np.float32), np.array(yaw, dtype=np.float32),
                                              np.array(pitch, dtype=np.float32), np.array(roles, dtype=np.int8),
                                              np.array(teams, dtype=np.int16),
                                              np.zeros((0, 2), np.int64) if links is None
                                              else np.asarray(links, dtype=np.int64).reshape(-1, 2),
                                              {} if paths is None else paths)):
            getattr(f, name).append(value)
        if thin and len(f) > self.max_frames:  # keep the frames on the doubled interval
            keep = [k for k, st in enumerate(f.steps) if st % (2 * self.every) == 0]
            for name in _FRAME_LISTS:
                values = getattr(f, name)
                setattr(f, name, [values[k] for k in keep])
            self.every *= 2

    def finish(self, result: "Result") -> SpaceFrames:
        """The frames, ending with the final state of ``result``."""
        world, _ = _world_of(result)
        k = len(result.t) - 1
        if self.frames is None or self.frames.steps[-1] != result.steps:
            teams = result.teams[k] if result.teams is not None else np.zeros(result.trajectories.shape[1])
            belief = result.belief if result.belief is not None else np.full(world.shape, -1, np.int8)
            sim = self._sim if self._sim is not None and self._sim.steps == result.steps else None
            self._capture(world, result.steps, float(result.t[k]), float(result.explored[k]), [belief],
                          result.trajectories[k], result.yaw[k], result.pitch[k], result.roles[k], teams,
                          None if sim is None else sim.links(), None if sim is None else sim.planned_paths(),
                          thin=False)
        assert self.frames is not None
        if self.frames.steps[0] == 0:  # the frame of t = 0 was taken before the first decision gave the roles
            self.frames.roles[0] = np.array(result.roles[0], dtype=np.int8)
        self.frames.summary = dict(result.summary)
        self.frames.tracks = np.asarray(result.trajectories, dtype=np.float64)
        return self.frames


class _SpaceCanvas:
    """One figure redrawn for every frame: the top view, the MAVs' cones, a 3-D inset, the
    coverage so far and a clock."""

    def __init__(self, frames: SpaceFrames, size: tuple[int, int], dpi: int, inset: bool) -> None:
        from matplotlib.collections import LineCollection, PatchCollection
        from matplotlib.patches import Patch, Wedge

        self.frames = frames
        world = frames.world
        s = frames.summary
        n = len(frames.pos[0])
        self._colours = colours = robot_colours(n)
        sx, sy, sz = world.size_m
        fig = new_figure((size[0] / dpi, size[1] / dpi), dpi=dpi)
        self._fig = fig
        title = f"{s.get('strategy', '?')} on {s.get('map', world.name)}: {range_text({**s, 'dimension': 3, 'robots': n})}"
        fig.suptitle(wrap(title, chars_across(fig.get_figwidth(), 10)), x=0.02, ha="left", fontsize=10, fontweight="bold")
        # the top view: as wide as 0.6 of the figure or as high as 0.84, whichever binds
        fw, fh = size
        w_px, h_px = 0.6 * fw, 0.84 * fh
        scale = min(w_px / sx, h_px / sy)
        aw, ah = sx * scale / fw, sy * scale / fh
        ax = fig.add_axes((0.07, 0.07 + (0.84 - ah) / 2, aw, ah))
        heights = _block_reduce(world.heights(), frames.factor, "max")
        ext = (0.0, heights.shape[1] * frames.factor * world.resolution, 0.0,
               heights.shape[0] * frames.factor * world.resolution)
        ax.imshow(heights, origin="lower", interpolation="nearest", cmap=height_cmap(), extent=ext, vmin=0.0,
                  vmax=world.top)
        self._unseen = ax.imshow(_unseen_rgba(frames.known[0] / 255.0), origin="lower", interpolation="nearest",
                                 extent=ext, zorder=1)
        ax.set_xlim(0, sx)
        ax.set_ylim(0, sy)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        self._ax = ax
        r = float(s.get("sensor_range", 0.1 * max(sx, sy)))
        self._h_half = math.degrees(math.radians(s.get("sensor_fov_deg", [90.0])[0]) / 2.0)
        self._wedges = [Wedge((0, 0), r, 0, 1) for _ in range(n)]
        self._cones = ax.add_collection(PatchCollection(self._wedges, facecolors=colours, edgecolors=colours,
                                                        alpha=0.22, linewidths=0.6, zorder=3))
        self._paths = ax.add_collection(LineCollection([], colors=colours, linewidths=0.9, alpha=0.85, zorder=2))
        self._plans = PlannedPaths(ax, colours)
        self._troopers = ax.scatter([], [], s=30, edgecolors="black", linewidths=0.6, zorder=5)
        self._leaders = ax.scatter([], [], marker="*", s=150, edgecolors="black", linewidths=0.6, zorder=6)
        self._lost = ax.scatter([], [], marker="X", s=50, edgecolors="black", linewidths=0.6, zorder=5)
        self._clock = fig.text(0.70, 0.87, "", fontsize=13, fontweight="bold", family="monospace")
        self._explored = fig.text(0.70, 0.83, "", fontsize=10, family="monospace")
        handles = [Patch(fc=UNSEEN_COLOUR, ec="0.55", lw=0.6, alpha=UNSEEN_ALPHA, label="not yet seen"),
                   Patch(fc="0.6", ec="0.3", alpha=0.5, lw=0.6, label="cone's horizontal field of view"),
                   marker_handle("o", "trooper", "white", 6), marker_handle("*", "leader", "white", 10),
                   line_handle("planned path", lw=1.2, ls=(0, (1.0, 1.5))),
                   marker_handle("D", "target", "none", 5, "0.25")]
        fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.69, 0.81), fontsize=7, frameon=False,
                   ncols=2, handlelength=1.4, columnspacing=1.0, labelspacing=0.3)
        self._inset = None
        if inset:
            from matplotlib.ticker import MaxNLocator

            ins = fig.add_axes((0.67, 0.3, 0.32, 0.4), projection="3d")
            _draw_buildings(ins, world, 16, alpha=0.3)
            ins.set_xlim(0, sx)
            ins.set_ylim(0, sy)
            ins.set_zlim(0, sz)
            ins.set_box_aspect((sx, sy, sz * _z_stretch(world)))
            ins.tick_params(labelsize=5, pad=-2)
            ins.set_zticks([0, round(sz)])  # a flat box has no room for more: they ran into one smudge
            for axis in (ins.xaxis, ins.yaxis):
                axis.set_major_locator(MaxNLocator(3))
            ins.view_init(elev=30, azim=-60)
            self._inset_lines = [ins.plot([], [], [], color=c, lw=0.8)[0] for c in colours]
            self._inset_now = ins.scatter(*frames.pos[0].T, s=12, c=colours, depthshade=False)
            self._inset = ins
        cov = fig.add_axes((0.75, 0.09, 0.22, 0.17))
        t_end = max(frames.t[-1], 1e-9)
        cov.plot(frames.t, 100 * np.asarray(frames.explored), color="0.8", lw=1.0)
        self._curve = cov.plot([], [], color="black", lw=1.4)[0]
        cov.set_xlim(0, t_end)
        cov.set_ylim(0, 101)
        cov.set_xlabel("time (s)", fontsize=7)
        cov.set_ylabel("explored (%)", fontsize=7)
        cov.tick_params(labelsize=6)
        cov.grid(alpha=0.3)
        # the trail of frame k: every step flown up to it where the frames carry them
        self._tracks = np.stack(frames.pos) if frames.tracks is None else frames.tracks
        self._upto = np.arange(len(frames)) if frames.tracks is None else np.asarray(frames.steps)

    def draw(self, k: int) -> np.ndarray:
        """Frame ``k`` as an ``(h, w, 3)`` ``uint8`` array."""
        f = self.frames
        xy = f.pos[k][:, :2]
        lost = f.teams[k] < 0
        leader = (f.roles[k] == 1) & ~lost
        self._unseen.set_data(_unseen_rgba(f.known[k] / 255.0))
        for i, w in enumerate(self._wedges):
            yaw = math.degrees(float(f.yaw[k][i]))
            w.set_center((float(xy[i, 0]), float(xy[i, 1])))
            w.set_theta1(yaw - self._h_half)
            w.set_theta2(yaw + self._h_half)
        self._cones.set_paths(self._wedges)
        self._cones.set_alpha(0.22)
        self._cones.set_facecolors([c if not lost[i] else "none" for i, c in enumerate(self._colours)])
        self._cones.set_edgecolors([c if not lost[i] else "none" for i, c in enumerate(self._colours)])
        track = self._tracks[: self._upto[k] + 1]
        self._paths.set_segments([track[:, i, :2] for i in range(track.shape[1])])
        self._plans.show(xy, f.paths[k] if k < len(f.paths) else None, lost)
        for artist, mask in ((self._troopers, ~leader & ~lost), (self._leaders, leader), (self._lost, lost)):
            artist.set_offsets(xy[mask].reshape(-1, 2))
            artist.set_facecolors([self._colours[i] for i in np.flatnonzero(mask)])
        if self._inset is not None:
            for i, line in enumerate(self._inset_lines):
                line.set_data_3d(track[:, i, 0], track[:, i, 1], track[:, i, 2])
            self._inset_now._offsets3d = tuple(f.pos[k].T.astype(float))
        self._clock.set_text(f"t = {f.t[k]:6.1f} s")
        self._explored.set_text(f"{100 * f.explored[k]:5.1f} % explored")
        self._curve.set_data(f.t[: k + 1], 100 * np.asarray(f.explored[: k + 1]))
        self._fig.canvas.draw()
        return np.asarray(self._fig.canvas.buffer_rgba())[..., :3].copy()


def animate_space(source: "SpaceFrames | SpaceRecorder | SpaceSimulation", path: str | Path, *, seed: int = 0,
                  fps: float = 10.0, size: tuple[int, int] = (864, 576), dpi: int = 96, inset: bool = True,
                  max_frames: int = SPACE_FRAMES) -> Path:
    """Write a GIF of a 3-D run: the top view over time, the known columns filling in, each MAV
    with the horizontal wedge of its cone about its yaw (a star for a leader, a dot for a
    trooper, a cross once lost), its x-y trajectory so far, and beside it a clock, the explored
    fraction, a small 3-D view of the trajectories (``inset``) and the coverage so far.

    Parameters
    ----------
    source
        Recorded frames (:meth:`SpaceRecorder.finish`), a recorder whose run has finished, or a
        :class:`~troopers.space.sim.SpaceSimulation`, which is then run with ``seed`` and a
        recorder of ``max_frames`` frames.
    path
        The GIF to write (atomically).
    fps
        Frames per second; the last frame is held for two seconds.
    size, dpi
        Frame size in pixels ``(width, height)`` and the resolution of text and lines.
    inset
        Draw the 3-D view of the trajectories.

    Returns
    -------
    Path
        ``path``.
    """
    from matplotlib.colors import to_rgb
    from PIL import Image

    from .._files import atomic_write_bytes
    from ..space.sim import SpaceSimulation

    if isinstance(source, SpaceSimulation):
        rec = SpaceRecorder(max_frames=max_frames, every=max(1, source.max_steps // (2 * max_frames)))
        source = rec.finish(source.run(seed=seed, on_step=rec))
    elif isinstance(source, SpaceRecorder):
        if source.frames is None:
            raise ValueError("the recorder holds no frame: pass it as on_step to SpaceSimulation.run first")
        source = source.frames
    if not isinstance(source, SpaceFrames) or len(source) == 0:
        raise ValueError(f"animate_space needs frames, a recorder or a SpaceSimulation, got {type(source).__name__}")
    canvas = _SpaceCanvas(source, size, dpi, inset)
    # one palette for every frame, from the last and the first (every colour in use); each frame
    # is kept as its palette image only (a quarter of its RGB size)
    last, first = canvas.draw(len(source) - 1), canvas.draw(0)
    swatches = [np.broadcast_to(np.array(to_rgb(c)) * 255, (24, last.shape[1], 3)).astype(np.uint8)
                for c in canvas._colours[:16]]  # the MAVs' colours cover few pixels: give them weight
    sample = np.concatenate([last, first, *swatches])
    palette = Image.fromarray(sample).quantize(colors=255, dither=Image.Dither.NONE)
    images = [Image.fromarray(canvas.draw(k)).quantize(palette=palette, dither=Image.Dither.NONE)
              for k in range(len(source))]
    ms = round(1000 / fps)
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=[ms] * (len(images) - 1) + [max(ms, 2000)])
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


def replay_space_run(run_dir: str | Path, max_frames: int = 150,
                     on_step: Callable[[Any], None] | None = None) -> tuple["Result", Any]:
    """:func:`troopers.snapshots.replay_run` of a 3-D run: the result and its
    :class:`SpaceFrames`, for :func:`animate_space`."""
    from ..snapshots import ReplayError, frame_interval, replay_checked, run_folder_summary

    run_dir, recorded = run_folder_summary(run_dir)
    if recorded.get("dimension") != 3:
        raise ReplayError(f"{run_dir}: a planar run; replay it with replay_run")
    recorder = SpaceRecorder(max_frames=max_frames, every=frame_interval(recorded, max_frames))
    result = replay_checked(run_dir, recorder, on_step)
    return result, recorder.finish(result)
