"""What every figure and animation shares: the map layers' colours, one colour per robot, the
legend entries, a figure shape that follows the map's, and PNG output without pyplot.

Nothing here imports matplotlib at module level; the legend helpers import its artists when called.
"""

from __future__ import annotations

import io
import textwrap
from pathlib import Path
from typing import Any, Iterable

import numpy as np

__all__ = ["MAP_COLOURS", "MAP_LAYERS", "MAP_LABELS", "MAP_LUT", "ROBOT_COLOURS", "robot_colours", "layer_handles",
           "marker_handle", "line_handle", "range_text", "sensor_text", "chars_across", "map_layout", "wrap", "new_figure", "save_png"]

#: Colours of the map layers, shared by every map figure and the animations.
MAP_COLOURS = {
    "unexplored": (0.78, 0.78, 0.80),
    "unexplored obstacle": (0.45, 0.45, 0.48),  # (far enough from the unexplored grey to tell apart)
    "explored free": (1.0, 1.0, 1.0),
    "obstacle": (0.05, 0.05, 0.05),
    "frontier": (1.0, 0.55, 0.0),
}

#: The layers of :data:`MAP_COLOURS` in the order of ``belief_classes`` (later ones matter more).
MAP_LAYERS = ("unexplored", "unexplored obstacle", "explored free", "obstacle", "frontier")

#: What a legend calls each layer.
MAP_LABELS = {"unexplored": "unexplored", "unexplored obstacle": "obstacle, not seen",
              "explored free": "explored free", "obstacle": "obstacle, seen", "frontier": "frontier"}

#: The colours of :data:`MAP_LAYERS` as ``uint8`` RGB, indexed by class.
MAP_LUT = np.array([[round(255 * v) for v in MAP_COLOURS[k]] for k in MAP_LAYERS], dtype=np.uint8)

#: Robot colours: matplotlib's tab10 and tab20 without the orange of frontiers and the greys of the map.
ROBOT_COLOURS = ("#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
                 "#393b79", "#637939", "#843c39", "#7b4173", "#3182bd", "#31a354", "#de2d26", "#756bb1")


def robot_colours(n: int) -> list[str]:
    """One colour per robot id (repeating after 16: the id written beside each robot tells them apart).

    >>> robot_colours(3)
    ['#1f77b4', '#2ca02c', '#d62728']
    """
    return [ROBOT_COLOURS[i % len(ROBOT_COLOURS)] for i in range(n)]


def sensor_text(fov: tuple[float, float] | list[float]) -> str:
    """A 3-D sensor (horizontal and vertical field of view, degrees) for a title.

    >>> sensor_text([90, 60]), sensor_text([360, 180])
    ('cone 90 x 60 deg', 'all-round sensor')
    """
    h, v = fov
    return "all-round sensor" if h >= 360 and v >= 180 else f"cone {h:g} x {v:g} deg"


def range_text(summary: dict) -> str:
    """Team size, sensor range and communication range of a run, for a title (those recorded).

    >>> range_text({"robots": 3, "sensor_range": 2.0, "comm_range": None})
    '3 robots, sensor range 2 m, comm. range unlimited'
    >>> range_text({"robots": 2, "sensor_range": 2.0, "sensor": "cone:90", "kinematics": "unicycle"})
    '2 robots, sensor range 2 m (90 degree cone), unicycle'
    >>> range_text({"dimension": 3, "robots": 6, "sensor_range": 10.0, "sensor_fov_deg": [90.0, 60.0]})
    '6 MAVs, sensor range 10 m, cone 90 x 60 deg'
    """
    parts = []
    space = summary.get("dimension") == 3
    if "robots" in summary:
        n = summary["robots"]
        parts.append(f"{n} {'MAV' if space else 'robot'}{'s' if n != 1 else ''}")
    if "sensor_range" in summary:
        if space:
            cone = f", {sensor_text(summary.get('sensor_fov_deg', (360.0, 180.0)))}"
        else:
            sensor = summary.get("sensor", "omni")
            cone = "" if sensor == "omni" else f" ({sensor.replace('cone:', '')} degree cone)"
        parts.append(f"sensor range {summary['sensor_range']:g} m{cone}")
    if summary.get("kinematics", "holonomic") != "holonomic":
        parts.append(summary["kinematics"])
    if "comm_range" in summary:
        comm = summary["comm_range"]
        parts.append(f"comm. range {'unlimited' if comm is None else f'{comm:g} m'}")
    return ", ".join(parts)


def wrap(text: str, width: int = 48) -> str:
    """``text`` broken into lines of at most ``width`` characters (long panel titles).

    >>> wrap("a" * 5 + " " + "b" * 5, 6)
    'aaaaa\\nbbbbb'
    """
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


def chars_across(width_in: float, fontsize: float, share: float = 0.95) -> int:
    """How many characters of a ``fontsize`` (points) text fit on one line across ``share`` of a
    figure ``width_in`` inches wide (an average glyph is about 0.6 em; bold a little wider).

    >>> chars_across(9.0, 11)
    84
    """
    return max(20, int(share * width_in * 72 / (0.6 * fontsize * 1.1)))


def layer_handles(classes: Iterable[int] | None = None) -> list[Any]:
    """Legend patches for the map layers with the given class indices (all by default)."""
    from matplotlib.patches import Patch

    wanted = set(range(len(MAP_LAYERS)) if classes is None else (int(c) for c in classes))
    order = (0, 2, 4, 3, 1)  # unexplored, explored free, frontier, obstacle seen, obstacle not yet seen
    return [Patch(fc=MAP_COLOURS[MAP_LAYERS[k]], ec="0.55", lw=0.6, label=MAP_LABELS[MAP_LAYERS[k]])
            for k in order if k in wanted]


def marker_handle(marker: str, label: str, colour: Any = "0.35", size: float = 7.0, edge: Any = "black") -> Any:
    """A legend entry for a marker drawn without a line."""
    from matplotlib.lines import Line2D

    return Line2D([], [], ls="", marker=marker, mfc=colour, mec=edge, mew=0.7, ms=size, label=label)


def line_handle(label: str, colour: Any = "0.25", **style: Any) -> Any:
    """A legend entry for a line of the given style."""
    from matplotlib.lines import Line2D

    return Line2D([], [], color=colour, label=label, **style)


def map_layout(width_m: float, height_m: float, long_side: float = 6.4, side: float = 2.3, top: float = 0.6,
               min_height: float = 3.4) -> tuple[tuple[float, float], tuple[float, float, float, float]]:
    """Figure size (inches) and map axes rectangle (figure fraction) for a map of ``width_m`` x
    ``height_m``: the axes has the map's aspect, its longer side ``long_side`` inches, with room
    for ``side`` inches of legend on the right and ``top`` inches of title.

    >>> size, rect = map_layout(196, 118)
    >>> round(size[0], 2), round(rect[2] * size[0] / (rect[3] * size[1]), 2)
    (9.5, 1.66)
    """
    aspect = height_m / width_m if width_m > 0 else 1.0
    w, h = (long_side, long_side * aspect) if aspect <= 1 else (long_side / aspect, long_side)
    left, bottom = 0.65, 0.5  # axis labels
    fig_w, fig_h = left + w + side + 0.15, bottom + max(h, min_height) + top
    y0 = bottom + (max(h, min_height) - h) / 2
    return (fig_w, fig_h), (left / fig_w, y0 / fig_h, w / fig_w, h / fig_h)


def new_figure(size: tuple[float, float], **kwargs: Any) -> Any:
    """A matplotlib ``Figure`` on the Agg canvas, with no pyplot (nothing to close, no window)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, **kwargs)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` as a PNG atomically; a figure made by pyplot is closed afterwards."""
    import sys

    from .._files import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None and getattr(fig.canvas, "manager", None) is not None:
        plt.close(fig)  # only pyplot's figures have a manager
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)
