"""The objective of a tuning study over its training runs (see :mod:`troopers.tune`)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np


def _t99(row: dict[str, Any]) -> float:
    t = row.get("t_99")
    return float(row["t_max"] if t is None or t == "" else t)


def score(rows: Sequence[dict[str, Any]], n_total: int, t_max: float) -> dict[str, float]:
    """The objective of a set of run rows (``runs.csv`` fields; errors count as incomplete at
    ``t_max``, explored 0): ``completion``, ``mean_t99`` (``t_max`` for a run that never
    reached 99 %), ``mean_explored`` and
    ``score = 2 n_total (1 - completion) + mean_t99 / t_max + (1 - mean_explored)`` (lower is better).

    >>> rows = [{"status": "ok", "termination": "complete", "t_99": 50.0, "t_max": 100.0, "explored_fraction": 1.0},
    ...         {"status": "ok", "termination": "timeout", "t_99": None, "t_max": 100.0, "explored_fraction": 0.5}]
    >>> score(rows, 2, 100.0)
    {'completion': 0.5, 'mean_t99': 75.0, 'mean_explored': 0.75, 'score': 3.0}
    """
    done = [r.get("status") == "ok" and r.get("termination") == "complete" for r in rows]
    t99 = [_t99(r) if r.get("status") == "ok" else t_max for r in rows]
    explored = [float(r.get("explored_fraction") or 0.0) if r.get("status") == "ok" else 0.0 for r in rows]
    completion = float(np.mean(done)) if rows else 0.0
    mean_t99 = float(np.mean(t99)) if rows else t_max
    mean_explored = float(np.mean(explored)) if rows else 0.0
    return {"completion": completion, "mean_t99": mean_t99, "mean_explored": mean_explored,
            "score": 2.0 * n_total * (1.0 - completion) + mean_t99 / t_max + (1.0 - mean_explored)}


def _row(outcome_row: dict[str, Any], t_max: float) -> dict[str, Any]:
    r = outcome_row
    return {"map": r.get("map"), "seed": r["seed"], "status": r["status"], "error": r.get("error"),
            "termination": r.get("termination"), "t_99": r.get("t_99"), "t_90": r.get("t_90"),
            "explored_fraction": r.get("explored_fraction"), "t_max": r.get("t_max") or t_max,
            "sim_time": r.get("sim_time")}


