"""Figures of a sweep: ``t_99`` against team size per strategy, and explored fraction over time
per strategy, one panel per map (or base scenario) and team size.

In the ``t_99`` figure the strategies sit side by side at each team size (dodged), so their 95 %
confidence intervals do not hide each other, and each point says over how many of its runs the
mean was taken (the runs that reached 99 %). Figures are plain ``Figure`` objects (no pyplot).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..stats import mean_ci
from .figures import coverage_axes
from .style import new_figure, save_png, wrap

__all__ = ["plot_t99_vs_team", "plot_sweep_coverage", "save_sweep_figures"]

_PANEL_KEYS = ("scenario", "map.source")
_NOT_LINES = {*_PANEL_KEYS, "strategy.name", "team.robots"}


def _label(value: Any) -> str:
    text = str(value)
    return Path(text).stem if text.endswith((".toml", ".yaml", ".yml", ".png", ".pgm")) else text


def _panel(row: dict, keys: Sequence[str]) -> str:
    parts = [_label(row[k]) for k in keys if k in _PANEL_KEYS]
    return ", ".join(parts) if parts else str(row["map"])


def _line(row: dict, keys: Sequence[str]) -> str:
    extra = [f"{k.rsplit('.', 1)[-1]}={row[k]}" for k in keys if k not in _NOT_LINES]
    return " ".join([str(row["strategy"]), *extra])


def _grouped(rows: Sequence[dict], keys: Sequence[str]) -> dict[str, dict[str, list[dict]]]:
    """``panel -> line -> ok rows``, in the sweep's order."""
    out: dict[str, dict[str, list[dict]]] = {}
    for r in rows:
        if r["status"] == "ok":
            out.setdefault(_panel(r, keys), {}).setdefault(_line(r, keys), []).append(r)
    return out


def _colours(groups: dict[str, dict[str, list[dict]]]) -> dict[str, Any]:
    """One colour per line, the same in every panel."""
    import matplotlib

    names = list(dict.fromkeys(line for lines in groups.values() for line in lines))
    cycle = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    return {name: cycle[i % len(cycle)] for i, name in enumerate(names)}


def _subplots(n_rows: int, n_cols: int, size: tuple[float, float]) -> tuple[Any, np.ndarray]:
    fig = new_figure((size[0] * n_cols, size[1] * n_rows + 0.4), layout="constrained")
    return fig, fig.subplots(n_rows, n_cols, squeeze=False)


def _suptitle(fig: Any, text: str) -> None:
    fig.suptitle(wrap(text, max(40, int(15 * fig.get_figwidth()))), fontsize=8.5)


def dodge(n_lines: int, sizes: Sequence[float]) -> np.ndarray:
    """x offsets of ``n_lines`` lines at each team size: centred, together at most 60 % of the
    smallest gap between sizes.

    >>> dodge(3, [2, 4, 8]).tolist()
    [-0.6, 0.0, 0.6]
    """
    gaps = np.diff(np.unique(np.asarray(sizes, dtype=float)))
    width = 0.6 * (gaps.min() if len(gaps) else 1.0)
    step = width / max(n_lines - 1, 1) if n_lines > 1 else 0.0
    return (np.arange(n_lines) - (n_lines - 1) / 2) * step


def plot_t99_vs_team(rows: Sequence[dict], keys: Sequence[str]) -> Any:
    """Mean ``t_99`` over the runs that reached 99 % with its 95 % confidence interval against
    team size, a line per strategy, dodged; beside each point ``reached/runs``. A point is
    missing where no run reached 99 %."""
    from matplotlib.ticker import MaxNLocator

    groups = _grouped(rows, keys)
    colour = _colours(groups)
    n = max(1, len(groups))
    fig, axes = _subplots((n + 3) // 4, min(n, 4), (4.4, 3.4))
    for ax, (panel, lines) in zip(axes.flat, groups.items()):
        all_sizes = sorted({r["robots"] for members in lines.values() for r in members})
        for offset, (line, members) in zip(dodge(len(lines), all_sizes), lines.items()):
            sizes = sorted({r["robots"] for r in members})
            points = []
            for k in sizes:
                values = [r["t_99"] for r in members if r["robots"] == k]
                m, h = mean_ci(values)
                if m is not None:
                    points.append((k + offset, m, h or 0.0, f"{sum(v is not None for v in values)}/{len(values)}"))
            if points:
                x, m, h, counts = zip(*points)
                ax.errorbar(x, m, yerr=h, marker="o", ms=4, capsize=3, lw=1.4, color=colour[line], label=line)
                for xi, mi, text in zip(x, m, counts):
                    ax.annotate(text, (xi, mi), xytext=(4, 2), textcoords="offset points", fontsize=6.5,
                                color=colour[line])
        ax.set_title(wrap(panel, 52), fontsize=9)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(bottom=0)
        ax.set_xlabel("team size (robots)")
        ax.set_ylabel("t_99 (s), mean and 95 % CI")
        ax.grid(alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=7)
    for ax in axes.flat[len(groups):]:
        ax.set_visible(False)
    _suptitle(fig, "Time to 99 % explored: mean over the runs that reached 99 % (bars: 95 % CI); "
                   "beside each point, runs that reached 99 % / runs")
    return fig


def plot_sweep_coverage(rows: Sequence[dict], curves: dict[str, tuple[np.ndarray, np.ndarray]],
                        keys: Sequence[str]) -> Any:
    """Explored fraction over time: mean over seeds and min-max band, a line per strategy; a
    panel per map and team size (a row per map when the team size is varied)."""
    groups = _grouped(rows, keys)
    colour = _colours(groups)
    panels = [(panel, size, lines) for panel, lines in groups.items()
              for size in sorted({r["robots"] for members in lines.values() for r in members})]
    n_cols = len({size for _, size, _ in panels}) if "team.robots" in keys else min(4, len(panels))
    fig, axes = _subplots(max(1, -(-len(panels) // max(1, n_cols))), max(1, n_cols), (3.6, 2.7))
    for ax, (panel, size, lines) in zip(axes.flat, panels):
        for line, members in lines.items():
            chosen = [curves[r["trial_id"]] for r in members if r["robots"] == size and r["trial_id"] in curves]
            if not chosen:
                continue
            grid = np.arange(0.0, max(t[-1] for t, _ in chosen) + 1.0)
            f = 100 * np.array([e[np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)]
                                for t, e in chosen])
            ax.plot(grid, f.mean(axis=0), lw=1.4, color=colour[line], label=f"{line} ({len(chosen)})")
            ax.fill_between(grid, f.min(axis=0), f.max(axis=0), color=colour[line], alpha=0.18)
        ax.set_title(wrap(f"{panel}, {size} robots", 44), fontsize=9)
        coverage_axes(ax)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    _suptitle(fig, "Explored over time: line, mean over the seeds (their number in brackets); "
                   "shaded, min-max range of the seeds")
    return fig


def save_sweep_figures(out: str | Path, rows: Sequence[dict], curves: dict[str, tuple[np.ndarray, np.ndarray]],
                       keys: Sequence[str]) -> list[Path]:
    """Write ``t99_vs_team.png`` and ``coverage.png`` into ``out``."""
    return [save_png(plot(), Path(out) / name, dpi=110) for name, plot in (
        ("t99_vs_team.png", lambda: plot_t99_vs_team(rows, keys)),
        ("coverage.png", lambda: plot_sweep_coverage(rows, curves, keys)))]
