"""The PettingZoo ``ParallelEnv``: one agent per robot over the simulator's own step.

Agents are ``robot_0``, ``robot_1``, ...; a robot lost to a scenario fault is terminated in the
step it is lost and leaves :attr:`~TroopersParallelEnv.agents`. The episode ends when the
simulator's does: ``complete`` and ``failed`` terminate every agent, ``timeout`` (``t_max``, or
``max_steps``) and ``stalled`` (every robot stalled for ``stall_time``: a cut, not a goal)
truncate them. See :mod:`troopers.env` for the spaces and :mod:`troopers.env.reward` for the
reward.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..scenario import build_simulation
from ..sim import Simulation, check_memory
from .config import EnvConfig
from .drive import CommandRelay, candidate_targets, frontier_path, velocity_force
from .observe import N_CHANNELS, global_state, write_crops
from .render import render_frame
from .reward import AreaCredit

__all__ = ["TroopersParallelEnv", "TERMINAL", "TRUNCATING"]

#: Simulator terminations that terminate the agents, and those that truncate them.
TERMINAL = ("complete", "failed")
TRUNCATING = ("timeout", "stalled")

_FRAME_PIXELS = 400  # an rgb_array frame is scaled up to about this many pixels a side


def env_memory_estimate(config: EnvConfig, sim: Simulation) -> dict[str, int]:
    """Bytes the environment holds beyond its simulation, at most, by what holds them: the
    crops of a step and the observation spaces (the single-agent wrapper's stacked copies
    included), the global state and its space, and the windows of ``individual`` rewards."""
    n, crop, cells = sim.n_robots, config.crop, int(np.prod(sim.world.shape))
    out = {"observation crops and spaces": 6 * n * N_CHANNELS * crop ** sim.dimension + n * config.k_targets * 64,
           "global state and its space": 3 * N_CHANNELS * cells}
    if config.reward == "individual":
        side = 2 * AreaCredit.window_half(sim.world.shape, sim.sensor_cells, sim.config.v_max * sim.config.dt
                                          / sim.resolution) + 1
        out["individual-reward windows"] = n * side ** sim.dimension + 4 * cells
    return out


def check_env_memory(config: EnvConfig, sim: Simulation) -> None:
    """Refuse an environment whose buffers and its simulation's together exceed
    ``TROOPERS_MAX_RUN_BYTES`` (default: 80 % of this machine's memory), before allocating them."""
    estimate = {**sim.memory_estimate(), **env_memory_estimate(config, sim)}
    check_memory(estimate, "this environment", "crop, the team, the map or t_max / dt")


class TroopersParallelEnv(ParallelEnv):
    """Multi-robot exploration as a PettingZoo parallel environment (use :func:`troopers.env.parallel_env`).

    Parameters
    ----------
    config
        The scenario and the environment's settings. Its map may be a 3-D scene: the agents are
        then MAVs, their crops cubes and their velocities and targets three numbers.
    """

    metadata = {"name": "troopers_explore_v0", "render_modes": ["rgb_array"], "is_parallelizable": True,
                "render_fps": 10}

    def __init__(self, config: EnvConfig):
        self.config = config
        self.render_mode = config.render_mode
        self.sim: Simulation = build_simulation(config.scenario)
        self._relay = CommandRelay()
        self.sim.policy = self._relay
        sim = self.sim
        n = sim.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._dim = d = sim.dimension
        self._v_max = float(sim.config.v_max)
        self._dt = float(sim.config.dt)
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self._dt))}  # one frame per step
        self._area = sim.resolution ** d  # of a cell, or the volume of a voxel
        shape = sim.world.shape
        self._shape = np.array(shape, dtype=np.int64)
        self._band = tuple(sim.band) if d == 3 else (0, shape[0] - 1)
        self._extent = max(sim.world.shape) * sim.resolution
        # squares larger than the map split it as the map-sized one does
        self._spacing = max(1, int(round(min(config.target_spacing / sim.resolution, max(sim.world.shape)))))
        check_env_memory(config, sim)
        self._observation_spaces = {a: self._make_observation_space() for a in self.possible_agents}
        self._action_spaces = {a: self._make_action_space() for a in self.possible_agents}
        self.state_space = spaces.Box(0, 1, (N_CHANNELS, *sim.world.shape), np.uint8)
        self._credit = (AreaCredit(sim.world.shape, n, sim.sensor_cells, self._v_max * self._dt / sim.resolution)
                        if config.reward == "individual" else None)
        self._np_random: np.random.Generator | None = None
        self._targets = [np.empty(0, dtype=np.int64) for _ in range(n)]  # offered frontier targets
        self._chosen = np.full(n, -1, dtype=np.int64)  # the target each robot travels to
        self.last_team_reward = 0.0

    # ------------------------------------------------------------------------------ spaces
    def _make_observation_space(self) -> spaces.Dict:
        crop, k = self.config.crop, self.config.k_targets
        d = self._dim
        parts: dict[str, spaces.Space] = {
            "map": spaces.Box(0, 1, (N_CHANNELS, *(crop,) * d), np.uint8),
            "velocity": spaces.Box(-self._v_max, self._v_max, (d,), np.float32),
        }
        if self.config.action == "frontier":
            parts["targets"] = spaces.Box(-1.0, 1.0, (k, d), np.float32)
            parts["action_mask"] = spaces.MultiBinary(k)
        return spaces.Dict(parts)

    def _make_action_space(self) -> spaces.Space:
        if self.config.action == "frontier":
            return spaces.Discrete(self.config.k_targets)
        return spaces.Box(-self._v_max, self._v_max, (self._dim,), np.float32)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_spaces[agent]

    # ------------------------------------------------------------------------------- loop
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode. ``seed`` is the simulator's seed (as ``troopers run --seed``);
        without one, the first episode takes the scenario's seed and later ones seeds drawn from
        a generator seeded by the last seed given, so a sequence of resets is reproducible."""
        if seed is not None:
            self._np_random = np.random.default_rng(seed)
            episode_seed = int(seed)
        elif self._np_random is None:
            self._np_random = np.random.default_rng(self.config.scenario.seed)
            episode_seed = self.config.scenario.seed
        else:
            episode_seed = int(self._np_random.integers(2**31 - 1))
        self.sim.reset(episode_seed)
        self._chosen[:] = -1
        self.agents = list(self.possible_agents)
        self.last_team_reward = 0.0
        live = np.arange(self.sim.n_robots)
        blocked = np.zeros(self.sim.n_robots, dtype=bool)
        return self._observe(live), self._infos(live, blocked)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Apply the agents' actions for one simulator step (a missing action: a velocity
        agent stops, a frontier agent keeps its current path)."""
        self._started()
        if not self.agents:
            raise RuntimeError("the episode is over (no agents left): call reset()")
        sim = self.sim
        live = np.array([self._index[a] for a in self.agents], dtype=np.int64)
        for agent in actions:
            if agent not in self._index:
                raise ValueError(f"action for unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}")
        v_cmd = self._command(actions, live)
        if self._credit is not None:
            self._credit.before_step(sim.beliefs, sim.team_of, sim.cells, sim.active)
        contacts, seen = sim.contacts.copy(), sim.n_seen
        sim.step()

        blocked = np.zeros(sim.n_robots, dtype=bool)
        blocked[live] = sim.contacts[live] > contacts[live]
        if v_cmd is not None:  # the guard or a wall zeroed a commanded velocity component
            blocked[live] |= ((np.abs(v_cmd[live]) > 1e-9) & (sim.vel[live] == 0.0)).any(axis=1) & sim.active[live]
        team_area = (sim.n_seen - seen) * self._area
        penalty = self.config.collision_penalty
        self.last_team_reward = float(team_area - penalty * blocked.sum())
        if self._credit is not None:
            base = self._credit.after_step(sim.beliefs, sim.team_of, sim.cells, sim.active) * self._area
        else:
            base = np.full(sim.n_robots, team_area)
        end = sim.termination
        rewards, terminations, truncations = {}, {}, {}
        for i in live:
            agent = self.possible_agents[i]
            lost = not sim.active[i]
            rewards[agent] = float(base[i] - penalty * blocked[i])
            terminations[agent] = bool(lost or end in TERMINAL)
            truncations[agent] = bool(not lost and end in TRUNCATING)
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        return self._observe(live), rewards, terminations, truncations, self._infos(live, blocked)

    # ---------------------------------------------------------------------------- actions
    def _command(self, actions: dict[str, Any], live: np.ndarray) -> np.ndarray | None:
        """Store the commands in the relay; returns the velocity commands (None for frontier choices)."""
        sim = self.sim
        n = sim.n_robots
        if self.config.action == "velocity":
            d = self._dim
            v_cmd = np.zeros((n, d))
            for i in live:
                a = actions.get(self.possible_agents[i])
                if a is None:
                    continue
                a = np.asarray(a, dtype=np.float64)
                if a.shape != (d,):
                    names = "(vx, vy)" if d == 2 else "(vx, vy, vz)"
                    raise ValueError(f"{self.possible_agents[i]}: a velocity action is {d} numbers {names} [m/s], "
                                     f"got shape {a.shape}")
                v_cmd[i] = np.clip(np.nan_to_num(a, nan=0.0), -self._v_max, self._v_max)
            speed = np.hypot.reduce(v_cmd, axis=1)
            v_cmd *= np.minimum(1.0, self._v_max / np.maximum(speed, 1e-300))[:, None]  # as the speed cap will
            self._relay.command_velocity(velocity_force(v_cmd, sim.vel, self._dt))
            return v_cmd
        follow = np.zeros(n, dtype=bool)
        idle = np.zeros(n, dtype=bool)
        paths: dict[int, Any] = {}
        remaining = sim.path_remaining
        k = self.config.k_targets
        for i in live:
            a = actions.get(self.possible_agents[i])
            if a is None:
                follow[i] = remaining[i] > 0
                continue
            j = int(np.asarray(a).reshape(()))
            if not 0 <= j < k:
                raise ValueError(f"{self.possible_agents[i]}: a frontier action is an index in [0, {k}), got {a!r}")
            offered = self._targets[i]
            if len(offered) == 0:
                idle[i] = True
                continue
            target = int(offered[min(j, len(offered) - 1)])
            if target == self._chosen[i] and remaining[i] > 0:
                follow[i] = True
                continue
            route = frontier_path(sim.view.planning, int(i), target)
            if route is None:
                idle[i] = True
                self._chosen[i] = -1
                paths[int(i)] = np.empty((0, self._dim))
            else:
                follow[i] = True
                self._chosen[i] = target
                paths[int(i)] = route
        self._relay.command_paths(follow, paths, idle)
        return None

    # ------------------------------------------------------------------------ observations
    def _observe(self, agents: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        sim = self.sim
        crop = self.config.crop
        maps = np.zeros((sim.n_robots, N_CHANNELS, *(crop,) * self._dim), dtype=np.uint8)
        flat = maps.reshape(sim.n_robots, N_CHANNELS, -1)  # (a view: the kernel writes the crops flat)
        frontier = self.config.action == "frontier"
        cells = sim.cells
        for team, belief in enumerate(sim.beliefs):
            robots = agents[sim.team_of[agents] == team]
            if len(robots) == 0:
                continue
            mates = np.flatnonzero(sim.active & (sim.team_of == team))
            write_crops(belief.known.reshape(-1), self._shape, belief.frontier_bits,
                        *self._band, cells, robots, mates, crop, flat)
            if frontier:
                for i, t in zip(robots, candidate_targets(belief, cells, robots, self.config.k_targets,
                                                          self._spacing)):
                    self._targets[i] = t
        vel = np.clip(sim.vel, -self._v_max, self._v_max).astype(np.float32)
        out = {}
        for i in agents:
            obs = {"map": maps[i], "velocity": vel[i]}
            if frontier:
                obs.update(self._target_features(int(i)))
            out[self.possible_agents[i]] = obs
        return out

    def _target_features(self, i: int) -> dict[str, np.ndarray]:
        """The offered targets' offsets from the robot (metres over the map's longer side) and the mask."""
        sim = self.sim
        k = self.config.k_targets
        t = self._targets[i]
        offsets = np.zeros((k, self._dim), dtype=np.float32)
        mask = np.zeros(k, dtype=np.int8)
        if len(t):
            d = np.stack(np.unravel_index(t, sim.world.shape)[::-1], axis=1) + 0.5 - sim.cells[i]
            offsets[: len(t)] = np.clip(d * sim.resolution / self._extent, -1.0, 1.0)
            mask[: len(t)] = 1
        return {"targets": offsets, "action_mask": mask}

    def _infos(self, agents: np.ndarray, blocked: np.ndarray) -> dict[str, dict[str, Any]]:
        sim = self.sim
        explored = float(sim.series.explored[-1])
        return {self.possible_agents[i]: {"t": float(sim.t), "explored_fraction": explored,
                                          "blocked": bool(blocked[i]), "termination": sim.termination}
                for i in agents}

    # ------------------------------------------------------------------------------ views
    def _started(self) -> None:
        if self.sim.seed is None:
            raise RuntimeError("the environment has not been reset yet: call reset() first")

    def state(self) -> np.ndarray:
        """The global view for a central critic (:func:`~troopers.env.observe.global_state`)."""
        self._started()
        return global_state(self.sim.beliefs, self.sim.cells, self.sim.active)

    def render(self) -> np.ndarray | None:
        """An RGB frame (``uint8 (rows, cols, 3)``; a 3-D scene's top view) with
        ``render_mode="rgb_array"``, else None."""
        if self.render_mode is None:
            warnings.warn("render() called with render_mode=None; make the env with render_mode='rgb_array'",
                          stacklevel=2)
            return None
        self._started()
        sim = self.sim
        return render_frame(sim, max(1, math.ceil(_FRAME_PIXELS / max(sim.world.shape[-2:]))))

    def close(self) -> None:
        """Nothing to release (kept for the API)."""
