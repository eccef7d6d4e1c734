"""Animations of a run: the team's map growing, robots by role, trajectories, clock and coverage.

Each frame shows what the team knows at that time in the colours of the paper's fig. 1 as
:func:`~troopers.viz.figures.plot_map` draws them (unexplored, explored free, frontier, obstacles),
the trajectories so far (red), the starts (black), the troopers (blue), the leaders (stars; the
permanent leader and local leaders, Renzaglia & Martinelli 2010, section III-C), the lost robots
(grey crosses) with each active robot's sensor disc, a clock in simulated seconds and the explored
fraction, and the explored fraction over time as in the paper's figs. 5 and 7.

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
from .figures import MAP_COLOURS, MAP_LUT, belief_classes, block_classes, coverage_axes, map_extent

if TYPE_CHECKING:
    from ..metrics import Result
    from ..snapshots import Snapshots

__all__ = ["FrameCanvas", "write_animation", "mp4_available", "block_classes", "MapImage"]

TRAJECTORY = "tab:red"
TROOPER = "tab:blue"
LEADER = "#8e24aa"
LOST = "0.45"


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


def _lost_since(result: "Result") -> np.ndarray:
    """Time each robot was lost [s] (inf: never)."""
    since = np.full(result.trajectories.shape[1], np.inf)
    for e in result.events:
        if e.get("kind") == "lost":
            since[e["robot"]] = min(since[e["robot"]], e["t"])
    return since


class FrameCanvas:
    """One figure, redrawn for every frame (matplotlib's Agg canvas, no window).

    Parameters
    ----------
    result
        The run (trajectories, roles, coverage, events, ground truth).
    size
        Frame size in pixels ``(width, height)``; multiples of 16 suit video codecs.
    dpi
        Resolution of the text and lines.
    """

    def __init__(self, result: "Result", size: tuple[int, int] = (864, 576), dpi: int = 96) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, Patch

        self.result = result
        self.size = size
        self._lost = _lost_since(result)
        s, g = result.summary, result.grid
        traj = result.trajectories
        n = traj.shape[1]
        fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(fig)
        fig.suptitle(f"{s['strategy']} on {s['map']}: {n} robots, sensor range {s['sensor_range']:g} m",
                     x=0.02, ha="left", fontsize=11, fontweight="bold")

        ax = fig.add_axes((0.07, 0.09, 0.60, 0.83))
        # about one block of cells per pixel of the map's box (the box is 0.60 x 0.83 of the figure)
        self._factor = max(1, int(min(g.shape[1] / (0.60 * size[0]), g.shape[0] / (0.83 * size[1]))))
        self._map = MapImage(g.occupied, self._factor)
        first = self._map.blocks
        x0, _, y0, _ = map_extent(g)
        cell = g.resolution * self._factor
        self._image = ax.imshow(MAP_LUT[first], origin="lower", interpolation="nearest",
                                extent=(x0, x0 + first.shape[1] * cell, y0, y0 + first.shape[0] * cell))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        self._paths = [ax.plot([], [], color=TRAJECTORY, lw=1.1, alpha=0.85, zorder=2)[0] for _ in range(n)]
        self._discs = [ax.add_patch(Circle((0, 0), s["sensor_range"], fill=False, lw=0.8, ec=TROOPER,
                                           alpha=0.35, zorder=2)) for _ in range(n)]
        starts = ax.scatter(traj[0, :, 0], traj[0, :, 1], c="black", s=14, zorder=3)
        self._troopers = ax.scatter([], [], c=TROOPER, s=42, edgecolors="white", linewidths=0.8, zorder=4)
        self._leaders = ax.scatter([], [], marker="*", c=LEADER, s=190, edgecolors="white", linewidths=0.8, zorder=5)
        self._lost_marks = ax.scatter([], [], marker="X", c=LOST, s=60, edgecolors="white", linewidths=0.6, zorder=4)
        x0, x1, y0, y1 = map_extent(g)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)

        self._clock = fig.text(0.71, 0.86, "", fontsize=15, fontweight="bold", family="monospace")
        self._explored = fig.text(0.71, 0.81, "", fontsize=11, family="monospace")
        c = MAP_COLOURS
        handles = [Patch(fc=c["unexplored"], ec="0.6", label="unexplored"),
                   Patch(fc=c["explored free"], ec="0.6", label="explored free"),
                   Patch(fc=c["frontier"], ec="0.6", label="frontier"),
                   Patch(fc=c["obstacle"], ec="0.6", label="obstacle, seen"),
                   Patch(fc=c["unexplored obstacle"], ec="0.6", label="obstacle, not yet seen"),
                   Line2D([], [], color=TRAJECTORY, lw=1.2, label="trajectory"),
                   Line2D([], [], ls="", marker="o", mfc="black", mec="black", ms=4, label="start"),
                   Line2D([], [], ls="", marker="*", mfc=LEADER, mec="white", ms=13, label="leader"),
                   Line2D([], [], ls="", marker="o", mfc=TROOPER, mec="white", ms=7, label="trooper"),
                   Line2D([], [], ls="", marker="X", mfc=LOST, mec="white", ms=8, label="lost")]
        fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.70, 0.78), fontsize=8.5,
                   frameon=False, handlelength=1.6)

        cov = fig.add_axes((0.75, 0.10, 0.22, 0.22))
        t_end = max(float(result.t[-1]), 1e-9)
        cov.plot(result.t, 100 * result.explored, color="0.85", lw=1.0)
        self._curve = cov.plot([], [], color=TRAJECTORY, lw=1.5, label="explored")[0]
        self._now = cov.plot([], [], "o", color=TRAJECTORY, ms=4)[0]
        coverage_axes(cov)
        cov.get_legend().remove()
        cov.set_xlim(0, t_end)
        cov.tick_params(labelsize=7)
        cov.xaxis.label.set_fontsize(8)
        cov.yaxis.label.set_fontsize(8)

        # blitting: draw the static parts once, then only what changes from frame to frame
        self._dynamic = [self._image, *ax.spines.values(), starts, *self._paths, *self._discs, self._lost_marks,
                         self._troopers, self._leaders, self._clock, self._explored, self._curve, self._now]
        for a in self._dynamic:
            a.set_animated(True)
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(fig.bbox)
        self._fig = fig

    def draw(self, step: int, known: np.ndarray) -> np.ndarray:
        """The frame at ``step`` with the team's map ``known`` as an ``(h, w, 3)`` ``uint8`` array."""
        r = self.result
        step = min(step, len(r.t) - 1)
        t = float(r.t[step])
        xy = r.trajectories[step]
        lost = self._lost <= t + 1e-9
        leader = (r.roles[step] == 1) & ~lost
        self._image.set_data(MAP_LUT[self._map.update(known)])
        for i, (line, disc) in enumerate(zip(self._paths, self._discs)):
            line.set_data(r.trajectories[: step + 1, i, 0], r.trajectories[: step + 1, i, 1])
            disc.center = (xy[i, 0], xy[i, 1])
            disc.set_visible(not lost[i])
        self._troopers.set_offsets(xy[~leader & ~lost].reshape(-1, 2))
        self._leaders.set_offsets(xy[leader].reshape(-1, 2))
        self._lost_marks.set_offsets(xy[lost].reshape(-1, 2))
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
    sample = np.concatenate([canvas.draw(snapshots.steps[-1], final), canvas.draw(snapshots.steps[0], first)])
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
        for k, (step, known) in enumerate(zip(snapshots.steps, snapshots.beliefs())):
            rgb = canvas.draw(step, known)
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
