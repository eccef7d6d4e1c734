"""Animations of a run: the team's map growing, every robot by role with its id, trajectories,
the leaders' planned paths, radio links, a clock and the coverage.

Each frame shows what the team knows at that time in the colours of the paper's fig. 1 as
:func:`~troopers.viz.figures.plot_map` draws them (unexplored, explored free, frontier,
obstacles); each robot in its own colour with its id, its trajectory so far and its sensor disc;
the leaders (stars; the permanent leader and local leaders, Renzaglia & Martinelli 2010, section
III-C) and every other robot that follows a planned path, with the path left and its target
(section III-A); the troopers (dots) and the lost robots (crosses). When the communication range is
limited, the radio links inside each sub-team are drawn and the sub-teams listed. Beside the map: a
clock in simulated seconds, the explored fraction, and the explored fraction over time as in the
paper's figs. 5 and 7.

A GIF is written with Pillow; an MP4 too when ``imageio-ffmpeg`` is installed (the ``video``
extra). Frames come from :class:`~troopers.snapshots.Snapshots`, so their number is capped.
"""

from __future__ import annotations

import io
import os
import tempfile
from importlib.util import find_spec
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from .._files import atomic_write_bytes, usual_mode
from ..team import radio_links
from .figures import FILLED, LEADER_STYLE, PLAIN_STYLE, TROOPER_STYLE, PlannedPaths, _runs, belief_classes, block_classes, coverage_axes, lost_steps
from .style import MAP_LUT, chars_across, layer_handles, line_handle, marker_handle, range_text, robot_colours, wrap

if TYPE_CHECKING:
    from ..metrics import Result
    from ..snapshots import Snapshots

__all__ = ["FrameCanvas", "write_animation", "mp4_available", "block_classes", "MapImage", "view_window"]

LINK = "0.2"  # radio links
SUBTEAMS_SHOWN = 12  # robots listed by sub-team at most; beyond, only the count of sub-teams


def mp4_available() -> bool:
    """True when ``imageio`` and ``imageio-ffmpeg`` can be imported (``pip install 'troopers[video]'``)."""
    return find_spec("imageio") is not None and find_spec("imageio_ffmpeg") is not None


class MapImage:
    """The block-class image of a belief, updated only where the belief changed.

    A cell's class depends on the cell and its 8 neighbours, so after a change only the box
    around the changed cells (grown by one cell, aligned to blocks) is recomputed.

    Examples
    --------
    >>> occupied = np.zeros((4, 6), bool)
    >>> image = MapImage(occupied, factor=2)
    >>> known = np.full((4, 6), -1, np.int8)
    >>> known[:2, :2] = 0
    >>> (image.update(known) == block_classes(belief_classes(known, occupied), 2)).all()
    np.True_
    """

    def __init__(self, occupied: np.ndarray, factor: int) -> None:
        self.occupied = occupied
        self.factor = factor
        self.known = np.full(occupied.shape, -1, dtype=np.int8)
        self.classes = belief_classes(self.known, occupied)
        self.blocks = block_classes(self.classes, factor)

    def update(self, known: np.ndarray) -> np.ndarray:
        """The block classes of ``known`` (``uint8``, rows from the bottom)."""
        changed = known != self.known
        rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
        if len(rows) == 0:
            return self.blocks
        f, (h, w) = self.factor, known.shape
        r0, r1 = max(rows[0] - 1, 0) // f * f, min(-(-(rows[-1] + 2) // f) * f, h)
        c0, c1 = max(cols[0] - 1, 0) // f * f, min(-(-(cols[-1] + 2) // f) * f, w)
        m0, n0 = max(r0 - 1, 0), max(c0 - 1, 0)  # one more cell around, for the frontier test
        window = belief_classes(known[m0 : r1 + 1, n0 : c1 + 1], self.occupied[m0 : r1 + 1, n0 : c1 + 1])
        self.classes[r0:r1, c0:c1] = window[r0 - m0 : r0 - m0 + r1 - r0, c0 - n0 : c0 - n0 + c1 - c0]
        self.blocks[r0 // f : -(-r1 // f), c0 // f : -(-c1 // f)] = block_classes(self.classes[r0:r1, c0:c1], f)
        self.known[:] = known
        return self.blocks


def _subteam_text(teams: np.ndarray) -> str:
    """The sub-teams of a step by member ids, e.g. ``"2 sub-teams: {0 1 2} {3}"``."""
    groups = [np.flatnonzero(teams == k) for k in np.unique(teams[teams >= 0])]
    head = f"{len(groups)} sub-team{'s' if len(groups) != 1 else ''}"
    if len(teams) > SUBTEAMS_SHOWN or not groups:
        return head
    return head + ":\n" + " ".join("{" + " ".join(map(str, g)) + "}" for g in groups)


def view_window(result: "Result") -> tuple[int, int, int, int]:
    """Rows and columns ``(r0, r1, c0, c1)`` of the map an animation shows: what the team knew at
    the end and where it drove, grown by the sensor range and a metre (so that the window's edge
    is never a frontier), within the map; the whole map once most of it is in view.

    >>> from troopers.grid import Grid
    >>> g = Grid(np.zeros((400, 600), bool), 0.05)
    >>> known = np.full((400, 600), -1, np.int8); known[100:120, 100:140] = 0
    >>> r = type("R", (), {"grid": g, "belief": known, "trajectories": np.array([[[5.5, 5.5]]]),
    ...                    "summary": {"sensor_range": 1.0}})()
    >>> view_window(r)
    (60, 160, 60, 180)
    """
    g = result.grid
    h, w = g.shape
    if result.belief is None:
        return 0, h, 0, w
    known = np.asarray(result.belief) >= 0
    rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
    cxy = g.to_cell_coords(result.trajectories.reshape(-1, 2))
    margin = int(np.ceil((result.summary["sensor_range"] + 1.0) / g.resolution))
    r0 = int(min(rows.min(initial=h), np.floor(cxy[:, 1].min()))) - margin
    r1 = int(max(rows.max(initial=0) + 1, np.ceil(cxy[:, 1].max()))) + margin
    c0 = int(min(cols.min(initial=w), np.floor(cxy[:, 0].min()))) - margin
    c1 = int(max(cols.max(initial=0) + 1, np.ceil(cxy[:, 0].max()))) + margin
    r0, r1, c0, c1 = max(r0, 0), min(r1, h), max(c0, 0), min(c1, w)
    if (r1 - r0) * (c1 - c0) > 0.6 * h * w:
        return 0, h, 0, w
    return r0, r1, c0, c1


class FrameCanvas:
    """One figure, redrawn for every frame (matplotlib's Agg canvas, no window).

    Parameters
    ----------
    result
        The run (trajectories, roles, sub-teams, coverage, ground truth).
    size
        Frame size in pixels ``(width, height)``; multiples of 16 suit video codecs.
    dpi
        Resolution of the text and lines.
    """

    def __init__(self, result: "Result", size: tuple[int, int] = (864, 576), dpi: int = 96) -> None:
        from matplotlib.collections import LineCollection
        from matplotlib.patches import Circle

        from .style import new_figure

        self.result = result
        self.size = size
        self._lost = lost_steps(result)
        s, g = result.summary, result.grid
        traj = result.trajectories
        n = traj.shape[1]
        self._colours = colours = robot_colours(n)
        self._comm = s.get("comm_range")
        fig = new_figure((size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.canvas = fig.canvas
        title = f"{s['strategy']} on {s['map']}: {range_text(s)}"
        fig.suptitle(wrap(title, chars_across(fig.get_figwidth(), 11)), x=0.02, ha="left", fontsize=11,
                     fontweight="bold")

        ax = fig.add_axes((0.07, 0.09, 0.60, 0.83))
        self._window = (r0, r1, c0, c1) = view_window(result)
        # about one block of cells per pixel of the map's box (the box is 0.60 x 0.83 of the figure)
        self._factor = max(1, int(min((c1 - c0) / (0.60 * size[0]), (r1 - r0) / (0.83 * size[1]))))
        self._map = MapImage(g.occupied[r0:r1, c0:c1], self._factor)
        first = self._map.blocks
        x0, y0 = g.origin[0] + c0 * g.resolution, g.origin[1] + r0 * g.resolution
        x1, y1 = g.origin[0] + c1 * g.resolution, g.origin[1] + r1 * g.resolution
        cell = g.resolution * self._factor
        self._image = ax.imshow(MAP_LUT[first], origin="lower", interpolation="nearest",
                                extent=(x0, x0 + first.shape[1] * cell, y0, y0 + first.shape[0] * cell))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        # a robot's segments driven as a leader and as a trooper, styled as in map.png
        self._led = np.asarray(result.roles)[1:] == 1  # a step's role is the one it was driven with
        styles = (LEADER_STYLE, TROOPER_STYLE) if self._led.any() else (PLAIN_STYLE,)
        self._paths = [[ax.plot([], [], color=c, alpha=0.85, zorder=2, **style)[0] for style in styles]
                       for c in colours]
        # a disc is clipped to the map's axes, so a robot near the edge draws nothing past them
        self._discs = [ax.add_patch(Circle((0, 0), s["sensor_range"], fill=False, lw=0.8, ec=c, alpha=0.45,
                                           zorder=2, clip_on=True)) for c in colours]
        self._links = ax.add_collection(LineCollection([], colors=LINK, linewidths=0.9, alpha=0.8, zorder=3))
        self._plans = PlannedPaths(ax, colours)
        starts = ax.scatter(traj[0, :, 0], traj[0, :, 1], c="black", s=12, zorder=3)
        self._troopers = ax.scatter([], [], s=42, edgecolors="black", linewidths=0.7, zorder=5)
        self._leaders = ax.scatter([], [], marker="*", s=200, edgecolors="black", linewidths=0.7, zorder=6)
        self._lost_marks = ax.scatter([], [], marker="X", s=64, edgecolors="black", linewidths=0.7, zorder=5)
        self._ids = [ax.text(0, 0, str(i), color=c, fontsize=8, fontweight="bold", zorder=7, clip_on=True,
                             bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.7})
                     for i, c in enumerate(colours)]
        self._id_offset = 0.012 * max(x1 - x0, y1 - y0)
        for a in (*self._discs, self._links, self._plans.lines, self._plans.targets, *self._ids):
            a.set_clip_path(ax.patch)

        self._clock = fig.text(0.71, 0.87, "", fontsize=15, fontweight="bold", family="monospace")
        self._explored = fig.text(0.71, 0.83, "", fontsize=11, family="monospace")
        self._teams = fig.text(0.71, 0.815, "", fontsize=8.5, va="top", family="monospace")
        handles = [*layer_handles(),
                   *([line_handle("driven as leader", **LEADER_STYLE), line_handle("driven as trooper", **TROOPER_STYLE)]
                     if self._led.any() else [line_handle("trajectory (robot's colour)", **PLAIN_STYLE)]),
                   marker_handle("o", "start", "black", 4),
                   marker_handle("o", "trooper (id beside it)", FILLED, 7),
                   marker_handle("*", "leader", FILLED, 13),
                   marker_handle("X", "lost", FILLED, 8),
                   line_handle("planned path", lw=1.4, ls=(0, (1.0, 1.5))),
                   marker_handle("D", "target of the path", "none", 6, "0.25"),
                   marker_handle("o", f"sensor range ({s['sensor_range']:g} m)", "none", 11, "0.4")]
        if self._comm is not None:
            handles.append(line_handle(f"radio link (<= {self._comm:g} m)", LINK, lw=0.9))
        fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.70, 0.735 if self._comm is not None else 0.79),
                   fontsize=7.5, frameon=False, handlelength=1.6, labelspacing=0.35)

        cov = fig.add_axes((0.76, 0.08, 0.21, 0.17))
        t_end = max(float(result.t[-1]), 1e-9)
        cov.plot(result.t, 100 * result.explored, color="0.8", lw=1.0, label="whole run")
        self._curve = cov.plot([], [], color="black", lw=1.5, label="so far")[0]
        self._now = cov.plot([], [], "o", color="black", ms=3.5, clip_on=False)[0]  # (whole at the run's end)
        coverage_axes(cov)
        cov.legend(loc="lower right", fontsize=6.5, frameon=False, handlelength=1.2)
        cov.set_xlim(0, t_end)
        cov.tick_params(labelsize=7)
        cov.xaxis.label.set_fontsize(8)
        cov.yaxis.label.set_fontsize(8)

        # blitting: draw the static parts once, then only what changes from frame to frame
        self._dynamic = [self._image, *ax.spines.values(), starts, *(ln for lines in self._paths for ln in lines),
                         *self._discs, self._links,
                         self._plans.lines, self._plans.targets, self._lost_marks, self._troopers, self._leaders, *self._ids,
                         self._clock, self._explored, self._teams, self._curve, self._now]
        for a in self._dynamic:
            a.set_animated(True)
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(fig.bbox)
        self._fig = fig

    def _markers(self, artist, xy: np.ndarray, mask: np.ndarray) -> None:
        artist.set_offsets(xy[mask].reshape(-1, 2))
        artist.set_facecolors([self._colours[i] for i in np.flatnonzero(mask)])

    def draw(self, step: int, known: np.ndarray, paths: dict[int, np.ndarray] | None = None,
             links: np.ndarray | None = None) -> np.ndarray:
        """The frame at ``step`` with the team's map ``known``, the planned ``paths`` (robot ->
        way points left, world metres) and the radio ``links`` the run recorded at that step
        (``(k, 2)`` pairs; None: those of one sub-team within range) as an ``(h, w, 3)`` ``uint8`` array."""
        r = self.result
        step = min(step, len(r.t) - 1)
        t = float(r.t[step])
        xy = r.trajectories[step]
        lost = (self._lost >= 0) & (self._lost <= step)
        leader = (r.roles[step] == 1) & ~lost
        teams = np.where(lost, -1, r.teams[step]) if getattr(r, "teams", None) is not None else np.where(lost, -1, 0)
        r0, r1, c0, c1 = self._window
        self._image.set_data(MAP_LUT[self._map.update(known[r0:r1, c0:c1])])
        for i, (lines, disc, label) in enumerate(zip(self._paths, self._discs, self._ids)):
            end = self._lost[i] if lost[i] else step
            points = r.trajectories[: end + 1, i, :2]
            if len(lines) == 1:
                lines[0].set_data(points[:, 0], points[:, 1])
            else:
                for line, driven in zip(lines, (self._led[:end, i], ~self._led[:end, i])):
                    line.set_data(*_runs(points, driven).T)
            disc.center = (xy[i, 0], xy[i, 1])
            disc.set_visible(not lost[i])
            label.set_position((xy[i, 0] + self._id_offset, xy[i, 1] + self._id_offset))
        self._markers(self._troopers, xy, ~leader & ~lost)
        self._markers(self._leaders, xy, leader)
        self._markers(self._lost_marks, xy, lost)
        self._plans.show(xy, paths, lost)
        if self._comm is not None:
            pairs = radio_links(xy, teams, self._comm) if links is None else links
            self._links.set_segments([xy[[i, j]] for i, j in pairs])
            self._teams.set_text(_subteam_text(teams))
        self._clock.set_text(f"t = {t:6.1f} s")
        self._explored.set_text(f"{100 * r.explored[step]:5.1f} % explored")
        self._curve.set_data(r.t[: step + 1], 100 * r.explored[: step + 1])
        self._now.set_data([t], [100 * r.explored[step]])
        self.canvas.restore_region(self._background)
        for a in self._dynamic:
            self._fig.draw_artist(a)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def write_animation(result: "Result", snapshots: "Snapshots", gif: Path | None, mp4: Path | None = None,
                    fps: float = 15.0, on_frame: Callable[[int, int], None] | None = None) -> list[Path]:
    """Render every snapshot and write ``gif`` (Pillow) and/or ``mp4`` (imageio-ffmpeg), atomically.

    The last frame is held for two seconds in the GIF. Returns the paths written.
    """
    from PIL import Image

    canvas = FrameCanvas(result)
    final = np.full(snapshots.shape, -1, dtype=np.int8)
    for cells, values in zip(snapshots.cells, snapshots.values):
        final.flat[cells] = values
    # one palette for every frame, from the last frame (every colour in use) and the first
    first = next(snapshots.beliefs()).copy()
    paths = snapshots.paths or [{}] * len(snapshots)
    links = snapshots.links or [None] * len(snapshots)
    sample = np.concatenate([canvas.draw(snapshots.steps[-1], final, paths[-1], links[-1]),
                             canvas.draw(snapshots.steps[0], first, paths[0], links[0])])
    palette = Image.fromarray(sample).quantize(colors=255, dither=Image.Dither.NONE)

    writer, mp4_tmp = None, None
    if mp4 is not None:
        import imageio.v2 as imageio

        fd, mp4_tmp = tempfile.mkstemp(prefix=f".{mp4.name}.", suffix=".mp4", dir=mp4.parent)
        os.close(fd)
        writer = imageio.get_writer(mp4_tmp, fps=fps, codec="libx264", pixelformat="yuv420p",
                                    quality=7, macro_block_size=16, ffmpeg_log_level="error")
    frames = []
    try:
        for k, (step, known, planned, linked) in enumerate(zip(snapshots.steps, snapshots.beliefs(), paths, links)):
            rgb = canvas.draw(step, known, planned, linked)
            if gif is not None:
                frames.append(Image.fromarray(rgb).quantize(palette=palette, dither=Image.Dither.NONE))
            if writer is not None:
                writer.append_data(rgb)
            if on_frame is not None:
                on_frame(k + 1, len(snapshots))
        if writer is not None:
            writer.close()
            writer = None
        written = []
        if gif is not None:
            buf = io.BytesIO()
            ms = round(1000 / fps)
            frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], loop=0,
                           duration=[ms] * (len(frames) - 1) + [max(ms, 2000)])
            atomic_write_bytes(gif, buf.getvalue())
            written.append(gif)
        if mp4 is not None:
            usual_mode(mp4_tmp)
            os.replace(mp4_tmp, mp4)
            mp4_tmp = None
            written.append(mp4)
        return written
    finally:
        if writer is not None:
            writer.close()
        if mp4_tmp is not None:
            Path(mp4_tmp).unlink(missing_ok=True)
