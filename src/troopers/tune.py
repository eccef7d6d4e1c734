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

import hashlib
import io
import itertools
import json
import math
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ._files import atomic_write_text, output_lock
from .errors import ScenarioError, TroopersError, cut
from .experiments import Trial, _finished, _trial_scenario, check_trial_count, trial_seeds
from .maps import load_map
from .scenario import Scenario, load_scenario, read_toml
from .stats import mean_ci, wilson_interval
from .warmup import warm_up

__all__ = ["Study", "Param", "EvalSet", "load_study", "parse_study", "run_tune", "TuneRun", "score", "OBJECTIVES",
           "scenario_toml"]

OBJECTIVES = ("completion-then-time", "multi")
_TOP = {"name", "scenario", "seed", "trials", "objective", "set", "params", "train", "test", "pruner", "sampler"}
_SET_TABLE = {"maps", "seeds", "root_seed"}
_PRUNER = {"kind", "startup_trials", "warmup_steps"}
_SAMPLER = {"startup_trials"}
_RANGE = {"low", "high", "log", "step"}
_MAX_CORNERS = 4096


# ------------------------------------------------------------------------------ the study file
@dataclass(frozen=True)
class Param:
    """One entry of ``[params]``: a float or int range, a categorical choice, or a fixed value."""

    name: str              # as written in the file (``k_att``, ``team.spread``)
    key: str               # the scenario key path (``strategy.k_att``)
    kind: str              # "float", "int", "categorical" or "fixed"
    low: Any = None
    high: Any = None
    log: bool = False
    step: Any = None
    choices: tuple = ()

    def ends(self) -> tuple:
        """The values a range can take at its extremes (every choice of a categorical)."""
        if self.kind in ("float", "int"):
            return (self.low, self.high)
        return self.choices

    def suggest(self, trial: Any) -> Any:
        if self.kind == "float":
            return trial.suggest_float(self.name, self.low, self.high, log=self.log, step=self.step)
        if self.kind == "int":
            return trial.suggest_int(self.name, self.low, self.high, log=self.log, step=self.step or 1)
        if self.kind == "categorical":
            return trial.suggest_categorical(self.name, list(self.choices))
        return self.choices[0]

    def describe(self) -> str:
        if self.kind in ("float", "int"):
            extra = (", log" if self.log else "") + (f", step {self.step}" if self.step else "")
            return f"{self.kind} [{self.low}, {self.high}]{extra}"
        if self.kind == "categorical":
            return "one of " + ", ".join(map(str, self.choices))
        return f"fixed {self.choices[0]}"


@dataclass(frozen=True)
class MapSpec:
    source: str                       # as written in the file
    start: tuple[float, float] | None = None

    @property
    def label(self) -> str:
        text = self.source
        return Path(text).stem if text.endswith((".yaml", ".yml", ".png", ".pgm", ".toml")) else text


@dataclass(frozen=True)
class EvalSet:
    """Maps and seeds a parameter set is run on (``[train]`` or ``[test]``)."""

    maps: tuple[MapSpec, ...]
    seeds: tuple[int, ...]

    @property
    def runs(self) -> int:
        return len(self.maps) * len(self.seeds)


@dataclass(frozen=True)
class Study:
    """A validated study file."""

    name: str
    source: str
    base_dir: Path
    top_scenario: str | None
    bases: dict = field(compare=False, repr=False)
    fixed: dict = field(compare=False)
    params: tuple[Param, ...] = ()
    train: EvalSet = EvalSet((), ())
    test: EvalSet | None = None
    trials: int = 20
    seed: int = 0
    objective: str = "completion-then-time"
    pruner: str = "median"
    pruner_startup: int = 3
    pruner_warmup: int = 0
    sampler_startup: int = 5
    strategy: str = "leader"

    @property
    def tuned(self) -> tuple[Param, ...]:
        return tuple(p for p in self.params if p.kind != "fixed")

    def scenario(self, values: dict[str, Any], m: MapSpec | None) -> Scenario:
        """The scenario of ``values`` (param name -> value; those left out take the strategy's
        defaults) on map ``m`` (None: the base scenario's own map)."""
        changes = {p.key: values[p.name] for p in self.params if p.name in values}
        changes.update({p.key: p.choices[0] for p in self.params if p.kind == "fixed"})
        if m is not None:
            changes["map.source"] = m.source
            if m.start is not None:
                changes["team.start"] = list(m.start)
        params = {"scenario": self.top_scenario} if self.top_scenario else {}
        return _trial_scenario({**params, **changes}, self.fixed, self.bases, self.top_scenario, self.source,
                               self.base_dir)

    def runs(self, values: dict[str, Any], which: EvalSet, tag: str) -> list[Trial]:
        """One run per (seed, map), seed by seed (so that the first stages are the first seeds)."""
        per_map = [self.scenario(values, m) for m in which.maps]
        out = []
        for k, seed in enumerate(which.seeds):
            for m, sc in zip(which.maps, per_map):
                out.append(Trial(index=len(out), trial_id=f"{tag}-{len(out)}", params=(("map", m.label),),
                                 seed_index=k, seed=seed, scenario=sc.replace(seed=seed)))
        return out

    def definition(self) -> dict[str, Any]:
        """What identifies the study's trials (checked on resume; ``trials`` may change)."""
        return {"name": self.name, "seed": self.seed, "objective": self.objective, "strategy": self.strategy,
                "fixed": {k: _jsonable(v) for k, v in sorted(self.fixed.items())},
                "scenario": self.top_scenario,
                "params": [{"name": p.name, "kind": p.kind, "low": p.low, "high": p.high, "log": p.log,
                            "step": p.step, "choices": list(p.choices)} for p in self.params],
                "train": {"maps": [[m.source, m.start] for m in self.train.maps], "seeds": list(self.train.seeds)},
                "pruner": [self.pruner, self.pruner_startup, self.pruner_warmup],
                "sampler": self.sampler_startup}

    def digest(self) -> str:
        return hashlib.sha1(json.dumps(self.definition(), sort_keys=True, default=str).encode()).hexdigest()[:16]


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _strip(message: str, where: str) -> str:
    """An inner error message without the study file's name in front (the outer one names it)."""
    while message.startswith(where):
        message = message[len(where):].lstrip(" :")
        if message.startswith("(scenario"):
            message = message.split(")", 1)[-1].lstrip(" :")
    return message


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; every parameter range and map is checked before anything runs."""
    path = Path(path)
    return parse_study(read_toml(path, "study"), where=str(path), base_dir=path.parent)


def _parse_param(name: str, spec: Any, where: str) -> Param:
    key = name if "." in name else f"strategy.{name}"
    if key in ("strategy.name", "strategy.plugin", "seed", "map.source", "scenario"):
        raise ScenarioError(f"{where}: params.{name}: cannot be tuned (set it in [set], [train] or [test])")
    if isinstance(spec, dict):
        for k in spec:
            if k not in _RANGE:
                raise ScenarioError(f"{where}: params.{name}: unknown key {k}; allowed: {', '.join(sorted(_RANGE))}")
        if "low" not in spec or "high" not in spec:
            raise ScenarioError(f"{where}: params.{name} = {cut(spec)}: a range needs low and high")
        low, high, log, step = spec["low"], spec["high"], spec.get("log", False), spec.get("step")
        for k, v in (("low", low), ("high", high)):
            if not _is_number(v):
                raise ScenarioError(f"{where}: params.{name}.{k} = {cut(v)}: must be a finite number")
        if not isinstance(log, bool):
            raise ScenarioError(f"{where}: params.{name}.log = {cut(log)}: must be true or false")
        if not low < high:
            raise ScenarioError(f"{where}: params.{name}: empty range: low = {low} must be smaller than high = {high}")
        if log and low <= 0:
            raise ScenarioError(f"{where}: params.{name}: a log range needs low > 0, got low = {low}")
        if step is not None and (not _is_number(step) or step <= 0):
            raise ScenarioError(f"{where}: params.{name}.step = {cut(step)}: must be a number > 0")
        if step is not None and log:
            raise ScenarioError(f"{where}: params.{name}: give log or step, not both")
        integer = all(isinstance(v, int) for v in (low, high)) and (step is None or isinstance(step, int))
        return Param(name, key, "int" if integer else "float", low, high, log, step)
    if isinstance(spec, list):
        if not spec:
            raise ScenarioError(f"{where}: params.{name} = []: an empty list of choices")
        if not all(isinstance(v, (bool, int, float, str)) for v in spec):
            raise ScenarioError(f"{where}: params.{name} = {cut(spec)}: choices must be numbers, strings or booleans")
        if len(set(map(json.dumps, spec))) != len(spec):
            raise ScenarioError(f"{where}: params.{name} = {cut(spec)}: lists a value twice")
        return Param(name, key, "categorical", choices=tuple(spec))
    return Param(name, key, "fixed", choices=(spec,))


def _parse_eval(data: Any, key: str, where: str, base_dir: Path) -> EvalSet:
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: {key} must be a table ([{key}])")
    for k in data:
        if k not in _SET_TABLE:
            raise ScenarioError(f"{where}: unknown key {key}.{k}; allowed: {', '.join(sorted(_SET_TABLE))}")
    maps = data.get("maps")
    if not isinstance(maps, list) or not maps:
        raise ScenarioError(f"{where}: {key}.maps must be a non-empty list of maps")
    specs = []
    for i, m in enumerate(maps):
        label = f"{where}: {key}.maps[{i}]"
        if isinstance(m, str):
            specs.append(MapSpec(m))
            continue
        if not isinstance(m, dict) or "source" not in m or not isinstance(m["source"], str):
            raise ScenarioError(f"{label} = {cut(m)}: must be a map source or a table {{source = ..., start = [x, y]}}")
        for k in m:
            if k not in ("source", "start"):
                raise ScenarioError(f"{label}: unknown key {k}; allowed: source, start")
        start = m.get("start")
        if start is not None and (not isinstance(start, list) or len(start) != 2 or not all(map(_is_number, start))):
            raise ScenarioError(f"{label}.start = {cut(start)}: must be one point [x, y] (metres)")
        specs.append(MapSpec(m["source"], None if start is None else (float(start[0]), float(start[1]))))
    if len({(s.source, s.start) for s in specs}) != len(specs):
        raise ScenarioError(f"{where}: {key}.maps lists a map twice")
    seeds, root = data.get("seeds", 1), data.get("root_seed", 0)
    if not isinstance(root, int) or isinstance(root, bool) or root < 0:
        raise ScenarioError(f"{where}: {key}.root_seed = {cut(root)}: must be an integer >= 0")
    if isinstance(seeds, list):
        if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**32 for s in seeds):
            raise ScenarioError(f"{where}: {key}.seeds = {cut(seeds)}: must be a count >= 1 or a non-empty list of seeds >= 0")
        if len(set(seeds)) != len(seeds):
            raise ScenarioError(f"{where}: {key}.seeds = {cut(seeds)}: lists a seed twice")
        seed_list = tuple(seeds)
    elif isinstance(seeds, int) and not isinstance(seeds, bool) and seeds >= 1:
        check_trial_count(seeds * len(specs), f"{where}: {key}")
        seed_list = tuple(trial_seeds(root, seeds))
    else:
        raise ScenarioError(f"{where}: {key}.seeds = {cut(seeds)}: must be a count >= 1 or a non-empty list of seeds >= 0")
    return EvalSet(tuple(specs), seed_list)


def _int(data: dict, key: str, default: int, low: int, where: str) -> int:
    v = data.get(key, default)
    if not isinstance(v, int) or isinstance(v, bool) or v < low:
        raise ScenarioError(f"{where}: {key} = {cut(v)}: must be an integer >= {low}")
    return v


def parse_study(data: dict, where: str = "study", base_dir: Path | None = None) -> Study:
    """Validate the table of a study file (paths are relative to ``base_dir``)."""
    base_dir = base_dir or Path(".")
    for k in data:
        if k not in _TOP:
            raise ScenarioError(f"{where}: unknown key {k}; allowed: {', '.join(sorted(_TOP))}")
    name = data.get("name", Path(where).stem)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}: name = {cut(name)}: must be a non-empty string")
    trials = _int(data, "trials", 20, 1, where)
    seed = _int(data, "seed", 0, 0, where)
    objective = data.get("objective", OBJECTIVES[0])
    if objective not in OBJECTIVES:
        raise ScenarioError(f"{where}: objective = {cut(objective)}: choose one of {', '.join(OBJECTIVES)}")
    for key in ("set", "params", "pruner", "sampler"):
        if not isinstance(data.get(key, {}), dict):
            raise ScenarioError(f"{where}: {key} must be a table ([{key}])")
    pruner_t, sampler_t = data.get("pruner", {}), data.get("sampler", {})
    for table, allowed, key in ((pruner_t, _PRUNER, "pruner"), (sampler_t, _SAMPLER, "sampler")):
        for k in table:
            if k not in allowed:
                raise ScenarioError(f"{where}: unknown key {key}.{k}; allowed: {', '.join(sorted(allowed))}")
    pruner = pruner_t.get("kind", "median")
    if pruner not in ("median", "none"):
        raise ScenarioError(f"{where}: pruner.kind = {cut(pruner)}: choose median or none")
    if objective == "multi" and pruner != "none" and "kind" in pruner_t:
        raise ScenarioError(f"{where}: pruner.kind = {pruner!r}: Optuna cannot prune a multi-objective study; "
                            "use kind = \"none\"")
    if objective == "multi":
        pruner = "none"
    pruner_startup = _int(pruner_t, "startup_trials", 3, 0, f"{where}: pruner")
    pruner_warmup = _int(pruner_t, "warmup_steps", 0, 0, f"{where}: pruner")
    sampler_startup = _int(sampler_t, "startup_trials", min(10, max(2, trials // 4)), 0, f"{where}: sampler")

    fixed = _flatten(data.get("set", {}))
    for key in ("seed", "map.source", "scenario"):
        if key in fixed:
            raise ScenarioError(f"{where}: set.{key}: cannot be set here "
                                + {"seed": "(seeds come from [train] and [test])",
                                   "map.source": "(name the maps in [train] and [test])",
                                   "scenario": "(name the base scenario at the top level)"}[key])
    top = data.get("scenario")
    bases: dict = {}
    if top is not None:
        if not isinstance(top, str):
            raise ScenarioError(f"{where}: scenario = {cut(top)}: must be a path to a scenario file")
        bases[top] = (read_toml(base_dir / top), (base_dir / top).parent)
    params = tuple(_parse_param(k, v, where) for k, v in _params_table(data.get("params", {})).items())
    for p in params:
        if p.key in fixed:
            raise ScenarioError(f"{where}: params.{p.name}: also set in [set]; give it in one place")
    if "train" not in data:
        raise ScenarioError(f"{where}: no [train] table: name the training maps and seeds")
    train = _parse_eval(data["train"], "train", where, base_dir)
    test = _parse_eval(data["test"], "test", where, base_dir) if "test" in data else None

    study = Study(name=name, source=where, base_dir=base_dir, top_scenario=top, bases=bases, fixed=fixed,
                  params=params, train=train, test=test, trials=trials, seed=seed, objective=objective,
                  pruner=pruner, pruner_startup=pruner_startup, pruner_warmup=pruner_warmup,
                  sampler_startup=sampler_startup)
    base = study.scenario({}, None)  # the base scenario with [set]: checks [set]
    study = _with_strategy(study, base.strategy)
    _check_ranges(study)
    for which, key in ((train, "train"), (test, "test")):
        if which is None:
            continue
        for i, m in enumerate(which.maps):
            sc = study.scenario({}, m)
            try:
                load_map(sc.map, resolution=sc.map_resolution)
            except TroopersError as exc:
                raise ScenarioError(f"{where}: {key}.maps[{i}] = {m.source!r}: {_strip(str(exc), where)}") from None
    return study


def _params_table(table: dict) -> dict[str, Any]:
    """``[params]`` entries: a range table stays whole, a sub-table of keys is a dotted path."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict) and not (set(v) & _RANGE) and v:
            out.update({f"{k}.{kk}": vv for kk, vv in _params_table(v).items()})
        else:
            out[k] = v
    return out


def _with_strategy(study: Study, strategy: str) -> Study:
    import dataclasses

    return dataclasses.replace(study, strategy=strategy)


def _check_ranges(study: Study) -> None:
    """Build the strategy's parameters at both ends of every range (alone, then every corner of
    the box together), so that a value the strategy refuses is found now, not in a trial."""
    where = study.source
    for p in study.params:
        for end, value in zip(("low", "high") if p.kind in ("float", "int") else itertools.repeat("value"), p.ends()):
            try:
                study.scenario({p.name: value}, None)
            except ScenarioError as exc:
                what = f"params.{p.name}" + (f".{end} = {value!r}" if p.kind in ("float", "int") else f" = {value!r}")
                raise ScenarioError(f"{where}: {what}: outside what strategy {study.strategy!r} accepts: "
                                    f"{_strip(str(exc), where)}") from None
    tuned = study.tuned
    if len(tuned) < 2 or math.prod(len(p.ends()) for p in tuned) > _MAX_CORNERS:
        return
    for corner in itertools.product(*(p.ends() for p in tuned)):
        values = dict(zip((p.name for p in tuned), corner))
        try:
            study.scenario(values, None)
        except ScenarioError as exc:
            text = ", ".join(f"{k} = {v!r}" for k, v in values.items())
            raise ScenarioError(f"{where}: params: the ranges allow a combination strategy {study.strategy!r} "
                                f"refuses ({text}): {_strip(str(exc), where)}; narrow the ranges") from None


# ------------------------------------------------------------------------------ the objective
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


def _evaluate(runs: list[Trial], executor: Executor | None, in_flight: int, labels: list[str],
              on_stage: Callable[[int, list[dict[str, Any]]], bool] | None = None,
              stage_size: int = 0) -> list[dict[str, Any]] | None:
    """Run ``runs`` on the executor; after each full stage (``stage_size`` runs, in order),
    ``on_stage(k, rows so far)`` may stop the rest (returns None then)."""
    results: dict[int, dict[str, Any]] = {}
    stages = len(runs) // stage_size if stage_size else 0
    stage = 0
    gen = _finished(runs, executor, in_flight)
    try:
        for outcome in gen:
            row = outcome["row"]
            row["map"] = labels[row["trial"]]
            results[row["trial"]] = _row(row, runs[row["trial"]].scenario.t_max)
            while on_stage is not None and stage < stages - 1 and \
                    all(i in results for i in range((stage + 1) * stage_size)):
                if on_stage(stage, [results[i] for i in range((stage + 1) * stage_size)]):
                    return None
                stage += 1
    finally:
        gen.close()
    return [results[i] for i in range(len(runs))]


# ------------------------------------------------------------------------------ running a study
@dataclass
class TuneRun:
    """What :func:`run_tune` did."""

    out: Path
    ran: int
    before: int
    pruned: int
    failed: int
    best_params: dict[str, Any]
    best_value: Any
    report: Path
    evaluation: dict[str, Any] = field(default_factory=dict)


def _optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise TroopersError("troopers tune needs Optuna: pip install 'troopers[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def default_storage(out: Path) -> str:
    return f"sqlite:///{(out / 'study.db').resolve()}"


def _sampler(optuna: Any, study: Study, finished: int) -> Any:
    seed = int(np.random.SeedSequence([study.seed, finished]).generate_state(1, np.uint32)[0])
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=study.sampler_startup)


def _pruner(optuna: Any, study: Study) -> Any:
    if study.pruner == "none":
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(n_startup_trials=study.pruner_startup, n_warmup_steps=study.pruner_warmup)


def _finished_trials(ostudy: Any, optuna: Any) -> list[Any]:
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return ostudy.get_trials(deepcopy=False, states=states)


def open_study(study: Study, storage: str, resume: bool, where: str) -> Any:
    """Create the Optuna study, or load it with ``resume`` (checking that it is the same study
    definition); RUNNING trials left by a killed process are marked FAIL."""
    optuna = _optuna()
    try:
        names = [s.study_name for s in optuna.study.get_all_study_summaries(storage)]
    except Exception as exc:  # noqa: BLE001 - any storage error is the user's URL
        raise TroopersError(f"cannot open the Optuna storage {storage}: {exc}") from None
    directions = ["maximize", "minimize"] if study.objective == "multi" else ["minimize"]
    if study.name in names:
        ostudy = optuna.load_study(study_name=study.name, storage=storage, sampler=_sampler(optuna, study, 0),
                                   pruner=_pruner(optuna, study))
        if ostudy.trials and not resume:
            raise ScenarioError(f"{where}: already holds study {study.name!r} ({len(ostudy.trials)} trials); "
                                "pass --resume to continue it, or choose another --out / --storage")
        recorded = ostudy.user_attrs.get("definition")
        if recorded is not None and recorded != study.digest():
            raise ScenarioError(f"{where}: study {study.name!r} was written by a different study definition; "
                                "cannot resume it with this file (choose another --out / --storage)")
    else:
        ostudy = optuna.create_study(study_name=study.name, storage=storage, directions=directions,
                                     sampler=_sampler(optuna, study, 0), pruner=_pruner(optuna, study))
    ostudy.set_user_attr("definition", study.digest())
    for t in ostudy.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        ostudy.tell(t.number, state=optuna.trial.TrialState.FAIL)
    return ostudy


def run_tune(study: Study, out: str | Path, executor: Executor | None = None, in_flight: int = 1,
             storage: str | None = None, resume: bool = False, trials: int | None = None,
             progress: Callable[[int, int, str], None] | None = None, figures: bool = True) -> TuneRun:
    """Run ``study`` until ``trials`` (default: the file's) trials are finished (complete or
    pruned), then evaluate the best parameters on the training and test sets and write the
    folder ``out`` (``best.toml``, ``trials.csv``, ``report.md``, figures). The folder is locked
    for the duration; the Optuna storage defaults to ``sqlite:///OUT/study.db``."""
    out = Path(out)
    with output_lock(out):
        return _run_tune(study, out, executor, in_flight, storage, resume, trials or study.trials, progress, figures)


def _run_tune(study: Study, out: Path, executor: Executor | None, in_flight: int, storage: str | None,
              resume: bool, n_trials: int, progress: Callable[[int, int, str], None] | None, figures: bool) -> TuneRun:
    optuna = _optuna()
    start = time.perf_counter()
    if storage is None and not resume and (out / "study.db").exists():
        raise ScenarioError(f"{out}: already holds a study (study.db); pass --resume to continue it, "
                            "or choose another --out")
    if storage is None:
        out.mkdir(parents=True, exist_ok=True)
    url = storage or default_storage(out)
    ostudy = open_study(study, url, resume, str(out) if storage is None else url)
    out.mkdir(parents=True, exist_ok=True)
    before = len(_finished_trials(ostudy, optuna))
    t_max_train = study.scenario({}, study.train.maps[0]).t_max
    labels = [m.label for _ in study.train.seeds for m in study.train.maps]
    warm_up([study.scenario({}, m) for m in study.train.maps], builtin_only=True)
    ran = failed_now = 0
    fails_in_a_row = 0
    if progress is not None:
        progress(min(before, n_trials), n_trials, "")
    while len(_finished_trials(ostudy, optuna)) < n_trials:
        finished = len(_finished_trials(ostudy, optuna))
        ostudy.sampler = _sampler(optuna, study, finished)
        trial = ostudy.ask()
        t0 = time.perf_counter()
        try:
            values = {p.name: p.suggest(trial) for p in study.params}
            try:
                runs = study.runs(values, study.train, f"trial{trial.number}")
            except ScenarioError as exc:  # a combination the strategy refuses (the corners were fine)
                trial.set_user_attr("error", _strip(str(exc), study.source))
                ostudy.tell(trial, state=optuna.trial.TrialState.FAIL)
                failed_now += 1
                fails_in_a_row += 1
                if fails_in_a_row >= max(10, n_trials):
                    raise ScenarioError(f"{study.source}: {fails_in_a_row} trials in a row had parameters the "
                                        f"strategy refuses (last: {_strip(str(exc), study.source)}); narrow the ranges")
                continue
            fails_in_a_row = 0
            pruned_at: list[int] = []

            def on_stage(k: int, rows: list[dict[str, Any]]) -> bool:
                if study.objective == "multi":
                    return False
                trial.report(score(rows, study.train.runs, t_max_train)["score"], step=k)
                if trial.should_prune():
                    pruned_at.append(k)
                    return True
                return False

            rows = _evaluate(runs, executor, in_flight, labels, on_stage, stage_size=len(study.train.maps))
        except BaseException:
            try:  # an interrupt: the trial is no result (resume asks it again)
                ostudy.tell(trial, state=optuna.trial.TrialState.FAIL)
            except Exception:  # noqa: BLE001
                pass
            raise
        trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 3))
        ran += 1
        if rows is None:
            trial.set_user_attr("pruned_after_stage", pruned_at[0])
            ostudy.tell(trial, state=optuna.trial.TrialState.PRUNED)
            info = f"trial {trial.number} pruned"
        else:
            s = score(rows, study.train.runs, t_max_train)
            trial.set_user_attr("completion", s["completion"])
            trial.set_user_attr("mean_t99", s["mean_t99"])
            trial.set_user_attr("score", s["score"])
            trial.set_user_attr("mean_explored", s["mean_explored"])
            trial.set_user_attr("runs", rows)
            ostudy.tell(trial, [s["completion"], s["mean_t99"]] if study.objective == "multi" else s["score"])
            info = f"trial {trial.number}: completion {100 * s['completion']:.0f} %, mean t_99 {s['mean_t99']:.1f} s"
        if progress is not None:
            progress(min(len(_finished_trials(ostudy, optuna)), n_trials), n_trials, info)
    return _finish(study, ostudy, out, executor, in_flight, before, ran, figures, start, n_trials)


def _best(study: Study, ostudy: Any, optuna: Any) -> Any:
    complete = ostudy.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        raise TroopersError(f"{study.source}: no trial of study {study.name!r} completed (all pruned or failed)")
    if study.objective == "multi":
        return min(complete, key=lambda t: (-t.values[0], t.values[1], t.number))
    return min(complete, key=lambda t: (t.value, t.number))


def _finish(study: Study, ostudy: Any, out: Path, executor: Executor | None, in_flight: int, before: int, ran: int,
            figures: bool, start: float, n_trials: int) -> TuneRun:
    optuna = _optuna()
    states = optuna.trial.TrialState
    trials = ostudy.get_trials(deepcopy=False)
    best = _best(study, ostudy, optuna)
    best_values = {p.name: best.params[p.name] for p in study.tuned}
    pruned = sum(t.state == states.PRUNED for t in trials)
    failed = sum(t.state == states.FAIL for t in trials)

    # held-out evaluation: the best and the default parameters, on train (best: from its trial) and test
    evaluation: dict[str, list[dict[str, Any]]] = {"tuned/train": best.user_attrs["runs"]}
    todo = [("default/train", {}, study.train)]
    if study.test is not None:
        todo += [("tuned/test", best_values, study.test), ("default/test", {}, study.test)]
    for key, values, which in todo:
        runs = study.runs(values, which, key.replace("/", "-"))
        labels = [m.label for _ in which.seeds for m in which.maps]
        warm_up([r.scenario for r in runs[:1]], builtin_only=True)
        evaluation[key] = _evaluate(runs, executor, in_flight, labels) or []

    best_sc = study.scenario(best_values, (study.test or study.train).maps[0])
    text = scenario_toml(best_sc, header=[
        f"The best parameters of study {study.name!r} ({study.source}), trial {best.number} of {len(trials)};",
        f"map: the first {'test' if study.test else 'training'} map. Written by `troopers tune`."])
    atomic_write_text(out / "best.toml", text)
    from .scenario import scenario_to_dict

    loaded = load_scenario(out / "best.toml")  # what `troopers run best.toml` runs
    def settings(sc: Scenario) -> dict[str, Any]:
        return {k: v for k, v in scenario_to_dict(sc).items() if k != "source"}

    if settings(loaded) != settings(best_sc):
        raise TroopersError(f"{out / 'best.toml'}: does not read back as the best scenario (a bug; please report it)")
    _write_trials_csv(out / "trials.csv", study, trials, states)
    importances = _importances(ostudy, optuna, study)
    figure_files = _figures(out, study, ostudy, states, importances) if figures else []
    wall = time.perf_counter() - start
    report = out / "report.md"
    atomic_write_text(report, _report(study, ostudy, best, best_values, evaluation, importances, figure_files,
                                      trials, states, wall, ran, before, n_trials))
    _write_eval_csv(out / "evaluation.csv", evaluation)
    return TuneRun(out=out, ran=ran, before=before, pruned=pruned, failed=failed, best_params=best_values,
                   best_value=best.values if study.objective == "multi" else best.value, report=report,
                   evaluation=evaluation)


# ------------------------------------------------------------------------------ output
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def scenario_toml(sc: Scenario, header: Sequence[str] = ()) -> str:
    """A scenario file (TOML) that :func:`troopers.scenario.load_scenario` reads back as ``sc``
    (a map file as an absolute path)."""
    from .scenario import scenario_to_dict

    d = scenario_to_dict(sc)
    lines = [f"# {h}" for h in header]
    for k in ("seed", "dt", "t_max", "stall_time", "stall_distance"):
        lines.append(f"{k} = {_toml_value(getattr(sc, k))}")
    lines += ["", "[map]", f"source = {_toml_value(d['map'])}"]
    if sc.map_resolution is not None:
        lines.append(f"resolution = {_toml_value(sc.map_resolution)}")
    lines += ["", "[team]", f"robots = {sc.robots}"]
    if len(sc.starts) == 1:
        lines.append(f"start = {_toml_value(list(sc.starts[0]))}")
    else:
        lines.append(f"starts = {_toml_value([list(p) for p in sc.starts])}")
    for k in ("spread", "sensor_range", "v_max", "comm_range", "link_loss", "walls_block_links"):
        lines.append(f"{k} = {_toml_value(getattr(sc, k))}")
    lines += ["", "[strategy]", f"name = {_toml_value(sc.strategy)}"]
    for k, v in sc.params:
        lines.append(f"{k} = {_toml_value(v)}")
    if sc.plugins:
        lines.append(f"plugin = {_toml_value(d['plugins'])}")
    if sc.losses:
        lines += ["", "[faults]", f"lose = {_toml_value([list(p) for p in sc.losses])}"]
    return "\n".join(lines) + "\n"


def _csv_text(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    import csv

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if v is None else (json.dumps(v) if isinstance(v, (list, dict)) else v) for v in r])
    return buf.getvalue()


def _write_trials_csv(path: Path, study: Study, trials: Sequence[Any], states: Any) -> None:
    names = [p.name for p in study.tuned]
    header = ["number", "state", "score", "completion", "mean_t99", "mean_explored", "pruned_after_stage", "wall_s", *names, "error"]
    rows = []
    for t in trials:
        if study.objective == "multi":
            value = None
        else:
            value = t.value if t.state == states.COMPLETE else (
                t.intermediate_values[t.last_step] if t.state == states.PRUNED and t.last_step is not None else None)
        rows.append([t.number, t.state.name, value, t.user_attrs.get("completion"), t.user_attrs.get("mean_t99"),
                     t.user_attrs.get("mean_explored"), t.user_attrs.get("pruned_after_stage"), t.user_attrs.get("wall_s"),
                     *(t.params.get(n) for n in names), t.user_attrs.get("error")])
    atomic_write_text(path, _csv_text(header, rows))


def _write_eval_csv(path: Path, evaluation: dict[str, list[dict[str, Any]]]) -> None:
    cols = ["params", "set", "map", "seed", "status", "termination", "explored_fraction", "t_90", "t_99", "t_max", "error"]
    rows = []
    for key, runs in evaluation.items():
        which, part = key.split("/")
        rows += [[which, part, *(r.get(c) for c in cols[2:])] for r in runs]
    atomic_write_text(path, _csv_text(cols, rows))


def _importances(ostudy: Any, optuna: Any, study: Study) -> dict[str, float]:
    """Parameter importances (PED-ANOVA where Optuna has it: no scikit-learn needed), over the
    completed trials; empty when there are too few of them or a single parameter."""
    complete = ostudy.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    names = [p.name for p in study.tuned]
    if len(complete) < 2 or not names:
        return {}
    if len(names) == 1:
        return {names[0]: 1.0}
    imp = optuna.importance
    evaluator = imp.PedAnovaImportanceEvaluator() if hasattr(imp, "PedAnovaImportanceEvaluator") else None
    target = (lambda t: -t.values[0] * 1e6 + t.values[1]) if study.objective == "multi" else None
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if evaluator is None:
                from importlib.util import find_spec

                if find_spec("sklearn") is None:
                    return {}
            found = imp.get_param_importances(ostudy, evaluator=evaluator, params=names, target=target)
    except (ValueError, RuntimeError, ZeroDivisionError):
        return {}
    return {k: float(v) for k, v in found.items()}


def _trial_value(t: Any, study: Study, states: Any) -> float | None:
    if study.objective == "multi":
        return t.user_attrs.get("score")
    if t.state == states.COMPLETE:
        return float(t.value)
    if t.state == states.PRUNED and t.last_step is not None:
        return float(t.intermediate_values[t.last_step])
    return None


def _figures(out: Path, study: Study, ostudy: Any, states: Any, importances: dict[str, float]) -> list[str]:
    try:
        from .viz.style import new_figure, save_png
    except ImportError:
        return []
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return []
    trials = ostudy.get_trials(deepcopy=False)
    written = []
    fig = new_figure((6.4, 3.6), layout="constrained")
    ax = fig.add_subplot()
    done = [(t.number, t.value if study.objective != "multi" else t.user_attrs.get("score"))
            for t in trials if t.state == states.COMPLETE]
    pr = [(t.number, _trial_value(t, study, states)) for t in trials if t.state == states.PRUNED]
    if done:
        ax.plot([n for n, _ in done], [v for _, v in done], "o", color="tab:blue", label="complete")
        best, xs, ys = math.inf, [], []
        for n, v in sorted(done):
            best = min(best, v)
            xs.append(n)
            ys.append(best)
        ax.step(xs, ys, where="post", color="tab:red", label="best so far")
    if pr:
        ax.plot([n for n, _ in pr], [v for _, v in pr], "x", color="0.5",
                label="pruned (value at the stage it stopped)")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (lower is better)")
    ax.set_title(f"study {study.name}: optimisation history", fontsize=10)
    ax.legend(fontsize=8)
    save_png(fig, out / "history.png")
    written.append("history.png")
    if importances:
        fig = new_figure((6.4, 0.6 + 0.4 * len(importances)), layout="constrained")
        ax = fig.add_subplot()
        names = list(importances)[::-1]
        ax.barh(names, [importances[n] for n in names], color="tab:blue")
        ax.set_xlabel("importance (PED-ANOVA, completed trials)")
        ax.set_title("parameter importances", fontsize=10)
        save_png(fig, out / "importances.png")
        written.append("importances.png")
    top = list(importances)[:2] if len(importances) >= 2 else [p.name for p in study.tuned][:2]
    pts = [(t.params.get(top[0]), t.params.get(top[1]), _trial_value(t, study, states), t.state == states.PRUNED)
           for t in trials if len(top) == 2 and t.state in (states.COMPLETE, states.PRUNED)]
    pts = [p for p in pts if p[2] is not None and isinstance(p[0], (int, float)) and isinstance(p[1], (int, float))]
    if pts:
        fig = new_figure((5.6, 4.4), layout="constrained")
        ax = fig.add_subplot()
        vals = [p[2] for p in pts]
        sc = ax.scatter([p[0] for p in pts], [p[1] for p in pts], c=vals, cmap="viridis_r",
                        marker="o", s=[18 if p[3] else 40 for p in pts], edgecolors="black", linewidths=0.4)
        fig.colorbar(sc, ax=ax, label="objective (lower is better; small: pruned)")
        for p in study.tuned:
            if p.name == top[0] and p.log:
                ax.set_xscale("log")
            if p.name == top[1] and p.log:
                ax.set_yscale("log")
        ax.set_xlabel(top[0])
        ax.set_ylabel(top[1])
        ax.set_title("objective against the two most important parameters", fontsize=10)
        save_png(fig, out / "objective_vs_params.png")
        written.append("objective_vs_params.png")
    return written


def _summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    k = sum(r.get("status") == "ok" and r.get("termination") == "complete" for r in rows)
    lo, hi = wilson_interval(k, n) if n else (None, None)
    reached = [r["t_99"] for r in rows if r.get("status") == "ok" and r.get("t_99") is not None]
    capped = [_t99(r) if r.get("status") == "ok" else float(r["t_max"]) for r in rows]
    m, h = mean_ci(reached)
    mc, hc = mean_ci(capped)
    ex, hx = mean_ci([r.get("explored_fraction") for r in rows if r.get("status") == "ok"])
    return {"runs": n, "complete": k, "completion": k / n if n else None, "lo": lo, "hi": hi,
            "t99": m, "t99_ci": h, "t99_n": len(reached), "t99c": mc, "t99c_ci": hc, "explored": ex, "explored_ci": hx,
            "errors": sum(r.get("status") != "ok" for r in rows)}


def summary_cells(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Table cells of a set of runs: runs, completion with its Wilson 95 % interval, mean t_99
    over the runs that reached 99 % (95 % t-interval), mean t_99 with t_max for the others, and
    the mean explored fraction."""
    s = _summary(rows)

    def ci(m: float | None, h: float | None, fmt: str = "{:.1f}") -> str:
        if m is None:
            return "never reached"
        return fmt.format(m) + ("" if h is None else f" ± {fmt.format(h)}")

    comp = "-" if s["completion"] is None else \
        f"{100 * s['completion']:.0f} % [{100 * s['lo']:.0f}, {100 * s['hi']:.0f}]"
    return [str(s["runs"]), comp, ci(s["t99"], s["t99_ci"]) + f" (n={s['t99_n']})", ci(s["t99c"], s["t99c_ci"]),
            ci(None if s["explored"] is None else 100 * s["explored"],
               None if s["explored_ci"] is None else 100 * s["explored_ci"], "{:.1f}")]


SUMMARY_HEAD = ["runs", "complete [95 % CI]", "t_99 (s), runs that reached it", "t_99 (s), t_max if not reached",
                "explored (%)"]


def _report(study: Study, ostudy: Any, best: Any, best_values: dict[str, Any], evaluation: dict[str, Any],
            importances: dict[str, float], figures: list[str], trials: Sequence[Any], states: Any, wall: float,
            ran: int, before: int, n_trials: int) -> str:
    from .params import R_LEAD, FieldParams

    defaults = {**{f: getattr(FieldParams(), f) for f in FieldParams.__dataclass_fields__}, "r_lead": R_LEAD}
    base = study.scenario({}, study.train.maps[0])
    base_params = dict(base.params)
    n_complete = sum(t.state == states.COMPLETE for t in trials)
    n_pruned = sum(t.state == states.PRUNED for t in trials)
    n_failed = sum(t.state == states.FAIL for t in trials)
    lines = [f"# Tuning study `{study.name}`", "",
             f"Study file `{study.source}`, strategy `{study.strategy}`, objective `{study.objective}`"
             + (" (`2 N (1 - completion) + mean_t99 / t_max + (1 - mean_explored)`, N = "
                f"{study.train.runs} training runs; lower is better)" if study.objective != "multi" else
                " (maximise completion, minimise mean t_99)") + ".", "",
             f"- trials: {len(trials)} in the storage: {n_complete} complete, {n_pruned} pruned"
             f" (pruner: {study.pruner}), {n_failed} failed (interrupted, or parameters the strategy refused);"
             f" target {n_trials} finished; {ran} run now, {before} finished before",
             f"- training: {len(study.train.maps)} maps x {len(study.train.seeds)} seeds, t_max = {base.t_max:g} s, "
             f"{base.robots} robots, sensor {base.sensor_range:g} m",
             f"- sampler: TPE, seed {study.seed} (reseeded per trial from it and the number of finished trials), "
             f"{study.sampler_startup} random startup trials",
             f"- wall time of this command: {wall:.0f} s", ""]
    lines += ["## Best parameters", "",
              f"Trial {best.number}: " + (f"objective {best.value:.4f}" if study.objective != "multi" else
                                          f"completion {best.values[0]:.3f}, mean t_99 {best.values[1]:.1f} s")
              + ". `best.toml` is a scenario file with them.", "",
              "| parameter | range | best | default |", "|---|---|---|---|"]
    for p in study.params:
        value = best_values.get(p.name, p.choices[0] if p.kind == "fixed" else None)
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        default = base_params.get(p.key.removeprefix("strategy."), defaults.get(p.name, "-"))
        lines.append(f"| `{p.name}` | {p.describe()} | {shown} | {default} |")
    if importances:
        lines += ["", "## Parameter importances", "",
                  "PED-ANOVA over the completed trials (`optuna.importance.get_param_importances`); they sum to 1.", "",
                  "| parameter | importance |", "|---|---|"]
        lines += [f"| `{k}` | {v:.3f} |" for k, v in importances.items()]
    lines += ["", "## Train and test", "",
              "The best parameters and the defaults (the base scenario with `[set]`, no `[params]`), on the "
              "training maps and seeds and on the held-out test maps and seeds. Completion: Wilson 95 % "
              "interval; times: mean ± half-width of the 95 % Student-t interval.", "",
              "| parameters | set | " + " | ".join(SUMMARY_HEAD) + " |", "|---|---|" + "---|" * len(SUMMARY_HEAD)]
    for key in ("tuned/train", "tuned/test", "default/train", "default/test"):
        if key in evaluation:
            which, part = key.split("/")
            lines.append(f"| {which} | {part} | " + " | ".join(summary_cells(evaluation[key])) + " |")
    if study.test is None:
        lines += ["", "No `[test]` table in the study file: no held-out evaluation."]
    else:
        lines += ["", f"Test: {len(study.test.maps)} maps x {len(study.test.seeds)} seeds.", "",
                  "### Per test map", "", "| map | parameters | " + " | ".join(SUMMARY_HEAD) + " |",
                  "|---|---|" + "---|" * len(SUMMARY_HEAD)]
        for m in study.test.maps:
            for which in ("tuned", "default"):
                rows = [r for r in evaluation[f"{which}/test"] if r["map"] == m.label]
                lines.append(f"| {m.label} | {which} | " + " | ".join(summary_cells(rows)) + " |")
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"
