"""Tuning a strategy's parameters with Optuna: ``troopers tune STUDY.toml`` (``docs/tuning.md``).

A study file (TOML) names the base scenario, the ranges of the parameters to tune, the training
maps and seeds the objective is computed over, and a held-out set of test maps and seeds::

    name = "field"
    trials = 40                 # finished (complete or pruned) trials to reach
    seed = 0                    # the sampler's seed
    objective = "completion-then-time"   # or "multi"

    [set]                       # any key of a scenario file, as in a sweep's [set]
    t_max = 200.0
    team.robots = 3
    strategy.name = "field"

    [params]                    # strategy parameters (or dotted scenario keys)
    k_att = {low = 0.2, high = 5.0, log = true}
    rho0_rob = {low = 0.8, high = 3.0}
    single_leader = [true, false]    # a categorical choice
    f_max = 100.0                    # a fixed value

    [train]
    maps = ["gen:rooms:1:width_m=16:height_m=12", {source = "map.yaml", start = [1.0, 2.0]}]
    seeds = 2                   # a count (children of SeedSequence(root_seed)) or a list of seeds

    [test]
    maps = ["gen:cave:9"]
    seeds = 10

    [pruner]
    kind = "median"             # or "none"

The objective ``completion-then-time`` (minimised) is
``2 N (1 - completion) + mean_t99 / t_max + (1 - mean_explored)`` over the ``N`` training runs:
``completion`` is the fraction of runs that end ``complete``, ``mean_t99`` the mean time to 99 %
explored (a run that never reaches it counts ``t_max``), ``mean_explored`` the mean explored
fraction at the end. The last two terms together lie in ``[0, 2)`` and one more incomplete run
adds exactly 2, so completion comes first; among equal completions the time decides, and the
explored fraction separates runs that all time out before 99 % (where the time term is flat). ``multi`` makes a two-objective study
(maximise completion, minimise mean ``t_99``; Optuna cannot prune those).

Each trial is deterministic: its runs use the fixed seeds of ``[train]``, and the sampler is
seeded with the study seed and the number of trials finished before it, so that a study that was
killed and resumed asks the same parameters as one that ran straight through.
"""

from __future__ import annotations

from ..scenario import scenario_toml
from .objective import score
from .report import SUMMARY_HEAD, summary_cells
from .search import TuneRun, run_tune
from .study import OBJECTIVES, EvalSet, Param, Study, load_study, parse_study

__all__ = ["Study", "Param", "EvalSet", "load_study", "parse_study", "run_tune", "TuneRun", "score", "OBJECTIVES",
           "scenario_toml", "summary_cells", "SUMMARY_HEAD"]
