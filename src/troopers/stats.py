"""Statistics over repeated runs: completion rate and means with 95 % confidence intervals.

Used by ``troopers compare`` and ``troopers sweep``, so both report the same numbers the same way.

>>> runs = [{"termination": "complete", "t_90": 10.0, "t_99": 20.0, "path_length_total": 5.0, "overlap_rate": 0.1},
...         {"termination": "timeout", "t_90": 14.0, "t_99": None, "path_length_total": 7.0, "overlap_rate": 0.3}]
>>> s = summarize_runs(runs)
>>> s["completion_rate"], s["t_90_mean"], s["t_99_runs"], s["path_length_mean"]
(0.5, 12.0, 1, 6.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np
from scipy import stats

__all__ = ["mean_ci", "summarize_runs", "markdown_table", "SUMMARY_COLUMNS", "Paired", "paired_difference",
           "wilson_interval"]

#: The timing metrics (averaged over the runs that reached the level) and the metrics averaged
#: over every run.
REACHED = ("t_90", "t_99")
EVERY_RUN = ("path_length_total", "overlap_rate")

SUMMARY_COLUMNS = ["runs", "completion_rate"] + [
    f"{m}_{part}" for m in REACHED for part in ("mean", "ci95", "runs")
] + [f"{m.removesuffix('_total')}_{part}" for m in EVERY_RUN for part in ("mean", "ci95")]


def mean_ci(values: Iterable[float | None]) -> tuple[float | None, float | None]:
    """Mean and half-width of its 95 % Student-t confidence interval; None values are left out.

    >>> m, half = mean_ci([1.0, 2.0, 3.0])
    >>> m, round(half, 4)
    (2.0, 2.4841)
    >>> mean_ci([None, 4.0])
    (4.0, None)
    """
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if len(v) == 0:
        return None, None
    if len(v) == 1:
        return float(v[0]), None
    half = stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v))
    return float(v.mean()), float(half)


#: The fewest pairs whose effect size (d_z) is reported.
EFFECT_MIN_N = 5


@dataclass(frozen=True)
class Paired:
    """The mean of per-seed differences ``a - b`` with its 95 % Student-t interval.

    ``effect`` is the standardised mean difference of paired samples (Cohen's d_z: the mean
    difference over the standard deviation of the differences); ``None`` when every pair
    differs by the same amount (no spread to scale by) or there is a single pair.
    """

    n: int
    mean: float
    low: float
    high: float
    effect: float | None

    def side(self) -> int:
        """+1 when the interval lies above 0, -1 below, 0 when it contains 0."""
        return 1 if self.low > 0 else (-1 if self.high < 0 else 0)

    def text(self, unit: str = "", scale: float = 1.0) -> str:
        """The difference, its interval, the effect size (from :data:`EFFECT_MIN_N` pairs on: with
        fewer, the spread it is scaled by is no estimate) and ``n``."""
        e = "" if self.effect is None or self.n < EFFECT_MIN_N else f", d_z = {self.effect:.2f}"
        return (f"{scale * self.mean:+.1f}{unit} [95 % CI {scale * self.low:+.1f}, {scale * self.high:+.1f}]"
                f"{e}, n = {self.n}")


def paired_difference(a: Sequence[float], b: Sequence[float]) -> Paired:
    """Paired comparison of two strategies run on the same seeds: ``a[i] - b[i]``.

    >>> d = paired_difference([10.0, 12.0, 11.0], [14.0, 15.0, 16.0])
    >>> d.mean, d.side(), round(d.effect, 2)
    (-4.0, -1, -4.0)
    >>> paired_difference([1.0, 1.0], [0.0, 0.0]).effect is None
    True
    """
    if len(a) != len(b) or len(a) == 0:
        raise ValueError(f"paired samples need the same, non-zero length: {len(a)} and {len(b)}")
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    mean = float(d.mean())
    if len(d) == 1:
        return Paired(1, mean, mean, mean, None)
    sd = float(d.std(ddof=1))
    half = float(stats.t.ppf(0.975, len(d) - 1)) * sd / math.sqrt(len(d))
    return Paired(len(d), mean, mean - half, mean + half, mean / sd if sd > 1e-12 else None)


def wilson_interval(k: int, n: int) -> tuple[float, float]:
    """The Wilson score 95 % interval of a proportion ``k / n``.

    >>> [round(x, 3) for x in wilson_interval(20, 20)]
    [0.839, 1.0]
    >>> [round(x, 3) for x in wilson_interval(4, 20)]
    [0.081, 0.416]
    """
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval needs 0 <= k <= n and n > 0: k = {k}, n = {n}")
    z = float(stats.norm.ppf(0.975))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def summarize_runs(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The :data:`SUMMARY_COLUMNS` of a group of run summaries (dicts with the summary keys).

    ``t_90`` and ``t_99`` are averaged over the runs that reached the level (``*_runs`` says how
    many); path length and overlap rate over every run.
    """
    out: dict[str, Any] = {"runs": len(runs),
                           "completion_rate": float(np.mean([r["termination"] == "complete" for r in runs])) if runs else None}
    for m in REACHED:
        mean, half = mean_ci(r[m] for r in runs)
        out.update({f"{m}_mean": mean, f"{m}_ci95": half, f"{m}_runs": sum(r[m] is not None for r in runs)})
    for m in EVERY_RUN:
        mean, half = mean_ci(r[m] for r in runs)
        name = m.removesuffix("_total")
        out.update({f"{name}_mean": mean, f"{name}_ci95": half})
    return out


def markdown_table(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    """A Markdown table of :func:`summarize_runs` rows, led by the columns ``keys``."""
    def ci(m: float | None, h: float | None, n: int | None = None) -> str:
        if m is None:
            return "never reached"
        return f"{m:.1f}" + (f" ± {h:.1f}" if h is not None else "") + (f" (n={n})" if n is not None else "")

    head = [*keys, "runs", "complete", "t_90 (s)", "t_99 (s)", "path length (m)", "overlap rate"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r[k]) for k in keys] + [
            str(r["runs"]), "-" if r["completion_rate"] is None else f"{100 * r['completion_rate']:.0f} %",
            ci(r["t_90_mean"], r["t_90_ci95"], r["t_90_runs"]), ci(r["t_99_mean"], r["t_99_ci95"], r["t_99_runs"]),
            ci(r["path_length_mean"], r["path_length_ci95"]),
            "-" if r["overlap_rate_mean"] is None else f"{r['overlap_rate_mean']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + ("\n\nMeans over the runs that reached the level (t_90, t_99) or over every run, "
                               "with the half-width of the 95 % confidence interval.\n")
