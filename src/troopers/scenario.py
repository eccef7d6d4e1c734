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
    lose = [[0, 30.0]]      # robot 0 is lost at t = 30 s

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import ndimage

from .errors import MapFormatError, ScenarioError, TroopersError, cut, cut_text
from .grid import Grid
from .maps import load_map
from .metrics import Result
from .params import parse_sensor
from .policies import load_plugin, make_policy, strategy_names
from .sim import SimConfig, Simulation
from .space.scenarios import build_space_simulation, check_space_scenario, is_space_scenario
from .team import Deployment

if TYPE_CHECKING:
    from .space.sim import SpaceSimulation

__all__ = ["Scenario", "DEFAULT_SCENARIO", "SCENARIOS_DIR", "builtin_scenarios", "load_scenario", "parse_scenario",
           "read_toml", "build_simulation", "run_scenario", "auto_start", "scenario_to_dict", "scenario_from_dict", "read_manifest",
           "run_manifest"]


@dataclass(frozen=True)
class Scenario:
    """A complete description of one run (see the module docstring for the file format).

    ``starts`` empty means: deploy around the most open point of the map's largest free region.
    """

    map: str = "paper-fig3"
    map_resolution: float | None = None
    robots: int = 3
    starts: tuple[tuple[float, float], ...] = ((1.0, 1.0),)
    spread: float = 1.0
    sensor_range: float = SimConfig.sensor_range
    strategy: str = "leader"
    params: tuple[tuple[str, Any], ...] = ()
    seed: int = 0
    dt: float = SimConfig.dt
    t_max: float = SimConfig.t_max
    v_max: float = SimConfig.v_max
    stall_time: float = SimConfig.stall_time
    stall_distance: float = SimConfig.stall_distance
    comm_range: float = SimConfig.comm_range
    losses: tuple[tuple[int, float], ...] = ()
    link_loss: float = SimConfig.link_loss
    walls_block_links: bool = SimConfig.walls_block_links
    sensor: str = "omni"
    kinematics: str = SimConfig.kinematics
    turn_rate: float = SimConfig.turn_rate
    plugins: tuple[str, ...] = ()
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else ""
        if not isinstance(self.plugins, tuple) or not all(isinstance(p, str) for p in self.plugins):
            raise ScenarioError(f"{where}strategy.plugin = {cut(self.plugins)}: must be a file or module name, or a list of them")
        try:
            for plugin in self.plugins:
                load_plugin(plugin)
        except ScenarioError as exc:
            raise ScenarioError(f"{where}{'strategy.' if str(exc).startswith('plugin ') else ''}{exc}") from None
        if not isinstance(self.map, str) or not self.map:
            raise ScenarioError(f"{where}map.source = {cut(self.map)}: must be a map name, a file path or gen:KIND:SEED")
        if not isinstance(self.strategy, str):
            raise ScenarioError(f"{where}strategy.name = {cut(self.strategy)}: must be a strategy name")
        if not isinstance(self.starts, (tuple, list)) or not all(isinstance(p, (tuple, list)) for p in self.starts):
            raise ScenarioError(f"{where}team.starts = {cut(self.starts)}: must be a list of [x, y] points (metres)")
        if not isinstance(self.params, (tuple, list)) or not all(
                isinstance(p, (tuple, list)) and len(p) == 2 and isinstance(p[0], str) for p in self.params):
            raise ScenarioError(f"{where}strategy parameters = {cut(self.params)}: must be (name, value) pairs")
        if self.map_resolution is not None and (not isinstance(self.map_resolution, (int, float))
                                                or isinstance(self.map_resolution, bool)
                                                or not math.isfinite(self.map_resolution)):
            raise ScenarioError(f"{where}map.resolution = {cut(self.map_resolution)}: must be a number > 0 (metres per cell)")
        if not isinstance(self.robots, int) or isinstance(self.robots, bool) or self.robots < 1:
            raise ScenarioError(f"{where}team.robots = {cut(self.robots)}: must be an integer >= 1")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ScenarioError(f"{where}seed = {cut(self.seed)}: must be an integer >= 0")
        if self.strategy not in strategy_names():
            raise ScenarioError(
                f"{where}strategy.name = {cut(self.strategy)}: unknown; choose one of {', '.join(strategy_names())}"
            )
        if self.starts and len(self.starts) not in (1, self.robots):
            raise ScenarioError(
                f"{where}team.starts has {len(self.starts)} points for {self.robots} robots: "
                "give one point (the team deploys around it) or one per robot"
            )
        if self.is_3d:
            check_space_scenario(self, where)
        for p in () if self.is_3d else self.starts:
            if len(p) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in p):
                raise ScenarioError(f"{where}team.start = {cut(list(p))}: must be two numbers [x, y] (metres)")
        if self.map_resolution is not None and not self.map_resolution > 0:
            raise ScenarioError(f"{where}map.resolution = {cut(self.map_resolution)}: must be > 0 (metres per cell)")
        if not (isinstance(self.spread, (int, float)) and self.spread > 0):
            raise ScenarioError(f"{where}team.spread = {cut(self.spread)}: must be > 0 (metres)")
        try:
            self.sim_config()
        except ScenarioError as exc:
            key = str(exc).split(" ", 1)[0]
            prefix = "team." if key in _TEAM else ""
            raise ScenarioError(f"{where}{prefix}{exc}") from None

    @property
    def is_3d(self) -> bool:
        """Whether the map names a voxel scene: a MAV run (:mod:`troopers.space.scenarios`)."""
        return is_space_scenario(self)

    def sim_config(self) -> SimConfig:
        fov = parse_sensor(self.sensor, vertical=True)[0] if self.is_3d else parse_sensor(self.sensor)
        return SimConfig(sensor_range=self.sensor_range, dt=self.dt, t_max=self.t_max, v_max=self.v_max,
                         stall_time=self.stall_time, stall_distance=self.stall_distance,
                         comm_range=self.comm_range, losses=self.losses, link_loss=self.link_loss,
                         walls_block_links=self.walls_block_links, sensor_fov=fov,
                         kinematics=self.kinematics, turn_rate=self.turn_rate)

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with ``changes`` applied (and validated); None values are ignored."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})


DEFAULT_SCENARIO = Scenario()

_TOP = {"seed", "dt", "t_max", "stall_time", "stall_distance", "map", "team", "strategy", "faults"}
_FAULTS = {"lose"}
_MAP = {"source", "resolution"}
_TEAM = {"robots", "start", "starts", "spread", "sensor_range", "v_max", "comm_range", "link_loss",
         "walls_block_links", "sensor", "kinematics", "turn_rate"}


def _table(data: dict, key: str, allowed: set[str], where: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: {key} must be a table ([{key}]), got {cut(value)}")
    for k in value:
        if k not in allowed:
            raise ScenarioError(f"{where}: unknown key {key}.{k}; allowed: {', '.join(sorted(allowed))}")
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
    """Validate the table of a scenario file (map paths are relative to ``base_dir``)."""
    for k in data:
        if k not in _TOP:
            raise ScenarioError(f"{where}: unknown key {k}; allowed: {', '.join(sorted(_TOP))}")
    m = _table(data, "map", _MAP, where)
    team = _table(data, "team", _TEAM, where)
    faults = _table(data, "faults", _FAULTS, where)
    strat = data.get("strategy", {})
    if not isinstance(strat, dict):
        raise ScenarioError(f"{where}: strategy must be a table ([strategy]), got {cut(strat)}")
    kw: dict[str, Any] = {k: data[k] for k in ("seed", "dt", "t_max", "stall_time", "stall_distance") if k in data}
    if "source" in m:
        src = m["source"]
        if not isinstance(src, str):
            raise ScenarioError(f"{where}: map.source = {cut(src)}: must be a string")
        kw["map"] = resolve_map_source(src, base_dir)
    if "resolution" in m:
        kw["map_resolution"] = m["resolution"]
    if "start" in team and "starts" in team:
        raise ScenarioError(f"{where}: give team.start or team.starts, not both")
    if "start" in team:
        start = team["start"]
        if not isinstance(start, list) or len(start) != 2:
            raise ScenarioError(f"{where}: team.start = {cut(start)}: must be one point [x, y] (metres)")
        kw["starts"] = (tuple(start),)
    if "starts" in team:
        starts = team["starts"]
        if not isinstance(starts, list) or not all(isinstance(p, list) for p in starts):
            raise ScenarioError(f"{where}: team.starts = {cut(starts)}: must be a list of points [[x, y], ...] (metres)")
        kw["starts"] = tuple(tuple(p) for p in starts)
    for k in ("robots", "spread", "sensor_range", "v_max", "comm_range", "link_loss", "walls_block_links", "sensor",
              "kinematics", "turn_rate"):
        if k in team:
            kw[k] = team[k]
    if "lose" in faults:
        lose = faults["lose"]
        if not isinstance(lose, list) or not all(isinstance(p, list) and len(p) == 2 for p in lose):
            raise ScenarioError(f"{where}: faults.lose = {cut(lose)}: must be a list of [robot, t] pairs")
        kw["losses"] = tuple((p[0], p[1]) for p in lose)
    params = dict(strat)
    if "name" in params:
        kw["strategy"] = params.pop("name")
    if "plugin" in params:
        plugin = params.pop("plugin")
        plugins = plugin if isinstance(plugin, list) else [plugin]
        kw["plugins"] = tuple(resolve_map_source(p, base_dir) if isinstance(p, str) else p for p in plugins)
    kw["params"] = tuple(sorted(params.items()))
    try:
        scenario = Scenario(source=where, **kw)
    except TypeError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    if not scenario.is_3d:  # (a 3-D scenario's strategy was checked as it was built)
        make_policy(scenario.strategy, **dict(scenario.params))  # reject unknown strategy parameters now
    return scenario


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
    for plugin in scenario.plugins:  # in a worker process, a scenario arrives without its plugins loaded
        load_plugin(plugin)
    if scenario.is_3d:
        return build_space_simulation(scenario)
    try:
        grid = load_map(scenario.map, resolution=scenario.map_resolution)
    except MapFormatError as exc:
        if scenario.source is None:
            raise
        raise MapFormatError(f"{scenario.source}: map.source: {exc}") from None
    starts = scenario.starts or (auto_start(grid),)
    deployment = Deployment(points=starts, robots=scenario.robots, spread=scenario.spread)
    policy = make_policy(scenario.strategy, **dict(scenario.params))
    sim = Simulation(grid, deployment, policy, scenario.sim_config())
    sim.scenario = scenario
    return sim


def run_scenario(scenario: Scenario) -> Result:
    """Build and run ``scenario`` with its seed."""
    return build_simulation(scenario).run(seed=scenario.seed)


def run_manifest(scenario: Scenario) -> dict[str, Any]:
    """What it takes to reproduce a run of ``scenario`` (``manifest.json``): the resolved
    scenario, its seed, the software versions and the command line."""
    import platform
    import sys
    from importlib import metadata

    versions = {}
    for pkg in ("troopers", "numpy", "numba", "scipy", "pyyaml", "pillow", "typer", "rich", "matplotlib"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {"scenario": scenario_to_dict(scenario), "seed": scenario.seed, "python": platform.python_version(),
            "platform": platform.platform(), "versions": versions, "command": sys.argv}


_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as JSON values: tuples as lists, infinities as ``"inf"``, a map file as an
    absolute path (so that the record still works from another folder).
    :func:`scenario_from_dict` reads it back.

    >>> d = scenario_to_dict(Scenario(map="cup", comm_range=float("inf"), losses=((1, 20.0),)))
    >>> d["map"], d["comm_range"], d["losses"]
    ('cup', 'inf', [[1, 20.0]])
    >>> scenario_from_dict(d, "example") == Scenario(map="cup", losses=((1, 20.0),))
    True
    """
    def plain(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        return v

    data = {f.name: plain(getattr(scenario, f.name)) for f in dataclasses.fields(scenario)}
    path = Path(scenario.map)
    if path.suffix and path.is_file():
        data["map"] = str(path.resolve())
    data["plugins"] = [str(Path(p).resolve()) if Path(p).is_file() else p for p in scenario.plugins]
    return data


def scenario_from_dict(data: Any, where: str) -> Scenario:
    """The :class:`Scenario` of :func:`scenario_to_dict`'s output, validated; errors name ``where``."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: the scenario must be a JSON object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(Scenario)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ScenarioError(f"{where}: unknown scenario key {unknown[0]}; allowed: {', '.join(sorted(names))}")

    def value(v: Any) -> Any:
        if isinstance(v, str) and v in _NONFINITE:
            return _NONFINITE[v]
        if isinstance(v, list):
            return tuple(value(x) for x in v)
        return v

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
