"""What a strategy may see of a run: a read-only view of the team, and planning as a service.

A policy (:mod:`troopers.policies`) receives a :class:`TeamView` and nothing else; only
:class:`~troopers.sim.Simulation` changes the state. Every array the view hands out is a
read-only view of the simulator's (``flags.writeable`` is False), so a policy cannot change the
world by accident, and costs no copy.

One view serves the plane and space: :attr:`TeamView.dimension` is 2 on a planar map and 3 on
a voxel scene, and every array of positions, velocities, forces and way points has that many
columns, ``(x, y)`` or ``(x, y, z)``.

Units, once for all: positions, way points and distances are in **world metres**
(``xy``, :attr:`Route.waypoints`, :meth:`Planning.distances`), velocities in m/s; maps are
``(rows, cols)`` arrays, row 0 at the bottom (in space ``(layers, rows, cols)``, layer 0 at the
bottom), and cells are named by their flat index ``row * cols + col`` (in space ``(layer * rows +
row) * cols + col``; :attr:`TeamView.shape`). ``xy_cells`` gives the positions in continuous cell
coordinates (x = column, y = row, z = layer) for code that works on the maps.

The planner service (:attr:`TeamView.planning`) answers with values: each query runs its own
searches, and none reads what an earlier query left behind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .errors import ScenarioError
from .planning import PathCost
from .segment import EPS_PLAN, segment_free
from .team import by_team

if TYPE_CHECKING:
    from .belief import BeliefMap
    from .loop import TeamLoop
    from .params import FieldParams
    from .planning import Planner
    from .sim import Simulation

__all__ = ["TeamView", "BeliefView", "Planning", "Route", "read_only"]


def read_only(a: np.ndarray) -> np.ndarray:
    """A view of ``a`` that cannot be written through."""
    v = a.view()
    v.flags.writeable = False
    return v


@dataclass(frozen=True)
class Route:
    """A shortest collision-free path over a sub-team's known-free cells.

    Attributes
    ----------
    target
        The flat cell index it leads to.
    waypoints
        ``(k, d)`` way points in world metres, from the robot's position (excluded) to the
        target cell's centre, shortened by line of sight.
    distance
        The length [m] of the shortest grid path the search found to ``target``, when the query
        measured it (:meth:`Planning.closest_of`, :meth:`Planning.route_to`); under a clearance
        cost (:meth:`Planning.cost`) its cost in metres of plain path (at least the length).
        None for the answers of :meth:`Planning.closest_frontier`, which may come from a
        precomputed frontier field.
    index
        Position of ``target`` in the targets the query was given (-1 when it was not given any).
    """

    target: int
    waypoints: np.ndarray
    distance: float | None = None
    index: int = -1
    _cells: np.ndarray | None = field(default=None, repr=False, compare=False)  # the same, in cell coordinates

    @property
    def length(self) -> float:
        """Length [m] along the way points, from the first one to the target."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum()) if len(self.waypoints) > 1 else 0.0


class BeliefView:
    """A sub-team's map, read-only: ``known`` (``int8``: -1 unknown, 0 free, 1 occupied) and its
    frontier (known-free cells with an unknown 8-neighbour; in space, known-free voxels of the
    flight band with an unknown face neighbour)."""

    def __init__(self, belief: "BeliefMap"):
        self._b = belief

    @property
    def known(self) -> np.ndarray:
        return read_only(self._b.known)

    @property
    def shape(self) -> tuple[int, ...]:
        return self._b.shape

    @property
    def n_frontier(self) -> int:
        """Number of frontier cells."""
        return int(self._b.n_frontier)

    def frontier_cells(self) -> np.ndarray:
        """Flat indices of the frontier cells (a new array)."""
        return self._b.frontier_flat()

    def is_frontier(self, *index: np.ndarray) -> np.ndarray:
        """Whether each cell ``(rows[k], cols[k])`` (in space ``(layers[k], rows[k], cols[k])``)
        is a frontier cell."""
        return self._b.is_frontier(*index)

    def frontier_at(self, flat: np.ndarray) -> np.ndarray:
        """Whether each of the flat cells ``flat`` is a frontier cell."""
        return self._b.frontier_at(flat)

    @property
    def frontier_set(self) -> tuple:
        """The frontier's compiled-kernel form, read-only (:attr:`~troopers.belief.BeliefMap.frontier_set`)."""
        bits, cells, n, counts = self._b.frontier_set
        return read_only(bits), read_only(cells), n, read_only(counts)


class Planning:
    """Shortest paths over a sub-team's known-free cells (8-connected, no corner cutting), as
    the leader of Renzaglia & Martinelli (SSRR 2010, section III-A) plans them; see
    :class:`~troopers.planning.Planner` for the search and its speed-ups.

    Every query takes an optional ``cost`` (:meth:`cost`): paths that keep a margin from
    walls, and routes that end at a view pose of the target instead of the target itself."""

    def __init__(self, sim: "Simulation"):
        self._sim = sim
        self._planner: "Planner" = sim.planner

    # ------------------------------------------------------------------ helpers
    def _map(self, robot: int) -> "BeliefMap":
        return self._sim.beliefs[self._sim.team_of[robot]]

    def _xy(self, robot: int) -> tuple[float, float]:
        return float(self._sim.xy[robot, 0]), float(self._sim.xy[robot, 1])

    def _route(self, target: int, cells: np.ndarray, distance: float | None = None, index: int = -1) -> Route:
        return Route(int(target), read_only(self._sim.grid.to_world(cells)), distance, index, read_only(cells))

    def cost(self, clearance: float = 0.0, clearance_weight: float = 0.0, view_margin: float | None = None,
             ) -> PathCost | None:
        """The planner's cost for these options: ``clearance`` [m] the inflation radius and
        ``clearance_weight`` the extra cost per metre at a wall (either 0: plain lengths);
        ``view_margin`` [m], when given, asks for view poses seen within ``sensor_range -
        view_margin``. None when nothing is asked for."""
        res = self._sim.resolution
        view = 0.0 if view_margin is None else max(self._sim.config.sensor_range - view_margin, 0.0) / res
        cost = PathCost(clearance / res if clearance_weight > 0 else 0.0, clearance_weight if clearance > 0 else 0.0,
                        view)
        return None if cost.plain else cost

    # ------------------------------------------------------------------ queries
    def closest_frontier(self, robot: int, cost: PathCost | None = None, skip: np.ndarray | None = None
                         ) -> Route | None:
        """The route to ``robot``'s closest frontier cell by path length (or least ``cost``);
        None when its map has no reachable frontier. (``skip``, frontier cells to pass over, is
        for voxel scenes: the planar planner refuses it.)"""
        return self.closest_frontiers(np.array([robot]), cost, None if skip is None else {int(robot): skip})[int(robot)]

    def closest_frontiers(self, robots: np.ndarray, cost: PathCost | None = None,
                          skip: dict[int, np.ndarray] | None = None) -> dict[int, Route | None]:
        """:meth:`closest_frontier` for several robots; robots of one map that ask together
        share one search where that is cheaper (:meth:`~troopers.planning.Planner.plan_many`)."""
        if skip and any(len(v) for v in skip.values()):
            raise ScenarioError("skip: the planar planner does not pass over frontier cells (a voxel scene's does)")
        sim = self._sim
        robots = np.asarray(robots, dtype=np.int64)
        out: dict[int, Route | None] = {}
        for team, mine in by_team(sim.team_of, robots, len(sim.beliefs)):
            b = sim.beliefs[team]
            answers = self._planner.plan_many(b.known, b.frontier_bits, sim.xy, mine, b.frontier_flat(), cost)
            for i, (target, wps) in zip(mine.tolist(), answers):
                out[i] = None if target < 0 else self._route(target, wps)
        return out

    def closest_of(self, robot: int, targets: np.ndarray, cost: PathCost | None = None) -> Route | None:
        """The route to whichever of ``targets`` (flat cells) is closest to ``robot`` by path
        length (:attr:`Route.index` says which); None when none is reachable."""
        targets = np.asarray(targets, dtype=np.int64)
        if len(targets) == 0:
            return None
        known, xy = self._map(robot).known, self._xy(robot)
        k = self._planner.nearest_target(known, targets, xy, cost)
        if k < 0:
            return None
        t = int(targets[k])
        distance = self._planner.distance_to(t) * self._sim.resolution
        return self._route(t, self._planner.waypoints_to(known, xy, t, cost), distance, k)

    def route_to(self, robot: int, target: int, cost: PathCost | None = None) -> Route | None:
        """The route from ``robot`` to the flat cell ``target``; None when it is unreachable."""
        return self.closest_of(robot, np.array([target]), cost)

    def distances(self, robot: int, targets: np.ndarray, radius: float = math.inf,
                  cost: PathCost | None = None) -> np.ndarray:
        """Path lengths [m] from ``robot`` to each of ``targets`` (flat cells); ``inf`` for the
        unreachable ones and, with ``radius`` [m], for those farther than it (the search then
        stops there, so its cost follows the radius, not the map)."""
        known, xy = self._map(robot).known, self._xy(robot)
        cells = self._planner.distances_within(known, np.asarray(targets, dtype=np.int64), xy,
                                               radius / self._sim.resolution, cost)
        return cells * self._sim.resolution

    def distance_field(self, robot: int) -> np.ndarray:
        """Path lengths [m] from ``robot``'s cell to every cell of its map (``inf`` where
        unreachable): a full search, meant for analysis and tests, not for every step."""
        r, c = (int(math.floor(v)) for v in self._xy(robot)[::-1])
        return self._planner.distances(self._map(robot).known, (r, c)) * self._sim.resolution

    def line_of_sight(self, robot: int, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether the segment between the points ``a`` and ``b`` (metres) crosses only cells
        that ``robot``'s map knows free (the test that shortens paths)."""
        grid = self._sim.grid
        (ax, ay), (bx, by) = grid.to_cell_coords(np.array([a, b]))
        return bool(segment_free(self._map(robot).known, ax, ay, bx, by, EPS_PLAN))


class TeamView:
    """The read-only state a policy decides on (see the module docstring for units).

    Attributes are read at every access, so a view stays current for the whole run.
    """

    def __init__(self, sim: "TeamLoop"):
        self._sim = sim
        self.planning = sim._planning_service()
        self._sight_step = -1
        self._sight = np.zeros((0, 0), dtype=bool)
        self._views: dict[str, tuple[object, np.ndarray]] = {}
        self._belief_views: dict[int, BeliefView] = {}
        self._xy_at, self._xy_of = -1, None

    def _read_only(self, name: str, a: np.ndarray) -> np.ndarray:
        """The read-only view of the simulator's array ``a``, made again only when the simulator
        replaced ``a``."""
        src, v = self._views.get(name, (None, None))
        if src is not a:
            v = read_only(a)
            self._views[name] = (a, v)
        return v

    # ------------------------------------------------------------------ the team
    @property
    def n_robots(self) -> int:
        return self._sim.n_robots

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self._sim.t

    @property
    def step_index(self) -> int:
        """Steps done so far."""
        return self._sim.steps

    @property
    def dimension(self) -> int:
        """2 on a planar map, 3 in a voxel scene: the columns of every position, velocity, force
        and way point."""
        return len(self.shape)

    @property
    def xy(self) -> np.ndarray:
        """``(n, d)`` positions [m]: ``(x, y)``, in space ``(x, y, z)``."""
        sim = self._sim
        cells = sim._cells()
        if self._xy_at != sim.steps or self._xy_of is not cells:  # positions change only in a step
            self._xy, self._xy_at, self._xy_of = read_only(sim._metres()), sim.steps, cells
        return self._xy

    @property
    def xy_cells(self) -> np.ndarray:
        """``(n, d)`` positions in continuous cell coordinates (x = column, y = row, z = layer)."""
        return self._read_only("xy_cells", self._sim._cells())

    @property
    def vel(self) -> np.ndarray:
        """``(n, d)`` velocities [m/s]."""
        return self._read_only("vel", self._sim.vel)

    @property
    def yaw(self) -> np.ndarray:
        """``(n,)`` headings [rad] about the vertical, from +x towards +y."""
        return read_only(self._sim.yaw)

    @property
    def pitch(self) -> np.ndarray:
        """``(n,)`` pitches [rad], up positive (0 in the plane)."""
        return read_only(self._sim.pitch)

    @property
    def active(self) -> np.ndarray:
        """``(n,)`` False for lost robots."""
        return self._read_only("active", self._sim.active)

    @property
    def roles(self) -> np.ndarray:
        """``(n,)`` roles of the last step (1 leader, 0 trooper)."""
        return self._read_only("roles", self._sim.roles)

    @property
    def team(self) -> np.ndarray:
        """``(n,)`` the map each robot plans on (0 .. ``n_teams - 1``): robots that can talk,
        directly or through others, share a label and a map, unless maps are sent by messages
        (a finite ``link_rate`` or a ``link_latency``): then each robot has its own, and the
        radio's sub-teams are :attr:`radio_team`."""
        return self._read_only("team", self._sim.team_of)

    @property
    def n_teams(self) -> int:
        return len(self._sim.beliefs)

    @property
    def radio_team(self) -> np.ndarray:
        """``(n,)`` the radio's sub-team of each robot (robots that can talk, directly or through
        others; -1 once lost): :attr:`team` of the active robots, unless a finite ``link_rate``
        gives every robot its own map (then :attr:`team` is the robot's own)."""
        return self._read_only("radio_team", self._sim.labels)

    def field_forces(self, params: "FieldParams", robots: np.ndarray, out: np.ndarray) -> None:
        """Write the potential field's force [m/s^2] on ``robots`` (Renzaglia & Martinelli, SSRR
        2010, eqs. (1)-(6)), each from the map it plans on, into ``out`` (``(n, d)``): the world's
        kernel for every world, :func:`troopers.fields.trooper_forces`."""
        self._sim._field_forces(self, params, robots, out)

    def links(self) -> np.ndarray:
        """``(k, 2)`` pairs ``i < j`` of robots whose radio link worked in the last step (the
        simulator's record: range, walls, the radio model and random loss)."""
        return read_only(self._sim.links())

    def belief(self, team: int) -> BeliefView:
        """The map of sub-team ``team``."""
        b = self._sim.beliefs[team]
        held = self._belief_views.get(team)
        if held is None or held._b is not b:  # (made again only when the sub-teams' maps changed)
            held = self._belief_views[team] = BeliefView(b)
        return held

    def belief_of(self, robot: int) -> BeliefView:
        """The map of ``robot``'s sub-team."""
        return self.belief(int(self._sim.team_of[robot]))

    @property
    def path_remaining(self) -> np.ndarray:
        """``(n,)`` way points each robot has left of its route."""
        return read_only(self._sim.path_remaining)

    def sensed_robots(self) -> np.ndarray:
        """``(n, n)`` whether robot ``i``'s sensor sees robot ``j``: active, within the sensor
        range and in line of sight (what the paper's sensor measures)."""
        sim = self._sim
        if self._sight_step != sim.steps:
            cells = sim._cells()
            near = np.linalg.norm(cells[:, None] - cells[None], axis=-1) <= self.sensor_range / self.resolution
            seen = near & sim._sight_pairs() & sim.active[:, None] & sim.active[None]
            np.fill_diagonal(seen, False)
            self._sight, self._sight_step = seen, sim.steps
        return read_only(self._sight)

    # ------------------------------------------------------------------ the world's settings
    @property
    def sensor_range(self) -> float:
        """Sensor radius [m]."""
        return self._sim.config.sensor_range

    @property
    def comm_range(self) -> float:
        """Communication range [m] (``inf``: unlimited)."""
        return self._sim.config.comm_range

    @property
    def v_max(self) -> float:
        return self._sim.config.v_max

    @property
    def dt(self) -> float:
        return self._sim.config.dt

    @property
    def resolution(self) -> float:
        """Cell side [m]."""
        return self._sim.resolution

    @property
    def shape(self) -> tuple[int, ...]:
        """``(rows, cols)`` of the maps; in space ``(layers, rows, cols)``."""
        return self._sim.world.shape

    @property
    def band(self) -> tuple[int, int] | None:
        """In space, the flight band's layers ``(lowest, highest)`` (the MAVs fly only there);
        None in the plane."""
        return self._sim.world.band

    @property
    def origin(self) -> tuple[float, ...]:
        """World position [m] of the lower-left corner of cell ``(0, 0)``."""
        return self._sim.world.origin

    def to_world(self, cells_xy: np.ndarray) -> np.ndarray:
        """Continuous cell coordinates -> metres."""
        return self._sim.world.to_world(cells_xy)

    def cell_centres(self, flat: np.ndarray) -> np.ndarray:
        """``(k, d)`` world positions [m] of the centres of the flat cells ``flat``."""
        index = np.unravel_index(np.asarray(flat, dtype=np.int64), self.shape)
        return self._sim.world.to_world(np.stack(index[::-1], axis=-1) + 0.5)
