"""The episode loop: ``reset(seed)`` -> ``step()`` ... -> :class:`~troopers.metrics.Result`.

Each step runs decide -> move -> sense -> share -> measure (DESIGN section 5). Only this module
changes the state; policies read a :class:`~troopers.view.TeamView` of it. Termination reasons (DESIGN section 2):

``complete``
    no reachable frontier is left in any sub-team's map;
``stalled``
    every robot is stalled and no new cell has become known for ``stall_time``;
``timeout``
    ``t >= t_max``;
``failed``
    every robot is lost.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any, Callable

import numpy as np

from ._limits import env_limit
from .belief import BeliefMap
from .errors import ScenarioError
from .grid import Grid
from .metrics import Result, Series
from .params import SimConfig
from .motion import follow_paths, integrate_forces, stalled_robots, turn_headings
from .planning import Planner
from .policies.base import Action, Policy
from .sensing import disc_cell_count, sense
from .team import Deployment, components, deploy, pairwise_line_of_sight, reachable_free
from .view import Route, TeamView

__all__ = ["SimConfig", "Simulation", "memory_estimate", "check_memory"]

_NO_FORCE = np.zeros((0, 2))  # no robot is force-driven this step


def memory_estimate(shape: tuple[int, int], robots: int, sensor_cells: float, steps: int) -> dict[str, int]:
    """Bytes a run will hold at most, by what holds them: the maps (ground truth, a belief per
    sub-team, the planner's buffers), each robot's own sensed cells (a bit per cell), the scan
    buffers and the per-step history of ``steps`` steps (positions, roles, sub-teams, time, coverage)."""
    cells = shape[0] * shape[1]
    return {"maps and planner buffers": cells * (1 + 1 + 1 + 1 + 8 + 4 + 8) + robots * cells,
            "each robot's sensed cells": robots * shape[0] * ((shape[1] + 7) // 8),
            "scan buffers": robots * 8 * disc_cell_count(sensor_cells, shape),
            "per-step history": (steps + 1) * (robots * (16 + 8 + 1 + 4) + 16)}


def check_memory(estimate: dict[str, int]) -> None:
    """Refuse a run whose :func:`memory_estimate` exceeds ``TROOPERS_MAX_RUN_BYTES`` (default:
    80 % of this machine's memory), naming what takes the most."""
    try:
        physical = int(0.8 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # no such figure on this system: no default limit
        physical = 1 << 62
    limit = env_limit("TROOPERS_MAX_RUN_BYTES", physical)
    total = sum(estimate.values())
    if total > limit:
        worst = max(estimate, key=estimate.__getitem__)
        raise ScenarioError(f"this run would need about {total / 2**30:.1f} GiB ({worst}: {estimate[worst] / 2**30:.1f} GiB), "
                            f"more than the {limit / 2**30:.1f} GiB allowed; reduce the map, the sensor range, "
                            "the team or t_max / dt (or set TROOPERS_MAX_RUN_BYTES)")


class Simulation:
    """A team exploring a ground-truth map with a policy.

    Parameters
    ----------
    grid
        The ground truth.
    deployment
        Where the team starts (resolved with the seed at :meth:`reset`).
    policy
        The strategy (see :mod:`troopers.policies`).
    config
        Simulator settings.

    Examples
    --------
    >>> from troopers.maps import builtin_map
    >>> from troopers.policies import make_policy
    >>> sim = Simulation(builtin_map("open"), Deployment(((1.0, 1.0),), robots=2), make_policy("nearest"))
    >>> result = sim.run(seed=1)
    >>> result.summary["termination"], result.summary["explored_fraction"] > 0.99
    ('complete', True)
    """

    def __init__(self, grid: Grid, deployment: Deployment, policy: Policy, config: SimConfig | None = None):
        self.grid = grid
        self.deployment = deployment
        self.policy = policy
        self.config = config or SimConfig()
        self.n_robots = deployment.robots
        self.resolution = grid.resolution
        # a sensor that reaches past the whole map senses what one reaching its diagonal does
        self.sensor_cells = min(self.config.sensor_range / grid.resolution, math.hypot(*grid.shape) + 2.0)
        self.truth = grid.occupied.astype(np.int8)
        self.planner = Planner(grid.shape)
        self.half_fov = math.radians(self.config.sensor_fov) / 2  # pi: omnidirectional
        self.unicycle = self.config.kinematics == "unicycle"
        self.turn_rate = math.radians(self.config.turn_rate)  # rad/s
        for robot, _ in self.config.losses:
            if robot >= self.n_robots:
                raise ScenarioError(f"lose {robot}@...: there are only {self.n_robots} robots (0-{self.n_robots - 1})")
        # a stall window longer than the mission never closes: no longer a buffer than the mission
        self._stall_steps = max(1, min(int(round(self.config.stall_time / self.config.dt)), self.max_steps + 1))
        check_memory(memory_estimate(grid.shape, self.n_robots, self.sensor_cells, self.max_steps))
        self.seed: int | None = None
        self.scenario: Any = None  # the Scenario it was built from, if any (a run's manifest.json)

    @property
    def max_steps(self) -> int:
        """Steps until ``t_max``."""
        return int(math.ceil(self.config.t_max / self.config.dt - 1e-9))

    # ----------------------------------------------------------------- state a policy may read
    def belief_of(self, robot: int) -> BeliefMap:
        """The belief map of ``robot``'s sub-team."""
        return self.beliefs[self.team_of[robot]]

    @property
    def path_remaining(self) -> np.ndarray:
        """Way points left per robot."""
        return self._wp_end - self._wp_next

    @property
    def explored_fraction(self) -> float:
        """The explored fraction of the free cells reachable from the starts, now."""
        return self.n_explored / self._n_reach_free

    @property
    def xy_world(self) -> np.ndarray:
        """Robot positions in world metres."""
        return self.grid.to_world(self.xy)

    # ---------------------------------------------------------------------------- the loop
    def reset(self, seed: int = 0) -> None:
        """Deploy the team (with ``seed``), make the first scan and reset every counter."""
        self.seed = int(seed)
        deploy_ss, policy_ss, link_ss = np.random.SeedSequence(self.seed).spawn(3)
        self._link_rng = np.random.default_rng(link_ss)
        n = self.n_robots
        starts = deploy(self.grid, self.deployment, np.random.default_rng(deploy_ss))
        self.xy = self.grid.to_cell_coords(starts)
        self.vel = np.zeros((n, 2))
        self.heading = np.zeros(n)  # radians from +x: the team starts facing +x
        self.active = np.ones(n, dtype=bool)
        self.team_of = np.zeros(n, dtype=np.int64)
        self.beliefs = [BeliefMap(self.grid.shape)]
        self._regrouped()
        start_rc = np.floor(self.xy[:, ::-1]).astype(np.int64)
        self._reach_free = reachable_free(self.grid, start_rc)
        self._n_reach_free = int(self._reach_free.sum())
        self._seen = np.zeros(self.grid.shape, dtype=np.uint8)
        self._own_bits = np.zeros((n, self.grid.shape[0], (self.grid.shape[1] + 7) // 8), dtype=np.uint8)
        self.own_count = np.zeros(n, dtype=np.int64)
        self.n_seen = 0
        self.n_explored = 0
        self._new_cells = np.empty(n * disc_cell_count(self.sensor_cells, self.grid.shape), dtype=np.int64)
        self.travelled = np.zeros(n)
        self.contacts = np.zeros(n, dtype=np.int64)
        self._wp = np.empty((0, 2))
        self._wp_next = np.zeros(n, dtype=np.int64)
        self._wp_end = np.zeros(n, dtype=np.int64)
        self.roles = np.zeros(n, dtype=np.int64)
        self._none_driven = np.zeros(n, dtype=bool)
        self.field_driven = self._none_driven  # moved by a force in the last step
        self.stalled = np.zeros(n, dtype=bool)
        self._stalled_next = np.zeros(n, dtype=bool)
        self._one_team_has_frontier = np.zeros(1, dtype=bool)
        self._hist = np.empty((self._stall_steps, n, 2))
        self._hist[0] = self.xy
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
        self._sense()
        self._share()
        self.series = Series(n, self.grid.to_world)
        self.series.record(self)
        self.view = TeamView(self)
        self.policy.reset(self.view, np.random.default_rng(policy_ss))
        self._wall_start = time.perf_counter()

    def step(self) -> bool:
        """Advance one time step; returns True when the episode has ended."""
        if self.termination is not None:
            return True
        cfg = self.config
        if cfg.losses:
            self._apply_losses()
        action = self.policy.act(self.view)
        self._apply_roles(action)
        self._set_paths(action.paths)
        follow = np.flatnonzero(action.follow & self.active)
        if len(follow):
            follow_paths(self.truth, self.xy, self.vel, self._wp, self._wp_next, self._wp_end, follow,
                         cfg.v_max, cfg.dt, self.resolution, self.contacts, self.travelled, self.heading,
                         self.unicycle, self.turn_rate)
        others = self.active & ~action.follow
        if action.force is not None:
            self.field_driven = others
            force = np.asarray(action.force, dtype=np.float64)
            driven = np.flatnonzero(others)
            for team, belief in enumerate(self.beliefs):
                robots = driven if len(self.beliefs) == 1 else driven[self.team_of[driven] == team]
                if len(robots):
                    integrate_forces(self.truth, belief.known, self.xy, self.vel, force, robots,
                                     float(action.damping), bool(action.guarded), cfg.v_max, cfg.dt,
                                     self.resolution, self.contacts, self.travelled, self.heading,
                                     self.unicycle, self.turn_rate * cfg.dt)
        else:
            force = _NO_FORCE
            self.field_driven = self._none_driven
            self.vel[others] = 0.0
        for team, belief in enumerate(self.beliefs):
            if len(self._members[team]):
                turn_headings(belief.known, self.xy, self.vel, self.heading, action.follow, force, self._wp_next,
                              self._wp_end, self._members[team], self.unicycle, self.turn_rate * cfg.dt)
        self.t = (self.steps + 1) * cfg.dt
        self.steps += 1
        if self._sense() > 0:
            self._last_new_t = self.t
        self._share()
        self._update_stalls()
        self.series.record(self)
        self._check_end(action)
        return self.termination is not None

    def run(self, seed: int = 0, on_step: Callable[["Simulation"], None] | None = None) -> Result:
        """Reset with ``seed`` and step until the episode ends; returns the result."""
        self.reset(seed)
        while not self.step():
            if on_step is not None:
                on_step(self)
        return self.result()

    def result(self) -> Result:
        """The result of the episode so far."""
        return Result.from_sim(self, wall_clock_s=time.perf_counter() - self._wall_start)

    # ------------------------------------------------------------------------ the pieces
    def _sense(self) -> int:
        total_new = 0
        for team, belief in enumerate(self.beliefs):
            robots = self._members[team]
            if len(robots) == 0:
                continue
            n_new, n_seen, n_expl = sense(self.truth, belief.known, self._seen, self._reach_free,
                                          self._own_bits, self.own_count, self.xy, robots,
                                          self.sensor_cells, self._new_cells, self.heading, self.half_fov)
            belief.mark_changed(self._new_cells, n_new)
            self.n_seen += n_seen
            self.n_explored += n_expl
            total_new += n_new
        return total_new

    def _regrouped(self) -> None:
        """After a change of sub-teams or of the active robots: each sub-team's active robots."""
        self._members = [np.flatnonzero(self.active & (self.team_of == team)) for team in range(len(self.beliefs))]
        self.labels = np.where(self.active, self.team_of, -1)

    def _share(self) -> None:
        """Regroup into sub-teams; merged sub-teams unite their maps, split ones copy them."""
        cfg = self.config
        if (math.isinf(cfg.comm_range) and cfg.link_loss == 0.0 and not cfg.walls_block_links
                and len(self.beliefs) == 1 and self.active.any()):
            return  # an unlimited radio keeps one team one (what the regrouping below would find)
        labels = components(self.xy_world, self.active, self.config.comm_range, self._usable_links())
        live = labels >= 0
        if np.array_equal(labels[live], self.team_of[live]) and self._teams_consistent(labels):
            return
        old_users: dict[int, int] = {}
        for lb in np.unique(labels[live]):
            for o in np.unique(self.team_of[labels == lb]):
                old_users[int(o)] = old_users.get(int(o), 0) + 1
        new_beliefs: list[BeliefMap] = []
        for lb in np.unique(labels[live]):
            olds = [int(o) for o in np.unique(self.team_of[labels == lb])]
            base = self.beliefs[olds[0]]
            belief = base if old_users[olds[0]] == 1 else base.copy()
            old_users[olds[0]] -= 1
            for o in olds[1:]:
                belief.merge(self.beliefs[o])
            new_beliefs.append(belief)
        self.beliefs = new_beliefs
        self.team_of = np.where(live, labels, 0)
        self._regrouped()

    def _usable_links(self) -> np.ndarray | None:
        cfg = self.config
        if cfg.link_loss == 0.0 and not cfg.walls_block_links:
            return None
        n = self.n_robots
        usable = pairwise_line_of_sight(self.truth, self.xy) if cfg.walls_block_links else np.ones((n, n), bool)
        if cfg.link_loss > 0.0:
            lost = np.triu(self._link_rng.random((n, n)) < cfg.link_loss, 1)
            usable &= ~(lost | lost.T)
        return usable

    def _teams_consistent(self, labels: np.ndarray) -> bool:
        return len(self.beliefs) == int(labels.max(initial=-1)) + 1

    def _set_paths(self, paths: dict[int, "Route | np.ndarray"]) -> None:
        if not paths:
            return
        keep = [i for i in range(self.n_robots) if i not in paths]
        chunks = [self._wp[self._wp_next[i] : self._wp_end[i]] for i in keep]
        owners = keep + list(paths)
        chunks += [self._path_cells(paths[i]) for i in paths]
        lengths = np.array([len(c) for c in chunks], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        self._wp = np.concatenate(chunks) if chunks else np.empty((0, 2))
        self._wp_next[owners] = starts
        self._wp_end[owners] = starts + lengths

    def _path_cells(self, path: "Route | np.ndarray") -> np.ndarray:
        """Way points in cell coordinates: a route's own, or an array of world metres converted."""
        if isinstance(path, Route) and path._cells is not None:
            return np.asarray(path._cells, dtype=np.float64).reshape(-1, 2)
        metres = path.waypoints if isinstance(path, Route) else path
        return self.grid.to_cell_coords(np.asarray(metres, dtype=np.float64).reshape(-1, 2))

    def _apply_losses(self) -> None:
        for robot, t in self.config.losses:
            if self.active[robot] and self.t >= t - 1e-9:
                self.active[robot] = False
                self.vel[robot] = 0.0
                self.stalled[robot] = False
                self.events.append({"t": round(self.t, 9), "kind": "lost", "robot": int(robot)})
                self._regrouped()

    def _apply_roles(self, action: Action) -> None:
        if action.roles is None:
            return
        roles = np.where(self.active, action.roles, 0)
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

    def _update_stalls(self) -> None:
        k = self.steps % self._stall_steps
        if self.steps >= self._stall_steps:
            if len(self.beliefs) == 1:
                has_frontier = self._one_team_has_frontier
                has_frontier[0] = self.beliefs[0].n_frontier > 0
            else:
                has_frontier = np.array([b.n_frontier > 0 for b in self.beliefs])
            now = self._stalled_next
            if stalled_robots(self.xy, self._hist[k], self.active, self.team_of, has_frontier, self.resolution,
                              self.config.stall_distance, self.stalled, now):
                for i in np.flatnonzero(now & ~self.stalled):
                    self.stalls += 1
                    self._stall_started[i] = self.t
                    self.events.append({"t": round(self.t, 9), "kind": "stall", "robot": int(i)})
                for i in np.flatnonzero(~now & self.stalled):
                    self._stall_total += self.t - self._stall_started[i]
            self._stalled_next, self.stalled = self.stalled, now
        self._hist[k] = self.xy

    def stall_time_total(self) -> float:
        """Summed duration of all stalls so far [s], counting open ones up to now."""
        return self._stall_total + float(np.sum(self.t - self._stall_started[self.stalled]))

    def _no_reachable_frontier(self) -> bool:
        for team, belief in enumerate(self.beliefs):
            robots = self._members[team]
            if len(robots) == 0 or belief.n_frontier == 0:
                continue
            cells = np.floor(self.xy[robots][:, ::-1]).astype(np.int64)
            if self.planner.any_reachable_frontier(belief.known, belief.frontier_bits, cells):
                return False
        return True

    def _check_end(self, action: Action) -> None:
        cfg = self.config
        if not self.active.any():
            self.termination = "failed"
        elif all(b.n_frontier == 0 for b in self.beliefs):
            self.termination = "complete"
        elif action.idle is not None and action.idle[self.active].all() and self._no_reachable_frontier():
            self.termination = "complete"
        elif self.t - self._last_new_t >= cfg.stall_time and self.stalled[self.active].all():
            self.termination = "complete" if self._no_reachable_frontier() else "stalled"
        elif self.t >= cfg.t_max - 1e-9:
            self.termination = "timeout"
