"""Scenario files (TOML), validated into a frozen dataclass, and building a run from them.

A scenario names the map, the team, the strategy and the simulator settings::

    seed = 0
    dt = 0.1            # s
    t_max = 600.0       # s

    [map]
    source = "paper-fig3"   # built-in name, a ROS YAML / image path (relative to this file),
                            # or "gen:KIND:SEED"
    # resolution = 0.05     # m/cell, plain images only

    [team]
    robots = 3
    start = [1.0, 1.0]      # m; the team deploys around it (within `spread`), or
    # starts = [[1.0, 1.0], [1.5, 1.0], [1.0, 1.5]]   # one point per robot
    spread = 1.0            # m
    sensor_range = 2.0      # m
    # sensor = "cone:90"    # omni (the paper's, the default) or cone:DEGREES about the heading
    # kinematics = "unicycle"   # holonomic (the paper's, the default) or unicycle
    # turn_rate = 90.0      # degrees/s

    [strategy]
    name = "leader"         # leader, field, nearest, utility, random, or a registered one
    r_lead = 6.0            # any parameter of the strategy (see docs/parameters.md)
    # plugin = "my_strategy.py"   # a file (relative to this one) or module that registers strategies

    [faults]
    losses = [[0, 30.0]]    # robot 0 is lost at t = 30 s

Top-level ``stall_time`` [s] and ``stall_distance`` [m], and ``team.v_max`` [m/s] and
``team.comm_range`` [m], ``team.link_loss`` (probability per link and step) and
``team.walls_block_links`` (true: no radio through walls), ``team.sensor``, ``team.kinematics`` and
``team.turn_rate`` set the simulator (:class:`~troopers.sim.SimConfig`).
Every key is checked; an unknown key is an error, never ignored. Errors name the file, the key
path, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import field, make_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
from scipy import ndimage

from .errors import MapFormatError, ScenarioError, TroopersError, cut, cut_text
from .grid import Grid
from .manifest import run_manifest, scenario_to_dict
from .maps import load_map
from .metrics import Result
from .params import SimConfig, parse_sensor
from .policies import load_plugin, make_policy, strategy_names
from .scene_names import is_scene_spec
from .schema import BY_NAME, SENSOR_RANGE_3D, SETTINGS, SIM_SETTINGS, TABLES, check_value, toml_value
from .sim import Simulation
from .team import Deployment

if TYPE_CHECKING:
    from .space.sim import SpaceSimulation
    from .space.world import VoxelWorld

__all__ = ["Scenario", "DEFAULT_SCENARIO", "SCENARIOS_DIR", "builtin_scenarios", "load_scenario", "parse_scenario", "scenario_toml",
           "overrides_of_paths",
           "read_toml", "build_simulation", "run_scenario", "auto_start", "scenario_to_dict", "scenario_from_dict", "read_manifest",
           "run_manifest"]


class _ScenarioRules:
    """The checks and rules of :class:`Scenario` beyond each setting's own declaration."""

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else ""
        if self.sensor_range is None:  # not given: the dimension's default (2 m, or 10 m in a 3-D scene)
            object.__setattr__(self, "sensor_range", SENSOR_RANGE_3D if self.is_3d else BY_NAME["sensor_range"].default)
        for s in SETTINGS:
            object.__setattr__(self, s.name, check_value(s, getattr(self, s.name), where))
        if not isinstance(self.params, (tuple, list)) or not all(
                isinstance(p, (tuple, list)) and len(p) == 2 and isinstance(p[0], str) for p in self.params):
            raise ScenarioError(f"{where}strategy parameters = {cut(self.params)}: must be (name, value) pairs")
        object.__setattr__(self, "params", tuple(sorted((str(k), v) for k, v in self.params)))
        if not self.plugins and self.strategy not in strategy_names():  # a plugin's strategy: checked once it loads
            raise ScenarioError(
                f"{where}strategy.name = {cut(self.strategy)}: unknown; choose one of {', '.join(strategy_names())}")
        if self.starts and len(self.starts) not in (1, self.robots):
            raise ScenarioError(
                f"{where}team.starts has {len(self.starts)} points for {self.robots} robots: "
                "give one point (the team deploys around it) or one per robot"
            )
        if self.is_3d:
            from .space.scenarios import check_space_scenario

            check_space_scenario(self, where)
        for p in () if self.is_3d else self.starts:
            if len(p) != 2:
                raise ScenarioError(f"{where}team.start = {cut(list(p))}: must be two numbers [x, y] (metres)")
        try:
            if not self.is_3d:
                parse_sensor(self.sensor)
            self.sim_config()
        except ScenarioError as exc:
            raise ScenarioError(f"{where}{'team.' if str(exc).startswith('sensor ') else ''}{exc}") from None

    @property
    def is_3d(self) -> bool:
        """Whether the map names a voxel scene: a MAV run (:mod:`troopers.space.scenarios`)."""
        return isinstance(self.map, str) and is_scene_spec(self.map)

    def load_world(self) -> "Grid | VoxelWorld":
        """The scenario's world: its planar :class:`~troopers.grid.Grid`, or the
        :class:`~troopers.space.world.VoxelWorld` of a 3-D scene. A map that cannot be read
        raises :class:`~troopers.errors.MapFormatError` naming the file's ``map.source``."""
        try:
            if not self.is_3d:
                return load_map(self.map, resolution=self.resolution)
            if self.resolution is not None:
                raise MapFormatError(f"{cut(self.map)}: a resolution applies to plain images only; a 3-D "
                                     "scene gives its own (leave --resolution / map.resolution out)")
            from .space.voxel_file import load_scene

            return load_scene(self.map)
        except MapFormatError as exc:
            if self.source is None:
                raise
            raise MapFormatError(f"{self.source}: map.source: {exc}") from None

    def sim_config(self) -> SimConfig:
        """The simulator's settings of this scenario."""
        return SimConfig(**{s.name: getattr(self, s.name) for s in SIM_SETTINGS})

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with ``changes`` (fields) applied as given, and validated; for the rules of a
        user's changes (a new map, a new strategy) use :meth:`with_overrides`."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def with_overrides(self, changes: Mapping[str, Any]) -> "Scenario":
        """This scenario with ``changes``: settings by name (:data:`troopers.schema.SETTINGS`)
        and parameters of the strategy, validated. The one rule of every override (the Python
        API, the command line, the RL environment, sweeps and tuning):

        * a new map drops the start points (the team deploys at the new map's most open point)
          unless ``starts`` is given;
        * a new strategy drops the old one's parameters unless they are given again;
        * a map of the other dimension (a 3-D scene for a planar scenario, or back) takes that
          dimension's sensor range unless ``sensor_range`` is given;
        * any other key is a parameter of the strategy; one it does not take is an error.

        >>> sc = Scenario().with_overrides({"map": "open", "robots": 2, "k_att": 2.0})
        >>> sc.starts, sc.robots, sc.params
        ((), 2, (('k_att', 2.0),))
        >>> Scenario(strategy="leader", params=(("r_lead", 5.0),)).with_overrides({"strategy": "nearest"}).params
        ()
        """
        settings = {k: v for k, v in changes.items() if k in BY_NAME}
        params = {k: v for k, v in changes.items() if k not in BY_NAME}
        if "map" in settings and settings["map"] != self.map:
            settings.setdefault("starts", ())
        new = dataclasses.replace(self, **settings)  # type: ignore[type-var]
        if new.strategy != self.strategy:
            new = dataclasses.replace(new, params=())  # type: ignore[type-var]
        if new.is_3d != self.is_3d and "sensor_range" not in settings:
            new = dataclasses.replace(new, sensor_range=None)  # type: ignore[type-var]  # (the new dimension's)
        if params:
            new = dataclasses.replace(new, params=tuple({**dict(new.params), **params}.items()))  # type: ignore[type-var]
        new.check_strategy()
        return new

    def load_plugins(self) -> None:
        """Import the scenario's plugins (files or modules that register strategies); errors
        name the file and the key. Only building a simulation needs them: reading a scenario
        or a manifest runs no plugin code."""
        where = f"{self.source}: " if self.source else ""
        try:
            for plugin in self.plugins:
                load_plugin(plugin)
        except ScenarioError as exc:
            raise ScenarioError(f"{where}{'strategy.' if str(exc).startswith('plugin ') else ''}{exc}") from None

    def check_strategy(self) -> None:
        """Build the strategy once, so that an unknown strategy parameter or value is an error
        now (a plugin's strategy: loading its plugins first)."""
        where = f"{self.source}: " if self.source else ""
        self.load_plugins()
        if self.strategy not in strategy_names():
            raise ScenarioError(
                f"{where}strategy.name = {cut(self.strategy)}: unknown; choose one of {', '.join(strategy_names())}")
        try:
            make_policy(self.strategy, 3 if self.is_3d else 2, **dict(self.params))
        except ScenarioError as exc:
            raise ScenarioError(f"{where}{exc}") from None


#: A complete description of one run: the settings of :data:`troopers.schema.SETTINGS` (the
#: scenario file's format: the module docstring), the strategy's parameters ``params`` as
#: ``(name, value)`` pairs, and ``source``, the file it was read from (not compared).
#: ``starts`` empty means: deploy around the most open point of the map's largest free region.
Scenario = make_dataclass(
    "Scenario", [(s.name, Any, field(default=None if s.name == "sensor_range" else s.default)) for s in SETTINGS]
    + [("params", Any, field(default=())), ("source", Any, field(default=None, compare=False))],
    bases=(_ScenarioRules,), frozen=True,
    namespace={"__module__": __name__, "__doc__": "A complete description of one run (the settings of "
               ":data:`troopers.schema.SETTINGS`, the strategy's ``params`` and the ``source`` file)."})

DEFAULT_SCENARIO = Scenario()


def _table(data: dict, key: str, where: str) -> dict:
    """The table ``key`` of a scenario file, its keys checked against :data:`~troopers.schema.TABLES`."""
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: {key} must be a table ([{key}]), got {cut(value)}")
    if key != "strategy":  # (the rest of [strategy] is the strategy's parameters)
        for k in value:
            if k not in TABLES[key]:
                raise ScenarioError(f"{where}: unknown key {key}.{k}; allowed: {', '.join(sorted(TABLES[key]))}")
    return value


def _read_text(path: str | Path, what: str, missing: str = "") -> str:
    """The text of the ``what`` file ``path``; raises :class:`ScenarioError` naming the problem."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: {what} file not found{missing}") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a folder, not a {what} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read {what} file ({exc})") from None


#: The deepest nesting of tables and lists a scenario, sweep, study or manifest may have (theirs is 4).
MAX_NESTING = 32


def check_nesting(document: Any, where: str) -> Any:
    """``document`` (tables and lists of a parsed file), unless it nests deeper than
    :data:`MAX_NESTING`: then a :class:`ScenarioError`, before any recursive code reads it."""
    level = [document] if isinstance(document, (dict, list)) else []
    for _ in range(MAX_NESTING + 1):
        level = [v for item in level for v in (item.values() if isinstance(item, dict) else item)
                 if isinstance(v, (dict, list))]
        if not level:
            return document
    raise ScenarioError(f"{where}: tables or lists nested more than {MAX_NESTING} levels deep; "
                        "not a file troopers reads")


def read_toml(path: str | Path, what: str = "scenario") -> dict:
    """The table of a TOML file; raises :class:`ScenarioError` naming the file and the problem."""
    text = _read_text(path, what)
    try:
        return check_nesting(tomllib.loads(text), str(path))
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ScenarioError(f"{path}: not valid TOML ({cut_text(str(exc) or 'nested too deep', 200)})") from None


def resolve_map_source(source: Any, base_dir: Path | None) -> Any:
    """A file path (a map, a plugin) relative to the file that names it, when that file exists;
    other values are returned as given."""
    if base_dir is not None and isinstance(source, str):
        candidate = base_dir / source
        if candidate.suffix and candidate.exists():
            return str(candidate)
    return source


#: The ready scenario files shipped with the package (``scenarios/`` in the source tree).
SCENARIOS_DIR = Path(__file__).parent / "scenarios"


def builtin_scenarios() -> dict[str, Path]:
    """Name -> file of the ready scenarios (``default``, ``paper-fig2``, ...).

    >>> sorted(builtin_scenarios())[:2]
    ['default', 'paper-fig2']
    """
    return {p.stem: p for p in sorted(SCENARIOS_DIR.glob("*.toml"))}


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file, or a ready scenario by name (:func:`builtin_scenarios`);
    raises :class:`ScenarioError` naming the problem."""
    path = Path(path)
    if not path.exists() and not path.suffix:
        ready = builtin_scenarios()
        if str(path) not in ready:
            raise ScenarioError(f"{path}: no such scenario file, nor a ready scenario ({', '.join(ready)})")
        path = ready[str(path)]
    return parse_scenario(read_toml(path), where=str(path), base_dir=path.parent)


def parse_scenario(data: dict, where: str, base_dir: Path | None = None) -> Scenario:
    """Validate the table of a scenario file (map and plugin paths are relative to ``base_dir``);
    :func:`scenario_toml` writes one back."""
    tables = [t for t in TABLES if t]
    for k in data:
        if k not in TABLES[""] and k not in tables:
            raise ScenarioError(f"{where}: unknown key {k}; allowed: {', '.join(sorted([*TABLES[''], *tables]))}")
    sections = {"": data, **{t: _table(data, t, where) for t in tables}}
    team = sections["team"]
    if "start" in team and "starts" in team:
        raise ScenarioError(f"{where}: give team.start or team.starts, not both")
    if "start" in team:
        start = team["start"]
        if not isinstance(start, list) or len(start) not in (2, 3):
            raise ScenarioError(f"{where}: team.start = {cut(start)}: must be one point [x, y] (metres)")
        sections["team"] = {**team, "starts": [start]}
    kw: dict[str, Any] = {s.name: sections[s.table][s.key] for s in SETTINGS if s.key in sections[s.table]}
    if "map" in kw:
        kw["map"] = resolve_map_source(kw["map"], base_dir)
    if "plugins" in kw:
        plugins = kw["plugins"] if isinstance(kw["plugins"], list) else [kw["plugins"]]
        kw["plugins"] = tuple(resolve_map_source(p, base_dir) for p in plugins)
    names = {s.key for s in SETTINGS if s.table == "strategy"}
    kw["params"] = tuple(sorted((k, v) for k, v in sections["strategy"].items() if k not in names))
    scenario = Scenario(source=where, **kw)
    scenario.check_strategy()  # unknown strategy parameters now, not at the first step
    return scenario


def overrides_of_paths(changes: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Changes given by their paths in a scenario file (``team.robots``, ``team.start``,
    ``strategy.k_att``: a sweep's keys) as :meth:`Scenario.with_overrides` takes them, by name."""
    by_path = {s.path: s.name for s in SETTINGS}
    out: dict[str, Any] = {}
    for path, value in changes.items():
        if path in by_path:
            out[by_path[path]] = value
        elif path == "team.start":
            out["starts"] = [value]
        elif path.startswith("strategy.") and path.count(".") == 1:
            out[path.partition(".")[2]] = value  # a parameter of the strategy
        else:
            known = sorted([*by_path, "team.start", "strategy.<parameter>"])
            raise ScenarioError(f"{where}: unknown key {path}; allowed: {', '.join(known)}")
    return out


def scenario_toml(scenario: Scenario, header: Sequence[str] = ()) -> str:
    """The scenario file of ``scenario`` (every setting, the strategy's parameters), which
    :func:`parse_scenario` reads back equal; ``header`` lines go first as comments."""
    lines = [f"# {h}" for h in header]
    tables: dict[str, list[str]] = {}
    for s in SETTINGS:
        value = getattr(scenario, s.name)
        if value is None:
            continue  # the map file's resolution
        if s.name == "map":
            path = Path(value)
            value = str(path.resolve()) if path.suffix and path.is_file() else value
        if s.name == "plugins":
            value = [str(Path(p).resolve()) if Path(p).is_file() else p for p in value]
        tables.setdefault(s.table, []).append(f"{s.key} = {toml_value(value)}")
    tables.setdefault("strategy", []).extend(f"{k} = {toml_value(v)}" for k, v in scenario.params)
    lines += tables.pop("", [])
    for table, rows in tables.items():
        lines += ["", f"[{table}]", *rows]
    return "\n".join(lines) + "\n"


def auto_start(grid: Grid) -> tuple[float, float]:
    """The most open point (farthest from any obstacle) of the largest 4-connected free region."""
    labels, n = ndimage.label(grid.free)
    if n == 0:
        raise TroopersError(f"map '{grid.name}' has no free cell")
    sizes = np.bincount(labels.ravel())[1:]
    region = labels == 1 + int(np.argmax(sizes))
    clearance = ndimage.distance_transform_edt(region)
    r, c = np.unravel_index(int(np.argmax(clearance)), region.shape)
    return grid.cell_center(int(r), int(c))


def build_simulation(scenario: Scenario) -> "Simulation | SpaceSimulation":
    """Load the map, build the policy and the simulator for ``scenario`` (validates everything);
    a voxel scene's: the MAV simulation (:func:`troopers.space.scenarios.build_space_simulation`)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"expected a troopers.Scenario, got {type(scenario).__name__} {cut(scenario)}; "
                            "read a scenario file with load_scenario(path)")
    scenario.check_strategy()  # loads its plugins: only now, never when a scenario is read
    world = scenario.load_world()
    if scenario.is_3d:
        from .space.scenarios import build_space_simulation

        return build_space_simulation(scenario, world)
    grid = world
    starts = scenario.starts or (auto_start(grid),)
    deployment = Deployment(points=starts, robots=scenario.robots, spread=scenario.spread)
    policy = make_policy(scenario.strategy, **dict(scenario.params))
    sim = Simulation(grid, deployment, policy, scenario.sim_config())
    sim.scenario = scenario
    return sim


def run_scenario(scenario: Scenario) -> Result:
    """Build and run ``scenario`` with its seed."""
    return build_simulation(scenario).run(seed=scenario.seed)


_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}
_RENAMED = {"map_resolution": "resolution"}  # old manifest key -> the setting's name


def scenario_from_dict(data: Any, where: str) -> Scenario:
    """The :class:`Scenario` of :func:`scenario_to_dict`'s output, validated; errors name ``where``."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: the scenario must be a JSON object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(Scenario)}
    unknown = sorted(set(data) - names - set(_RENAMED))
    if unknown:
        raise ScenarioError(f"{where}: unknown scenario key {unknown[0]}; allowed: {', '.join(sorted(names))}")

    def value(v: Any) -> Any:
        if isinstance(v, str) and v in _NONFINITE:
            return _NONFINITE[v]
        if isinstance(v, list):
            return tuple(value(x) for x in v)
        return v

    data = {_RENAMED.get(k, k): v for k, v in data.items()}  # a manifest written before a key was renamed
    kw = {k: (v if k in ("map", "strategy", "source") else value(v)) for k, v in data.items()}
    if isinstance(kw.get("plugins"), str):
        kw["plugins"] = (kw["plugins"],)
    kw["source"] = where
    try:
        return Scenario(**kw)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def read_manifest(path: str | Path) -> tuple[Scenario, dict[str, Any]]:
    """The scenario recorded in a run's ``manifest.json`` and the whole manifest."""
    where = str(path)
    text = _read_text(path, "manifest", " (a run folder written by `troopers run` has one)")
    try:
        manifest = check_nesting(json.loads(text), where)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ScenarioError(f"{where}: not valid JSON ({cut_text(str(exc) or 'nested too deep', 200)})") from None
    if not isinstance(manifest, dict) or "scenario" not in manifest:
        raise ScenarioError(f"{where}: no 'scenario' entry; not a manifest written by `troopers run`")
    return scenario_from_dict(manifest["scenario"], where), manifest
