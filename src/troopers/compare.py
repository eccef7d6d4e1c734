"""Compare strategies on one scenario over the same seeds (in parallel processes).

Every strategy runs on the same seeds, hence the same deployments, so that differences come from
the strategies alone. The table gives the completion rate and, over the runs that reached each
level, the mean of ``t_90`` and ``t_99`` with a 95 % Student-t confidence interval, and the mean
path length and overlap rate.
"""

from __future__ import annotations

import csv
import io
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .errors import failed_run_text
from .scenario import Scenario, run_scenario
from .stats import SUMMARY_COLUMNS, markdown_table, mean_ci, summarize_runs
from .warmup import warm_up

__all__ = ["Comparison", "compare", "mean_ci"]

COLUMNS = ["strategy", *SUMMARY_COLUMNS]


def _one(scenario: Scenario) -> tuple[dict, np.ndarray | None, np.ndarray | None]:
    """One run's summary and coverage curve; a run that failed (its strategy raised, say) is a
    summary ``{"strategy", "seed", "status": "error", "error"}`` without a curve, as a sweep records it."""
    warm_up([scenario])  # once per worker process: the workers compile one at a time, not side by side
    try:
        r = run_scenario(scenario)
    except Exception as exc:
        return ({"strategy": scenario.strategy, "seed": scenario.seed, "status": "error", "error": failed_run_text(exc)},
                None, None)
    return {**r.summary, "status": "ok", "error": None}, r.t, r.explored


@dataclass
class Comparison:
    """Per-run summaries and coverage curves of a comparison, and its table."""

    runs: list[dict]
    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]]

    @property
    def failed(self) -> list[dict]:
        """The runs that failed (``status`` ``error``), with their ``error``."""
        return [r for r in self.runs if r["status"] == "error"]

    def table(self) -> list[dict[str, Any]]:
        """One row per strategy with a finished run, summarizing its finished runs."""
        rows = []
        for strategy, curves in self.curves.items():
            if curves:
                done = [r for r in self.runs if r["strategy"] == strategy and r["status"] == "ok"]
                rows.append({"strategy": strategy, **summarize_runs(done)})
        return rows

    def csv(self) -> str:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        for row in self.table():
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
        return buf.getvalue()

    def markdown(self) -> str:
        return markdown_table(self.table(), ["strategy"])

    def plot(self, ax: Any = None) -> list[Any]:
        """Explored fraction over time per strategy: the mean across seeds (a line) and the
        min-max range of the seeds (a shaded band), both named in the legend."""
        from matplotlib.patches import Patch

        from .viz.figures import coverage_axes

        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(7, 4))
        artists: list[Any] = []
        for strategy, curves in self.curves.items():
            if not curves:
                continue
            end = max(t[-1] for t, _ in curves)
            grid = np.linspace(0.0, end, 400)
            f = np.array([np.interp(grid, t, e, right=e[-1]) for t, e in curves]) * 100
            (line,) = ax.plot(grid, f.mean(axis=0), lw=1.6, label=f"{strategy}: mean of {len(curves)} seeds")
            artists += [line, ax.fill_between(grid, f.min(axis=0), f.max(axis=0), color=line.get_color(), alpha=0.2)]
        coverage_axes(ax)
        band = Patch(fc="0.5", alpha=0.3, label="shaded: min-max range of the seeds")
        ax.legend(handles=[*artists[::2], band], loc="lower right", fontsize=8)
        return artists


def compare(scenario: Scenario, strategies: Sequence[str], seeds: Sequence[int],
            executor: Executor | None = None, workers: int | None = None,
            progress: Callable[[int, int], None] | None = None) -> Comparison:
    """Run ``scenario`` with every strategy on every seed; results never depend on the order.

    Strategy parameters of ``scenario`` are kept only for its own strategy. ``progress(done,
    total)`` is called as the runs come back (in job order).
    """
    jobs = [scenario.replace(strategy=s, seed=int(seed), params=scenario.params if s == scenario.strategy else ())
            for s in strategies for seed in seeds]

    def collect(mapped: Iterable) -> list:
        results = []
        for r in mapped:
            results.append(r)
            if progress is not None:
                progress(len(results), len(jobs))
        return results

    warm_up(jobs, builtin_only=True)  # compiled here once, the workers load the cached kernels
    if executor is None:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = collect(pool.map(_one, jobs))
    else:
        results = collect(executor.map(_one, jobs))
    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {s: [] for s in strategies}
    for (summary, t, explored) in results:
        if t is not None:
            curves[summary["strategy"]].append((t, explored))
    return Comparison(runs=[r[0] for r in results], curves=curves)
