"""The one declaration of every scenario setting: its name, where it sits in a scenario file,
its type, unit, default, allowed values, command-line flag, help and the reason for its default.

Everything else derives from :data:`SETTINGS`: the fields of :class:`~troopers.scenario.Scenario`
and of :class:`~troopers.params.SimConfig` and their checks, the scenario file's reader and its
writer (:func:`troopers.scenario.scenario_toml`, which :func:`~troopers.scenario.parse_scenario` inverts), the command line's flags and
``--set NAME=VALUE``, the tables of ``docs/parameters.md`` (:func:`markdown_table`) and the fuzz
tests. A setting has one name everywhere: the scenario's attribute, the key of a ``manifest.json``,
the leaf of its path in a file (``team.sensor_range``), its flag (``--sensor-range``) and the key
of ``--set``; the two exceptions are the keys a table is named after (``map.source`` is ``map``,
``strategy.name`` is ``strategy``). The built-in strategies' parameters (a file's ``[strategy]``
table) are declared the same way in :data:`STRATEGY_PARAMETERS`: the potential field's
(:class:`~troopers.params.FieldParams` is made from them), the leaders', the frontier targets' and
the path options'; the command line's strategy flags and their tables in ``docs/parameters.md``
come from there, and a test holds each strategy's code defaults to them.

Light to import (no numeric stack), so that the command line can show every default at once.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from .errors import ScenarioError, cut

__all__ = ["Setting", "SETTINGS", "BY_NAME", "SIM_SETTINGS", "STRATEGY_PARAMETERS", "PARAMETER_BY_NAME", "check_value",
           "parse_cli_value", "toml_value", "markdown_table", "TABLES", "page_with_table"]

KINEMATICS = ("holonomic", "unicycle")
SENSOR_RANGE_3D = 10.0  # m: the sensor range of a 3-D scene in a file, or a change to one, that gives none
RADIO_MODELS = ("disc", "multiwall")


@dataclass(frozen=True)
class Setting:
    """One scenario setting (see the module docstring).

    ``kind`` is one of ``int``, ``float``, ``bool``, ``str``, ``points`` (``[[x, y], ...]`` in
    metres), ``losses`` (``[[robot, t], ...]``) and ``names`` (a list of strings). A number lies in
    ``[low, high]``, or ``(low, high)`` where ``open_low`` / ``open_high``; ``inf`` only with
    ``inf_ok``; ``None`` only with ``none_ok``. ``sim``: the setting is one of the simulator's
    (:class:`~troopers.params.SimConfig`). ``flag``: the command line's option (None: ``--set``
    only); ``panel`` groups it in ``--help``.
    """

    name: str
    path: str
    kind: str
    default: Any
    unit: str
    help: str
    why: str
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    inf_ok: bool = False
    none_ok: bool = False
    choices: tuple[str, ...] = ()
    sim: bool = False
    flag: str | None = None
    panel: str = "Scenario"
    accepts: str = ""  # what a text setting takes, in words
    used_by: tuple[str, ...] = ()  # a strategy parameter: the built-in strategies that take it
    group: str = "settings"  # the table of docs/parameters.md it is listed in

    @property
    def table(self) -> str:
        """The scenario file's table of the setting ("" for the top level)."""
        return self.path.rpartition(".")[0]

    @property
    def key(self) -> str:
        """The setting's key inside its table."""
        return self.path.rpartition(".")[2]

    @property
    def option(self) -> str:
        """The command line's flag, or ``--set NAME=...`` for a setting without one."""
        return self.flag or f"--set {self.name}=..."

    def allowed(self, unit: bool = True) -> str:
        """What the setting takes, in words (for errors and, without the ``unit``, the docs)."""
        if self.accepts:
            return self.accepts
        if self.kind == "bool":
            return "true or false"
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.kind in ("int", "float"):
            what = "an integer" if self.kind == "int" else "a number"
            bounds = []
            if self.low is not None:
                bounds.append(f"{'>' if self.open_low else '>='} {self.low:g}")
            if self.high is not None:
                bounds.append(f"{'<' if self.open_high else '<='} {self.high:g}")
            text = f"{what} {' and '.join(bounds)}".strip()
            if self.inf_ok:
                text += " (inf: unlimited)"
            return text + (f" ({self.unit})" if unit and self.unit and self.unit != "-" else "")
        return {"points": "a list of [x, y] points (metres)", "losses": "a list of [robot, t] pairs (an index >= 0, seconds >= 0)",
                "names": "a file or module name, or a list of them", "str": "a string"}[self.kind]


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_value(s: Setting, value: Any, where: str = "") -> Any:
    """``value`` for setting ``s``, normalised (lists as tuples, ints as floats for a float
    setting), or a :class:`ScenarioError` that names the key, the value and what is allowed."""
    def bad(why: str = "") -> ScenarioError:
        return ScenarioError(f"{where}{s.path} = {cut(value)}: must be {why or s.allowed()}")

    if value is None:
        if s.none_ok:
            return None
        raise bad()
    if s.kind == "bool":
        if not isinstance(value, bool):
            raise bad()
        return value
    if s.kind in ("int", "float"):
        if not _number(value) or (s.kind == "int" and not isinstance(value, int)) or math.isnan(value):
            raise bad()
        if math.isinf(value) and not (s.inf_ok and value > 0):
            raise bad(f"finite: {s.allowed()}")
        if s.low is not None and (value <= s.low if s.open_low else value < s.low):
            raise bad()
        if s.high is not None and (value >= s.high if s.open_high else value > s.high):
            raise bad()
        return float(value) if s.kind == "float" else value
    if s.kind == "str":
        if not isinstance(value, str) or not value or (s.choices and value not in s.choices):
            raise bad()
        return value
    if s.kind == "names":
        names = (value,) if isinstance(value, str) else value
        if not isinstance(names, (list, tuple)) or not all(isinstance(p, str) and p for p in names):
            raise bad()
        return tuple(names)
    if s.kind == "points":
        if not isinstance(value, (list, tuple)) or not all(
                isinstance(p, (list, tuple)) and len(p) in (2, 3) and all(_number(v) and math.isfinite(v) for v in p)
                for p in value):
            raise bad()
        return tuple(tuple(float(v) for v in p) for p in value)
    if s.kind == "losses":
        if not isinstance(value, (list, tuple)) or not all(isinstance(p, (list, tuple)) and len(p) == 2 for p in value):
            raise bad()
        for robot, t in value:
            if not isinstance(robot, int) or isinstance(robot, bool) or robot < 0:
                raise ScenarioError(f"{where}{s.path}: robot {cut(robot)} at t = {cut(t)}: the robot must be an index >= 0")
            if not (_number(t) and math.isfinite(t) and t >= 0):
                raise ScenarioError(f"{where}{s.path}: robot {robot} at t = {cut(t)}: the time must be a number >= 0 (seconds)")
        return tuple((robot, float(t)) for robot, t in value)
    raise AssertionError(s.kind)


#: Every scenario setting, in the order of a scenario file.
SETTINGS: tuple[Setting, ...] = (
    Setting("seed", "seed", "int", 0, "-", "Random seed (deployment and strategy).",
            "any; the paper's figures are single runs", low=0, flag="--seed"),
    Setting("dt", "dt", "float", 0.1, "s", "Time step.", "at 1 m/s a step moves 2 cells of 0.05 m",
            low=0, open_low=True, sim=True, flag="--dt"),
    Setting("t_max", "t_max", "float", 600.0, "s", "Simulated time limit.", "ten minutes of mission",
            low=0, open_low=True, sim=True, flag="--t-max"),
    Setting("stall_time", "stall_time", "float", 5.0, "s", "Stall window: a robot that moved less than "
            "stall_distance in it while its map has a frontier is stalled.",
            "long enough for a robot to turn and go round a corner", low=0, open_low=True, sim=True,
            flag="--stall-time", panel="Team"),
    Setting("stall_distance", "stall_distance", "float", 0.2, "m", "Stall distance.",
            "four cells: oscillating in place counts as stalled", low=0, open_low=True, sim=True,
            flag="--stall-distance", panel="Team"),
    Setting("map", "map.source", "str", "paper-fig3", "-", "Map: a built-in name, a ROS YAML or image "
            "file (relative to the scenario file), a voxel file (.npz) or gen:KIND:SEED[:key=value...].",
            "the paper's fig. 3 scene", flag="--map",
            accepts="a map name, a map or voxel file, or gen:KIND:SEED[:key=value...] (docs/scenarios.md)"),
    Setting("resolution", "map.resolution", "float", None, "m/cell", "Metres per cell, for plain image maps.",
            "the map file's own (a ROS YAML gives it)", low=0, open_low=True, none_ok=True, flag="--resolution"),
    Setting("robots", "team.robots", "int", 3, "-", "Team size.", "the paper's figs. 3-5 teams", low=1,
            flag="--robots"),
    Setting("starts", "team.starts", "points", ((1.0, 1.0),), "m", "Start points: one (the team deploys around "
            "it, within spread) or one per robot; none: the map's most open point. In a file team.start = "
            "[x, y] gives one point.", "the paper's scenes start in a corner", flag="--start"),
    Setting("spread", "team.spread", "float", 1.0, "m", "How far from a single start point the team deploys.",
            "a tight group, as the paper's robots start", low=0, open_low=True, flag="--spread", panel="Team"),
    Setting("sensor_range", "team.sensor_range", "float", 2.0, "m", "Sensor radius.",
            "the middle of the paper's 1.5 / 2 / 2.5 m (a 3-D scene takes 10 m)",
            low=0, open_low=True, sim=True, flag="--sensor-range"),
    Setting("sensor", "team.sensor", "str", "omni", "-", "omni (all around, the paper's) or cone:DEGREES "
            "(a field of view about the heading); in a 3-D scene cone:HxV (vertical default 60).",
            "the paper's omnidirectional sensor", sim=True, flag="--sensor",
            accepts="omni or cone:DEGREES (0 < DEGREES <= 360); in a 3-D scene also cone:HxV (0 < V <= 180)"),
    Setting("kinematics", "team.kinematics", "str", "holonomic", "-", "holonomic (moves any way, the paper's) "
            "or unicycle (moves along its heading; turns at turn_rate).", "the paper's point robots",
            choices=KINEMATICS, sim=True, flag="--kinematics", panel="Team"),
    Setting("turn_rate", "team.turn_rate", "float", 90.0, "degrees/s", "Most a robot turns.",
            "the paper gives none (its robots have no heading): a quarter turn a second, a slow differential drive",
            low=0, open_low=True, inf_ok=True, sim=True, flag="--turn-rate", panel="Team"),
    Setting("v_max", "team.v_max", "float", 1.0, "m/s", "Speed cap.", "the paper's speed cap",
            low=0, open_low=True, sim=True, flag="--v-max", panel="Team"),
    Setting("comm_range", "team.comm_range", "float", math.inf, "m", "Communication range.",
            "the paper's base case: one sub-team sharing one map", low=0, open_low=True, inf_ok=True, sim=True,
            flag="--comm-range", panel="Team"),
    Setting("link_loss", "team.link_loss", "float", 0.0, "probability", "Probability that a link fails for a "
            "step (drawn with the seed).", "no loss, as in the paper", low=0, high=1, open_high=True, sim=True,
            flag="--link-loss", panel="Team"),
    Setting("walls_block_links", "team.walls_block_links", "bool", False, "-", "Radio only with a clear line "
            "of sight between two robots.", "the paper's radio passes walls", sim=True,
            flag="--walls-block-links", panel="Team"),
    Setting("radio", "team.radio", "str", "disc", "-", "Radio model: disc (a link within comm_range, the paper's) "
            "or multiwall (log-distance path loss plus a loss per wall crossed, COST 231; a link when the received "
            "power reaches radio_sensitivity).", "the paper's radio: range alone decides",
            choices=RADIO_MODELS, sim=True, flag="--radio", panel="Team"),
    Setting("radio_tx_power", "team.radio_tx_power", "float", 0.0, "dBm", "Transmit power (multiwall).",
            "1 mW, an IEEE 802.15.4 / low-power 2.4 GHz radio", low=-40, high=40, sim=True, panel="Team"),
    Setting("radio_sensitivity", "team.radio_sensitivity", "float", -90.0, "dBm", "Weakest received power a "
            "link works at (multiwall).", "a typical 2.4 GHz low-power receiver (-90 to -100 dBm)", low=-140, high=0,
            sim=True, panel="Team"),
    Setting("radio_ref_loss", "team.radio_ref_loss", "float", 40.0, "dB", "Path loss at 1 m (multiwall).",
            "free space at 1 m and 2.4 GHz: 20 log10(4 pi / 0.125 m) = 40 dB", low=0, high=120, sim=True,
            panel="Team"),
    Setting("radio_exponent", "team.radio_exponent", "float", 2.0, "-", "Path-loss exponent beyond 1 m "
            "(multiwall).", "free-space spreading: the multi-wall model counts the walls apart", low=1, high=6,
            sim=True, panel="Team"),
    Setting("radio_wall_loss", "team.radio_wall_loss", "float", 3.4, "dB", "Loss per wall crossed (multiwall).",
            "COST 231's light internal wall at 2.4 GHz (a heavy one: 6.9 dB)", low=0, high=60, sim=True,
            panel="Team"),
    Setting("radio_shadowing", "team.radio_shadowing", "float", 0.0, "dB", "Standard deviation of log-normal "
            "shadowing, drawn once per pair of robots from the seed (multiwall).", "none: the mean loss",
            low=0, high=30, sim=True, panel="Team"),
    Setting("link_rate", "team.link_rate", "float", math.inf, "bytes/s", "What a radio link carries: with a "
            "finite rate (or a latency) each robot keeps its own map and sends its teammates the cells it learned, "
            "hop by hop (docs/communication.md).", "unlimited: a sub-team's maps merge at once, as the paper's do",
            low=0, open_low=True, inf_ok=True, sim=True, flag="--link-rate", panel="Team"),
    Setting("link_latency", "team.link_latency", "float", 0.0, "s", "Time from sending a map message to its "
            "arrival.", "none, as in the paper", low=0, high=3600, sim=True, flag="--link-latency", panel="Team"),
    Setting("losses", "faults.losses", "losses", (), "-, s", "Faults: robot ROBOT stops, stops sensing and goes "
            "silent at T seconds (ROBOT@T on the command line, repeatable).", "none", sim=True,
            flag="--losses", panel="Team"),
    Setting("strategy", "strategy.name", "str", "leader", "-", "Strategy: leader (the paper's), field, nearest, "
            "utility, random, or one a plugin registers.", "the paper's method", flag="--strategy",
            accepts="the name of a registered strategy (docs/strategies.md)"),
    Setting("plugins", "strategy.plugin", "names", (), "-", "Python files (relative to the scenario file) or "
            "modules that register strategies (docs/strategies.md).", "none", flag="--plugin"),
)

_FIELD = ("leader", "field", "troopers")
_LEAD = ("leader", "troopers")
_PLANNED = ("leader", "nearest", "utility", "random", "troopers")


def _p(name: str, kind: str, default: Any, unit: str, help: str, why: str, group: str, used_by: tuple[str, ...],
       **kw: Any) -> Setting:
    return Setting(name, f"strategy.{name}", kind, default, unit, help, why, group=group, used_by=used_by, **kw)


#: The built-in strategies' parameters (a scenario's ``[strategy]`` table, ``--set NAME=VALUE``,
#: ``make_policy(name, **params)``); each strategy checks its own, and a test holds their
#: defaults to these. Forces are accelerations of a unit mass (eqs. 2, 6, 7 of the paper).
STRATEGY_PARAMETERS: tuple[Setting, ...] = (
    _p("k_att", "float", 1.0, "1/(m^2 s^2)", "Attraction gain k_att (eq. 6).",
       "`F_att = k_att (q_goal - q) rho^2`: a frontier 1 m away pulls with 1 m/s^2", "field", _FIELD, low=0,
       flag="--k-att", panel="Potential field"),
    _p("k_rep_rob", "float", 1.0, "m^3/s^2", "Robot repulsion gain (eq. 2).",
       "robot repulsion balances attraction at about half of `rho0_rob`", "field", _FIELD, low=0,
       flag="--k-rep-rob", panel="Potential field"),
    _p("rho0_rob", "float", 1.5, "m", "Robot repulsion range.", "spreads a team whose sensors see 1.5 - 2.5 m",
       "field", _FIELD, low=0, open_low=True, flag="--rho0-rob", panel="Potential field"),
    _p("k_rep_obs", "float", 0.3, "m^3/s^2", "Obstacle repulsion gain (eq. 2).",
       "keeps troopers off walls without closing 0.8 m doors", "field", _FIELD, low=0, flag="--k-rep-obs",
       panel="Potential field"),
    _p("rho0_obs", "float", 0.4, "m", "Obstacle repulsion range.", "well below `rho0_rob`, the paper's condition (4)",
       "field", _FIELD, low=0, open_low=True, flag="--rho0-obs", panel="Potential field"),
    _p("nu", "float", 2.0, "1/s", "Viscous coefficient (eq. 7).", "damps oscillations within about a second",
       "field", _FIELD, low=0, flag="--nu", panel="Potential field"),
    _p("f_max", "float", 100.0, "m/s^2", "Cap on each repulsive term.", "the guard of the singularity at `rho -> 0`",
       "field", _FIELD, low=0, open_low=True),
    _p("f_att_max", "float", 10.0, "m/s^2", "Cap on the attraction.",
       "any force above `nu v_max` = 2 already saturates the speed, and a bounded pull lets the obstacle repulsion "
       "win about 0.2 m from a wall however far the frontier is; `inf`: eq. (6) uncapped, as in the paper",
       "field", _FIELD, low=0, open_low=True, inf_ok=True),
    _p("sensed_robots_only", "bool", False, "-", "Repel only the robots the trooper's sensor sees.",
       "off: every robot within `rho0_rob` repels, through walls too; on: only those within `sensor_range` in line "
       "of sight, as the paper's sensor measures robot distances", "field", _FIELD),
    _p("damping_as_printed", "bool", False, "-", "Eq. (7) with its printed sign.",
       "off: the viscous term `-nu v` the text describes; on: `dv/dt = F + nu v` as printed (an anti-damping)",
       "field", _FIELD),
    _p("guarded_move", "bool", True, "-", "Stop a trooper's step 2 cm short of a cell its map does not know free.",
       "a low-level controller's guard; off: only the ground truth clips the move, and each touch of a wall counts "
       "in `wall_contacts`", "field", _FIELD),
    _p("r_lead", "float", 6.0, "m", "Leader detection radius.",
       "well above `rho0_rob` (condition (8)); within a 10 m scene, so a spread-out team forms sub-teams "
       "(`troopers`: 3 m, twice `rho0_rob`)", "leaders", _LEAD, low=0, open_low=True, flag="--r-lead",
       panel="Leaders"),
    _p("single_leader", "bool", False, "-", "One leader only (robot 0, or its successor once lost), no local leaders.",
       "the paper's local leaders (section III-C)", "leaders", _LEAD, flag="--single-leader", panel="Leaders"),
    _p("always_closest", "bool", False, "-", "Re-select every leader's closest frontier at every step.",
       "off: a leader keeps its target until it stops being a frontier or its path ends; on: the paper's words "
       "taken literally", "leaders", _LEAD),
    _p("detection", "str", "sub-team", "-", "How a robot detects a leader within `r_lead`.",
       "through its sub-team (`sub-team`), or by distance alone (`range`); the two agree unless walls or link "
       "losses cut links", "leaders", _LEAD, choices=("sub-team", "range")),
    _p("beta", "float", 0.2, "1/m", "Weight of the path length against the utility (Burgard et al. 2005).",
       "a robot takes a target no other robot will see over one another robot's target fully covers if it is at "
       "most `1 / beta` = 5 m farther, half a 10 m paper scene; of 0.05, 0.1, 0.2, 0.5 and 1.0 over 10 seeds of "
       "the four paper scenes, 0.2 had the lowest mean `t_99` or one within 1 s of it on every scene",
       "baselines", ("utility", "troopers"), low=0, open_low=True),
    _p("target_spacing", "float", 1.0, "m", "Size of the squares that split the frontier into pieces, one target each.",
       "a few targets along a 10 m wall, below the paper's sensor ranges, so that a scan at a target resolves its piece",
       "baselines", ("utility", "random", "troopers"), low=0, open_low=True),
    _p("reconnect_after", "float", math.inf, "s", "Out of contact this long, a robot returns to where it last had "
       "a teammate in reach.", "inf: the baselines as published, which explore on alone; a finite value is the "
       "reconnection baseline of docs/communication.md", "baselines", ("nearest", "utility", "random"), low=0,
       open_low=True, inf_ok=True),
    _p("clearance", "float", 0.0, "m", "Inflation radius of the path cost: a cell closer to a known wall costs extra.",
       "0: the paper's plain shortest paths", "paths", _PLANNED, low=0, high=2),
    _p("clearance_weight", "float", 10.0, "-", "Extra cost per metre of path at a wall, falling to 0 at `clearance`.",
       "with `clearance` 0.4 m, paths keep to the middle of a 1 m corridor", "paths", _PLANNED, low=0, high=100),
    _p("view_poses", "bool", False, "-", "A path ends at the closest cell that sees the target's unknown neighbours.",
       "off: a path ends at its target, as the paper's leaders' do", "paths", _PLANNED),
    _p("view_margin", "float", 0.25, "m", "Metres kept off the sensor range for view poses.",
       "five cells: the pose sees its target from just inside the range", "paths", _PLANNED, low=0),
)

BY_NAME: dict[str, Setting] = {s.name: s for s in SETTINGS}
PARAMETER_BY_NAME: dict[str, Setting] = {s.name: s for s in STRATEGY_PARAMETERS}
SIM_SETTINGS: tuple[Setting, ...] = tuple(s for s in SETTINGS if s.sim)
#: The scenario file's tables and the keys each allows ("" : the top level).
TABLES: dict[str, tuple[str, ...]] = {}
for _s in SETTINGS:
    TABLES.setdefault(_s.table, ())
    TABLES[_s.table] += (_s.key,)
TABLES["team"] += ("start",)  # the one-point form of team.starts


def parse_cli_value(s: Setting | None, text: str) -> Any:
    """A value given on the command line as text: a TOML literal (``2.5``, ``inf``, ``true``,
    ``[[1, 2]]``), else the text itself; ``ROBOT@T`` pairs for ``losses`` and ``X,Y`` for
    ``starts``."""
    import tomllib

    if s is not None and s.kind == "losses" and "@" in text:
        out = []
        for part in text.split(","):
            robot, _, t = part.partition("@")
            try:
                out.append((int(robot), float(t)))
            except ValueError:
                raise ScenarioError(f"{s.path} = {text!r}: expected ROBOT@T, e.g. 0@30") from None
        return tuple(out)
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def toml_value(v: Any) -> str:
    """A TOML literal of ``v``: numbers (``inf``), booleans, strings and lists of them."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "inf" if v == math.inf else "-inf" if v == -math.inf else "nan" if math.isnan(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise ScenarioError(f"cannot write {cut(v)} to TOML")


def _cell(v: Any) -> str:
    if v is None:
        return "(the map's)"
    if v == ():
        return "none"
    if isinstance(v, float) and math.isinf(v):
        return "unlimited"
    return f"`{toml_value(v)}`"


def markdown_table(group: str = "settings") -> str:
    """The table of ``docs/parameters.md`` for one group of :data:`SETTINGS` and
    :data:`STRATEGY_PARAMETERS` (``settings``, ``field``, ``leaders``, ``baselines``, ``paths``)."""
    params = group != "settings"
    rows = ["| key | " + ("strategies" if params else "in a scenario file") + " | command line | default | unit | allowed | why this default |",
            "|---|---|---|---|---|---|---|"]
    for s in (STRATEGY_PARAMETERS if params else SETTINGS):
        if s.group == group:
            where = ", ".join(f"`{u}`" for u in s.used_by) if params else f"`{s.path}`"
            rows.append(f"| `{s.name}` | {where} | `{s.option}` | {_cell(s.default)} | {s.unit} | {s.allowed(unit=False)} | {s.why} |")
    return "\n".join(rows) + "\n"


TABLE_BEGIN = "<!-- the {group} table, generated from troopers.schema: python -m troopers.schema docs/parameters.md -->"
TABLE_END = "<!-- end of the generated table -->"
GROUPS = ("settings", "field", "leaders", "baselines", "paths")


def page_with_table(page: str) -> str:
    """``page`` (markdown) with the text between each group's :data:`TABLE_BEGIN` and the next
    :data:`TABLE_END` replaced by :func:`markdown_table` of that group."""
    for group in GROUPS:
        begin = TABLE_BEGIN.format(group=group)
        head, found, rest = page.partition(begin)
        _, end, tail = rest.partition(TABLE_END)
        if not found or not end:
            raise ValueError(f"the page has no generated {group} table (its begin and end markers)")
        page = f"{head}{begin}\n{markdown_table(group)}{TABLE_END}{tail}"
    return page


if __name__ == "__main__":  # rewrite the table of the page given
    import sys
    from pathlib import Path

    target = Path(sys.argv[1])
    target.write_text(page_with_table(target.read_text(encoding="utf-8")), encoding="utf-8")
