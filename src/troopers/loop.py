"""The loop of a run, one for the plane and for space (docs/architecture.md).

:class:`TeamLoop` holds what does not depend on the world's dimension: the step (the strategy's
checked action, then the run's kinematics and sensor, :attr:`motion` and :attr:`sensor`),
sub-teams formed by the radio (the multi-wall model included) and the merging and copying of
their maps, faults, the record of roles and links, stalls, way points, the termination rule
(docs/model.md) and the result. The planar :class:`~troopers.sim.Simulation` and the MAVs'
:class:`~troopers.space.sim.SpaceSimulation` inherit it and add their world: how positions are
read (:meth:`TeamLoop._cells`, in cells or voxels; :meth:`TeamLoop._metres`), the planner
service (whose ``any_reachable_frontier`` decides completion) and what names the run in its
summary.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from .belief import union_known
from .errors import StrategyError
from .exchange import MapExchange
from .fields import trooper_forces, wall_clearance
from .metrics import CLEARANCE_CAP, Result, Series, mission_summary
from .motion import stalled_robots
from .protocol import Action
from .strategy_boundary import ask_strategy, check_action, strategy_label
from .team import by_team, components, pairwise_line_of_sight, pairwise_walls, radio_links, radio_shadowing, received_power
from .view import Route, TeamView

__all__ = ["TeamLoop"]


_ALL_SEEN = np.ones((0, 0), dtype=np.bool_)  # read only when the repulsion needs sight
_ALL_SEEN.flags.writeable = False


class TeamLoop:
    """Sub-teams, faults, roles, stalls, way points and termination of a run (a mixin: the
    simulation sets the state in its ``reset``)."""

    # -------------------------------------------------------------- what each world provides
    def _cells(self) -> np.ndarray:
        """Positions ``(n, d)`` in cells (voxels)."""
        raise NotImplementedError

    def _metres(self) -> np.ndarray:
        """Positions ``(n, d)`` in metres."""
        raise NotImplementedError

    def _sight_pairs(self) -> np.ndarray:
        """``bool (n, n)``: which robots have a clear line of sight to each other."""
        return pairwise_line_of_sight(self.truth, self._cells())

    def _walls_between(self) -> np.ndarray:
        """``int (n, n)``: walls (buildings) the segment between each pair of robots within
        radio range crosses (0 for pairs out of range, whose link is not asked for)."""
        # (range in cells, with a margin: the links' own test is in metres)
        return pairwise_walls(self.truth, self._cells(), self.config.comm_range / self.resolution * (1 + 1e-9) + 1e-9)

    def _radio_pairs(self) -> np.ndarray:
        """``bool (n, n)``: which robots receive each other above the radio model's sensitivity
        (the multi-wall model, :func:`troopers.team.received_power`)."""
        metres = self._metres()
        distance = np.hypot.reduce(metres[:, None, :] - metres[None, :, :], axis=-1)
        return received_power(distance, self._walls_between(), self.config, self._shadowing) \
            >= self.config.radio_sensitivity

    def _path_points(self, path: "Route | np.ndarray") -> np.ndarray:
        """A strategy's path as way points ``(k, d)`` in cells (voxels): a route's own, or an
        array of world metres converted."""
        d = self._wp.shape[1]
        if isinstance(path, Route) and path._cells is not None:
            return np.asarray(path._cells, dtype=np.float64).reshape(-1, d)
        metres = path.waypoints if isinstance(path, Route) else path
        return self.world.to_cell_coords(np.asarray(metres, dtype=np.float64).reshape(-1, d))

    def _no_reachable_frontier(self) -> bool:
        """Whether no sub-team's robots can reach a frontier of its map."""
        cells = self._cells()
        for team, belief in enumerate(self.beliefs):
            robots = self._members[team]
            if len(robots) and belief.n_frontier and self.planner.any_reachable_frontier(belief, cells[robots]):
                return False
        return True

    def _planning_service(self) -> Any:
        """The planner service of :class:`~troopers.view.TeamView` (:class:`~troopers.view.Planning`
        or its 3-D form)."""
        raise NotImplementedError

    def _field_forces(self, view: TeamView, params: Any, robots: np.ndarray, out: np.ndarray) -> None:
        """:meth:`~troopers.view.TeamView.field_forces`: :func:`~troopers.fields.trooper_forces`,
        map by map."""
        sight = view.sensed_robots() if params.sensed_robots_only else _ALL_SEEN
        cells = self._cells()
        for t, members in by_team(self.team_of, robots, len(self.beliefs)):
            b = self.beliefs[t]  # (the kernel only reads it)
            known, layers = b.layers
            trooper_forces(known, *b.band, layers, *b.frontier_set, cells, self.active, members,
                           self.resolution, params.k_att, params.k_rep_rob, params.rho0_rob, params.k_rep_obs,
                           params.rho0_obs, params.f_max, params.f_att_max, sight, params.sensed_robots_only, out)

    def _summary_head(self) -> dict[str, Any]:
        """What names the run in its summary (strategy, map, seed, team, sensor), first."""
        raise NotImplementedError

    def _summary_extras(self) -> dict[str, Any]:
        """Keys a world adds at the end of the summary."""
        return {}

    def _min_clearance(self, series: Series) -> float | None:
        """Smallest distance [m] from a field-driven robot, where it arrived, to a wall (in space
        also the flight band's floor and ceiling; up to :data:`~troopers.metrics.CLEARANCE_CAP`);
        None when the field moved no robot."""
        driven = np.asarray(series.field_driven)
        if not driven.any():
            return None
        return round(wall_clearance(self.truth, series.cells[driven], self.resolution, CLEARANCE_CAP,
                                    self.world.band), 4)

    def memory_estimate(self) -> dict[str, int]:
        """Bytes the run holds at most, by what holds them (checked when it is built)."""
        raise NotImplementedError

    def _exchange_memory(self, cells: int) -> dict[str, int]:
        """What maps sent by messages (:mod:`troopers.exchange`) add: every robot's own map and
        frontier (2 bytes a cell), the discovery logs (12 bytes a logged cell; every cell twice,
        allowing for robots that discover what a teammate has not sent yet) and the holdings
        told and sent over every link (16 bytes per robot cubed)."""
        cfg = self.config
        if math.isinf(cfg.link_rate) and cfg.link_latency == 0:
            return {}
        n = self.n_robots
        return {"each robot's own map (link_rate, link_latency)": n * cells * 2,
                "discovery logs and holdings (link_rate, link_latency)": 2 * cells * 12 + 16 * n ** 3}

    def _deploy(self, rng: np.random.Generator) -> None:
        """Place the team (drawing from ``rng``): positions, velocities at rest and headings."""
        raise NotImplementedError

    def _fresh_maps(self) -> None:
        """One sub-team's empty map, the reachable free cells (voxels) and the scans' buffers."""
        raise NotImplementedError

    # ---------------------------------------------------------------------------- the state
    def reset(self, seed: int = 0) -> None:
        """Deploy the team (with ``seed``), make the first scan and reset every counter."""
        self.seed = int(seed)
        deploy_ss, policy_ss, link_ss, shadow_ss = np.random.SeedSequence(self.seed).spawn(4)
        self._link_rng = np.random.default_rng(link_ss)
        n = self.n_robots
        self._shadowing = radio_shadowing(self.config, n, shadow_ss)
        self._deploy(np.random.default_rng(deploy_ss))
        self.active = np.ones(n, dtype=bool)
        self.team_of = np.zeros(n, dtype=np.int64)
        self._fresh_maps()
        self._n_reach = int(self._reach.sum())
        self.exchange = None
        cfg = self.config
        if math.isfinite(cfg.link_rate) or cfg.link_latency > 0:  # every robot its own map, sent by messages
            self.exchange = MapExchange(n, cfg.link_rate, cfg.link_latency, cfg.dt, self.truth)
            self.beliefs += [self.beliefs[0].copy() for _ in range(n - 1)]
            self.team_of = np.arange(n, dtype=np.int64)
            self.labels = np.zeros(n, dtype=np.int64)
        self._regrouped()
        self._none_driven = np.zeros(n, dtype=bool)
        self.field_driven = self._none_driven  # moved by a force in the last step
        self._reset_counters()
        self._sense()
        self._share()
        dims = self._cells().shape[1]
        self.series = Series(n, dims, self.world.to_world, pitch=dims == 3)
        self.series.record(self)
        self._start_strategy(np.random.default_rng(policy_ss))
        self._wall_start = time.perf_counter()

    @property
    def cells(self) -> np.ndarray:
        """Positions ``(n, d)`` in cell (voxel) coordinates, ``x`` first."""
        return self._cells()

    @property
    def dimension(self) -> int:
        """2 on a planar map, 3 in a voxel scene."""
        return self.truth.ndim

    @property
    def max_steps(self) -> int:
        """Steps until ``t_max``."""
        return int(math.ceil(self.config.t_max / self.config.dt - 1e-9))

    @property
    def path_remaining(self) -> np.ndarray:
        """Way points left per robot."""
        return self._wp_end - self._wp_next

    @property
    def explored_fraction(self) -> float:
        """The explored share of the free cells (flyable voxels) reachable from the starts, now."""
        return self.n_explored / self._n_reach if self._n_reach else 1.0

    def belief_of(self, robot: int) -> Any:
        """The map of ``robot``'s sub-team."""
        return self.beliefs[self.team_of[robot]]

    def _reset_counters(self) -> None:
        """What a reset starts from, once the team is deployed (``_cells`` holds its positions): no
        way point, role, stall, event, contact or sensed cell yet, at ``t = 0``."""
        n, dims = self._cells().shape
        self.own_count = np.zeros(n, dtype=np.int64)
        self.n_seen = 0
        self.n_explored = 0
        self.travelled = np.zeros(n)
        self.contacts = np.zeros(n, dtype=np.int64)
        self._wp = np.empty((0, dims))
        self._wp_next = np.zeros(n, dtype=np.int64)
        self._wp_end = np.zeros(n, dtype=np.int64)
        self.roles = np.zeros(n, dtype=np.int64)
        self._link_mask: np.ndarray | None = None  # the links the last share drew (None: all within range)
        self.assigns_roles = False  # whether the strategy gives roles (leaders, troopers) at all
        self.stalled = np.zeros(n, dtype=bool)
        self._stalled_next = np.zeros(n, dtype=bool)
        self._one_team_has_frontier = np.zeros(1, dtype=bool)
        self._hist = np.empty((self._stall_steps, n, dims))
        self._hist[0] = self._cells()
        self.t = 0.0
        self.steps = 0
        self.termination: str | None = None
        self.events: list[dict] = []
        self._stall_started = np.zeros(n)
        self._stall_total = 0.0
        self.stalls = 0
        self.role_changes = 0
        self.leaders_max = 0
        self._last_new_t = 0.0

    # ---------------------------------------------------------------------- sub-teams and maps
    def _regrouped(self) -> None:
        """After a change of sub-teams or of the active robots: each map's active robots, and
        the radio's sub-teams (:attr:`labels`, -1 for a lost robot): those of the maps, unless
        every robot keeps its own (:attr:`exchange`)."""
        self._members = [np.flatnonzero(self.active & (self.team_of == team)) for team in range(len(self.beliefs))]
        self.labels = np.where(self.active, self.team_of if self.exchange is None else self.labels, -1)

    def _share(self) -> None:
        """Regroup into sub-teams; merged sub-teams unite their maps, split ones copy them. A team
        whose every robot is lost keeps its maps as they were. With :attr:`exchange`, the maps are
        sent instead (:mod:`troopers.exchange`)."""
        cfg = self.config
        self._link_mask = None  # every link within range works, unless drawn below
        if not self.active.any():
            return
        if self.exchange is not None:
            self._link_mask = self._usable_links()
            self.labels = components(self._metres(), self.active, cfg.comm_range, self._link_mask)
            merged = len(self.exchange.merges)
            self.exchange.step(self.t, [b.known for b in self.beliefs], self.links(), self.labels, self._received)
            for _, i, j, took in self.exchange.merges[merged:]:
                self.events.append({"t": round(self.t, 9), "kind": "merged", "robot": i, "detail": f"{j} after {took:.6g} s"})
            return
        if math.isinf(cfg.comm_range) and self._every_link_works() and len(self.beliefs) == 1:
            return  # an unlimited radio keeps one team one (what the regrouping below would find)
        self._link_mask = self._usable_links()
        labels = components(self._metres(), self.active, cfg.comm_range, self._link_mask)
        live = labels >= 0
        if np.array_equal(labels[live], self.team_of[live]) and len(self.beliefs) == int(labels.max(initial=-1)) + 1:
            return
        users: dict[int, int] = {}
        for lb in np.unique(labels[live]):
            for o in np.unique(self.team_of[labels == lb]):
                users[int(o)] = users.get(int(o), 0) + 1
        beliefs = []
        for lb in np.unique(labels[live]):
            olds = [int(o) for o in np.unique(self.team_of[labels == lb])]
            base = self.beliefs[olds[0]]
            belief = base if users[olds[0]] == 1 else base.copy()
            users[olds[0]] -= 1
            for o in olds[1:]:
                belief.merge(self.beliefs[o])
            beliefs.append(belief)
        self.beliefs = beliefs
        self.team_of = np.where(live, labels, 0)
        self._regrouped()

    def _received(self, robot: int, cells: np.ndarray) -> None:
        """Cells a message taught ``robot`` (its map's own, with :attr:`exchange`)."""
        self.beliefs[robot].mark_changed(cells)

    def links(self) -> np.ndarray:
        """The radio links of the step: ``(k, 2)`` pairs ``i < j`` of active robots within
        ``comm_range`` whose link worked (walls, the radio model and random loss as the step drew
        them), the one record that sub-teams, recordings and views read."""
        return radio_links(self._metres(), self.labels, self.config.comm_range, self._link_mask)

    def planned_paths(self) -> dict[int, np.ndarray]:
        """``robot -> way points left`` (``(k, d)`` world metres) of every active robot that
        follows a planned path this step (not moved by the potential field), the last way point
        being its target: what the figures, the replay page and the recordings draw."""
        followers = np.flatnonzero(self.active & ~self.field_driven & (self.path_remaining > 0))
        return {int(i): self.world.to_world(self._wp[self._wp_next[i] : self._wp_end[i]]) for i in followers}

    def _every_link_works(self) -> bool:
        """Whether range alone decides the links (no wall, random loss or radio model cuts one)."""
        cfg = self.config
        return cfg.link_loss == 0.0 and not cfg.walls_block_links and cfg.radio == "disc"

    def _usable_links(self) -> np.ndarray | None:
        """The links that work this step (walls, the radio model, random loss), or None: every one."""
        cfg = self.config
        if self._every_link_works():
            return None
        n = self.n_robots
        usable = self._sight_pairs() if cfg.walls_block_links else np.ones((n, n), bool)
        if cfg.radio == "multiwall":
            usable &= self._radio_pairs()
        if cfg.link_loss > 0.0:
            lost = np.triu(self._link_rng.random((n, n)) < cfg.link_loss, 1)
            usable &= ~(lost | lost.T)
        return usable

    # ------------------------------------------------------------------- paths, faults, roles
    def _act(self) -> Action:
        """The strategy's action for this step, checked at the boundary (:mod:`troopers.strategy_boundary`)."""
        strategy = self.policy
        action = ask_strategy(strategy, lambda: strategy.act(self.view), self._when)
        check_action(action, strategy, self.n_robots, self._wp.shape[1], self._when)
        return action

    def _start_strategy(self, rng: np.random.Generator) -> None:
        """The view of the run, and the strategy's ``reset`` with the episode's ``rng``."""
        self.view = TeamView(self)
        ask_strategy(self.policy, lambda: self.policy.reset(self.view, rng), lambda: "reset")

    def _hold(self, action: Action) -> np.ndarray:
        """The active robots not on their way points, less those the action holds in place
        (``hover``: stopped); the mask of the robots a force may move."""
        others = self.active & ~action.follow
        if action.hover is not None:
            self.vel[others & action.hover] = 0.0
            others &= ~action.hover
        return others

    def _when(self) -> str:
        """The step being decided, as messages name it."""
        return f"step {self.steps + 1} (t = {self.t:g} s)"

    def _set_paths(self, paths: dict[int, Any], strategy: Any) -> None:
        """Replace the way points of the robots in ``paths`` (from ``strategy``); the others keep
        what is left of theirs. A way point outside the map is the strategy's error."""
        if not paths:
            return
        keep = [i for i in range(self.n_robots) if i not in paths]
        chunks = [self._wp[self._wp_next[i]: self._wp_end[i]] for i in keep]
        owners = keep + list(paths)
        extent = np.array(self.truth.shape[::-1], dtype=np.float64)  # cells along x, y (, z)
        for i in paths:
            points = self._path_points(paths[i])
            inside = ((points >= 0.0) & (points < extent)).all(axis=1)  # False for NaN too
            if not inside.all():
                raise StrategyError(f"{strategy_label(strategy)} at {self._when()}: way point "
                                    f"{int(np.flatnonzero(~inside)[0])} of robot {i}'s path lies outside the map")
            chunks.append(points)
        lengths = np.array([len(c) for c in chunks], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        self._wp = np.concatenate(chunks) if chunks else np.empty((0, self._wp.shape[1]))
        self._wp_next[owners] = starts
        self._wp_end[owners] = starts + lengths

    def _apply_losses(self) -> None:
        for robot, t in self.config.losses:
            if self.active[robot] and self.t >= t - 1e-9:
                self.active[robot] = False
                self.vel[robot] = 0.0
                self.stalled[robot] = False
                self.events.append({"t": round(self.t, 9), "kind": "lost", "robot": int(robot)})
                self._regrouped()

    def _apply_roles(self, roles: np.ndarray | None) -> None:
        """Record the strategy's roles of this step (``None``: a strategy without roles)."""
        if roles is None:
            return
        self.assigns_roles = True
        roles = np.where(self.active, roles, 0)
        if self.steps == 0:  # the initial assignment is not a change
            self.roles = roles
            self.leaders_max = int(roles.sum())
            return
        changed = roles != self.roles
        if changed.any():
            for i in np.flatnonzero(changed & self.active):  # a lost robot changes no role
                self.role_changes += 1
                self.events.append({"t": round(self.t, 9), "kind": "role", "robot": int(i),
                                    "role": "leader" if roles[i] else "trooper"})
            self.leaders_max = max(self.leaders_max, int(roles.sum()))
        self.roles = roles

    # ------------------------------------------------------------------------------ the loop
    def run(self, seed: int = 0, on_step: Any = None) -> Any:
        """Reset with ``seed`` and step until the episode ends; returns the result.
        ``on_step(sim)`` is called with the state at t = 0 (``sim.steps == 0``: sensed, before
        the strategy's first decision) and after every step."""
        self.reset(seed)
        if on_step is not None:
            on_step(self)
        while not self.step():
            if on_step is not None:
                on_step(self)
        return self.result()

    def step(self) -> bool:
        """Advance one time step; returns True when the episode has ended. The step is one for
        every world (docs/architecture.md): faults, the strategy's checked action, roles and
        paths, then the run's kinematics (:attr:`motion`) moves the robots on paths, integrates
        the forces of the others map by map and turns the headings; then :meth:`_end_step`."""
        if self.termination is not None:
            return True
        if self.config.losses:
            self._apply_losses()
        action = self._act()
        self._apply_roles(action.roles)
        self._set_paths(action.paths, self.policy)
        motion = self.motion
        follow = np.flatnonzero(action.follow & self.active)
        if len(follow):
            motion.follow(self, follow)
        others = self._hold(action)
        force = None
        if action.force is not None:
            self.field_driven = others
            force = np.asarray(action.force, dtype=np.float64)
            driven = np.flatnonzero(others)
            for team, belief in enumerate(self.beliefs):
                robots = driven if len(self.beliefs) == 1 else driven[self.team_of[driven] == team]
                if len(robots):
                    motion.push(self, belief.known, force, robots, float(action.damping), bool(action.guarded))
        else:
            self.field_driven = self._none_driven
            self.vel[others] = 0.0
        motion.turn(self, action, force)
        return self._end_step(action.idle)

    def _sense(self) -> int:
        """Every sub-team's scan with the run's sensor (:attr:`sensor`) into its map; returns the
        number of cells that became known."""
        total = 0
        cells, yaw, pitch = self._cells(), self.yaw, self.pitch
        for team, belief in enumerate(self.beliefs):
            robots = self._members[team]
            if len(robots) == 0:
                continue
            n_new, n_seen, n_expl = self.sensor.scan(self.truth, belief.known, self._seen, self._reach,
                                                     self._own_bits, self.own_count, cells, yaw, pitch, robots,
                                                     self._new_cells)
            if n_new:
                belief.mark_changed(self._new_cells, n_new)
                if self.exchange is not None:
                    self.exchange.learned(team, self._new_cells[:n_new], self.t)
            self.n_seen += n_seen
            self.n_explored += n_expl
            total += n_new
        return total

    def result(self) -> Result:
        """The result of the episode so far."""
        wall = time.perf_counter() - self._wall_start
        s = self.series
        t, explored = s.t.copy(), s.explored.copy()
        summary = mission_summary(self, t, explored, self._summary_head(), self._min_clearance(s), wall)
        summary.update(self._summary_extras())
        return Result(summary=summary, t=t, explored=explored, trajectories=s.positions, roles=s.roles.copy(),
                      teams=s.teams.copy(), belief=union_known(self.beliefs) if self.beliefs else None,
                      grid=self.world, events=list(self.events), scenario=self.scenario, yaw=s.yaw.copy(),
                      pitch=None if s.pitch is None else s.pitch.copy())

    def _end_step(self, idle: np.ndarray | None) -> bool:
        """A step's end, once the robots moved: the clock, the scan, the radio, stalls, the
        records and the termination test (``idle``: see :meth:`_check_end`); True when it ended."""
        if self.steps == 0:  # the roles and drive the robots start with are the first decision's
            self.series.amend_start(self)
        self.steps += 1
        self.t = self.steps * self.config.dt
        if self._sense() > 0:
            self._last_new_t = self.t
        self._share()
        self._update_stalls()
        self.series.record(self)
        self._check_end(idle)
        return self.termination is not None

    # --------------------------------------------------------------------- stalls and the end
    def _update_stalls(self) -> None:
        k = self.steps % self._stall_steps
        if self.steps >= self._stall_steps:
            if len(self.beliefs) == 1:
                has_frontier = self._one_team_has_frontier
                has_frontier[0] = self.beliefs[0].n_frontier > 0
            else:
                has_frontier = np.array([b.n_frontier > 0 for b in self.beliefs])
            now = self._stalled_next
            if stalled_robots(self._cells(), self._hist[k], self.active, self.team_of, has_frontier, self.resolution,
                              self.config.stall_distance, self.stalled, now):
                for i in np.flatnonzero(now & ~self.stalled):
                    self.stalls += 1
                    self._stall_started[i] = self.t
                    self.events.append({"t": round(self.t, 9), "kind": "stall", "robot": int(i)})
                for i in np.flatnonzero(~now & self.stalled):
                    self._stall_total += self.t - self._stall_started[i]
            self._stalled_next, self.stalled = self.stalled, now
        self._hist[k] = self._cells()

    def stall_time_total(self) -> float:
        """Summed duration of all stalls so far [s], counting open ones up to now."""
        return self._stall_total + float(np.sum(self.t - self._stall_started[self.stalled]))

    def _check_end(self, idle: np.ndarray | None) -> None:
        """The termination rule (docs/model.md); ``idle``: the robots the strategy found no
        reachable frontier for, or None."""
        cfg = self.config
        if not self.active.any():
            self.termination = "failed"
        elif all(b.n_frontier == 0 for team, b in enumerate(self.beliefs) if len(self._members[team])):
            self.termination = "complete"
        elif idle is not None and idle[self.active].all() and self._no_reachable_frontier():
            self.termination = "complete"
        elif self.t - self._last_new_t >= cfg.stall_time and self.stalled[self.active].all():
            self.termination = "complete" if self._no_reachable_frontier() else "stalled"
        elif self.t >= cfg.t_max - 1e-9:
            self.termination = "timeout"
