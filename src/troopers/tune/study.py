"""The study file of ``troopers tune``: its keys, parameter ranges and train / test sets, validated."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ScenarioError, TroopersError, cut, cut_text
from ..experiments import Trial, check_trial_count, flatten_table, trial_scenario, trial_seeds
from ..scenario import Scenario, read_toml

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

    def points(self) -> float:
        """How many values the parameter can take (``inf`` for a float range without a step)."""
        if self.kind == "fixed":
            return 1
        if self.kind == "categorical":
            return len(self.choices)
        step = self.step or (1 if self.kind == "int" else None)
        if step is None:
            return math.inf
        return math.floor((self.high - self.low) / step + 1e-9) + 1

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
    named: bool = field(default=True, compare=False)  # False: the name is the study file's stem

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
        return trial_scenario({**params, **changes}, self.fixed, self.bases, self.top_scenario, self.source,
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

    fixed = flatten_table(data.get("set", {}))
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
    _check_something_to_tune(params, "params" in data, where)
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
                  sampler_startup=sampler_startup, named="name" in data)
    base = study.scenario({}, None)  # the base scenario with [set]: checks [set]
    study = _with_strategy(study, base.strategy)
    _check_ranges(study)
    for which, key in ((train, "train"), (test, "test")):
        if which is None:
            continue
        for i, m in enumerate(which.maps):
            sc = study.scenario({}, m)
            try:
                sc.load_world()
            except TroopersError as exc:
                raise ScenarioError(f"{where}: {key}.maps[{i}] = {m.source!r}: {_strip(str(exc), where)}") from None
    return study


_WHAT_TO_TUNE = ("give at least one range (k_att = {low = 0.2, high = 5.0}) or a list of two or more "
                 "choices (single_leader = [true, false])")


def _check_something_to_tune(params: tuple[Param, ...], has_table: bool, where: str) -> None:
    """Refuse a study whose trials would all be the same: no [params], or nothing in it that varies."""
    if not has_table:
        raise ScenarioError(f"{where}: no [params] table: nothing to tune; {_WHAT_TO_TUNE}")
    if not params:
        raise ScenarioError(f"{where}: [params] is empty: nothing to tune; {_WHAT_TO_TUNE}")
    if math.prod(p.points() for p in params) <= 1:
        names = ", ".join(p.name for p in params)
        raise ScenarioError(f"{where}: [params] gives one value only ({cut_text(names, 80)}): every trial would be "
                            f"the same; {_WHAT_TO_TUNE}")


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


