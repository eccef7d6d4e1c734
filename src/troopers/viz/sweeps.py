"""Figures of a sweep: ``t_99`` against team size per strategy, and explored fraction over time
per strategy, one panel per map (or base scenario) and team size.

In the ``t_99`` figure the strategies sit side by side at each team size (dodged), so their
bars do not hide each other; each point is the median of all runs, those that never reached 99 %
counting as later than ``t_max`` (:func:`censored_quartiles`), so a strategy that fails often
cannot look fast, and nothing is drawn outside ``[0, t_max]``. Figures are plain ``Figure``
objects (no pyplot).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .figures import coverage_axes
from .style import new_figure, save_png, wrap

__all__ = ["plot_t99_vs_team", "plot_sweep_coverage", "save_sweep_figures", "censored_quartiles"]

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


def censored_quartiles(values: Sequence[float | None]) -> tuple[float, float, float]:
    """Lower quartile, median and upper quartile of times to reach a level, where None (the run
    never reached it) counts as later than any time (``inf``): each is a time some run took, or
    ``inf``. A mean over the runs that reached the level would favour a strategy that often fails.

    >>> censored_quartiles([10.0, 20.0, None, 30.0])
    (10.0, 20.0, 30.0)
    >>> censored_quartiles([10.0, None, None])
    (10.0, inf, inf)
    """
    v = np.array([np.inf if x is None else x for x in values], dtype=float)
    q = np.percentile(v, [25, 50, 75], method="inverted_cdf")
    return float(q[0]), float(q[1]), float(q[2])


def plot_t99_vs_team(rows: Sequence[dict], keys: Sequence[str]) -> Any:
    """Median ``t_99`` and its interquartile range against team size, a line per strategy,
    dodged. A run that never reached 99 % counts as later than ``t_max`` (the median is then at
    most what half the runs did; bars and points never leave ``[0, t_max]``): a median beyond
    ``t_max`` is drawn as an open triangle on the ``t_max`` line, an upper quartile beyond it as
    a bar up to that line. Beside each point where some run did not reach 99 %, ``reached/runs``."""
    from matplotlib.ticker import MaxNLocator

    groups = _grouped(rows, keys)
    colour = _colours(groups)
    n = max(1, len(groups))
    fig, axes = _subplots((n + 3) // 4, min(n, 4), (4.4, 3.4))
    for ax, (panel, lines) in zip(axes.flat, groups.items()):
        all_sizes = sorted({r["robots"] for members in lines.values() for r in members})
        everyone = [r for members in lines.values() for r in members]
        limit = max((r.get("t_max") or 0.0 for r in everyone), default=0.0) or \
            max((r["t_99"] for r in everyone if r["t_99"] is not None), default=1.0)  # t_max unknown: the latest
        for offset, (line, members) in zip(dodge(len(lines), all_sizes), lines.items()):
            x, mid, low, high, beyond, notes = [], [], [], [], [], []
            for k in sorted({r["robots"] for r in members}):
                values = [r["t_99"] for r in members if r["robots"] == k]
                q1, q2, q3 = (min(q, limit) for q in censored_quartiles(values))
                x.append(k + offset)
                mid.append(q2)
                low.append(q2 - q1)
                high.append(q3 - q2)
                beyond.append(q2 >= limit and None in values)
                reached = sum(v is not None for v in values)
                notes.append(f"{reached}/{len(values)}" if reached < len(values) else "")
            x, mid = np.array(x), np.array(mid)
            beyond = np.array(beyond, dtype=bool)
            bars = ax.errorbar(x, mid, yerr=[low, high], fmt="none", capsize=3, lw=1.2, color=colour[line])
            ax.plot(x, mid, lw=1.4, color=colour[line], label=line)
            ax.plot(x[~beyond], mid[~beyond], "o", ms=4, color=colour[line])
            ax.plot(x[beyond], mid[beyond], "^", ms=6, mfc="white", color=colour[line])
            bars.set_label(None)
            for xi, mi, text in zip(x, mid, notes):
                if text:
                    ax.annotate(text, (xi, mi), xytext=(4, -9), textcoords="offset points", fontsize=6.5,
                                color=colour[line])
        if limit > 0:
            ax.axhline(limit, color="0.4", lw=0.8, ls="--")
            ax.annotate(f"t_max {limit:g} s", (0.0, limit), xycoords=("axes fraction", "data"), xytext=(3, 2),
                        textcoords="offset points", ha="left", fontsize=6.5, color="0.3")
            ax.set_ylim(0, 1.1 * limit)
        ax.margins(x=0.15)  # room for the counts beside the outer points
        ax.set_title(wrap(panel, 52), fontsize=9)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("team size (robots)")
        ax.set_ylabel("t_99 (s): median, quartiles")
        ax.grid(alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=7)
    for ax in axes.flat[len(groups):]:
        ax.set_visible(False)
    _suptitle(fig, "Time to 99 % explored: median and quartiles of all runs, a run that never reached 99 % "
                   "counting as later than t_max (open triangle: the median is); beside a point, "
                   "runs that reached 99 % / runs where some did not")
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
