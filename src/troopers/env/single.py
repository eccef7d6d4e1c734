"""The Gymnasium single-agent wrapper: the whole team as one agent, over the parallel env.

The agent sees every robot's observation stacked along a leading robot axis (a one-robot
scenario gives a single-robot agent) and commands all robots at once; its reward is the team's:
the area that became known to the team in the step less ``collision_penalty`` per blocked robot
(:mod:`troopers.env.reward`). A lost robot's slot keeps its last observation with
``active = 0``, and its commands are ignored.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import ScenarioError
from ..scenario import Scenario
from .config import make_config
from .parallel import TERMINAL, TRUNCATING, TroopersParallelEnv

if TYPE_CHECKING:
    from ..sim import Simulation

__all__ = ["TroopersGymEnv"]


def _stacked(space: spaces.Space, n: int) -> spaces.Space:
    """``space`` with a leading axis of ``n``."""
    if isinstance(space, spaces.Box):
        return spaces.Box(np.broadcast_to(space.low, (n, *space.shape)), np.broadcast_to(space.high, (n, *space.shape)),
                          (n, *space.shape), space.dtype)
    if isinstance(space, spaces.MultiBinary):
        return spaces.MultiBinary((n, *np.atleast_1d(space.n)))
    raise TypeError(f"cannot stack {space!r}")


class TroopersGymEnv(gym.Env):
    """Multi-robot exploration with the team as one Gymnasium agent (use :func:`troopers.env.gym_env`).

    Parameters
    ----------
    scenario
        A :class:`~troopers.Scenario`, a scenario file or ready name, or None (the default scenario).
    render_mode
        None or ``"rgb_array"``.
    **kwargs
        Environment settings and scenario fields, as for :func:`troopers.env.parallel_env`
        (except ``reward``: the one agent gets the team's reward).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: Scenario | str | Path | None = None, render_mode: str | None = None, **kwargs: Any):
        if "reward" in kwargs:
            raise ScenarioError("reward: the single agent of gym_env gets the team's reward; "
                                "choose 'shared' or 'individual' with parallel_env")
        self.env = TroopersParallelEnv(make_config(scenario, render_mode=render_mode, **kwargs))
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.env.metadata["render_fps"]}
        n = len(self.env.possible_agents)
        one = self.env.observation_space(self.env.possible_agents[0])
        self.observation_space = spaces.Dict({**{k: _stacked(s, n) for k, s in one.spaces.items()},
                                              "active": spaces.MultiBinary(n)})
        act = self.env.action_space(self.env.possible_agents[0])
        if isinstance(act, spaces.Discrete):
            self.action_space = spaces.MultiDiscrete(np.full(n, act.n, dtype=np.int64))
        else:
            self.action_space = _stacked(act, n)
        self._last: dict[str, dict[str, np.ndarray]] = {}

    @property
    def sim(self) -> "Simulation":
        """The :class:`~troopers.sim.Simulation` underneath."""
        return self.env.sim

    def _observation(self, obs: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        self._last.update(obs)
        agents = self.env.possible_agents
        out = {k: np.stack([self._last[a][k] for a in agents]) for k in self._last[agents[0]]}
        out["active"] = self.env.sim.active.astype(np.int8)
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        obs, _ = self.env.reset(seed=seed, options=options)
        self._last = {}
        return self._observation(obs), self._info()

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        action = np.asarray(action)
        if action.shape[:1] != (len(self.env.possible_agents),):
            raise ValueError(f"the action has one row per robot ({len(self.env.possible_agents)}), "
                             f"got shape {action.shape}")
        index = self.env._index
        obs, _, _, _, _ = self.env.step({a: action[index[a]] for a in self.env.agents})
        end = self.env.sim.termination
        return (self._observation(obs), self.env.last_team_reward, end in TERMINAL, end in TRUNCATING,
                self._info())

    def _info(self) -> dict[str, Any]:
        sim = self.env.sim
        return {"t": float(sim.t), "explored_fraction": float(sim.series.explored[-1]),
                "termination": sim.termination}

    def render(self) -> np.ndarray | None:
        return self.env.render()

    def close(self) -> None:
        self.env.close()
