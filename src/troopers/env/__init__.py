"""Reinforcement-learning environments on the standard APIs, over the simulator's own loop.

:func:`parallel_env` is a PettingZoo ``ParallelEnv`` with one agent per robot (``robot_0``,
``robot_1``, ...); :func:`gym_env` a Gymnasium ``Env`` with the whole team as one agent,
registered as :data:`ENV_ID` (``gymnasium.make("troopers/Explore-v0", ...)`` once this package is
imported, or ``gymnasium.make("troopers.env:troopers/Explore-v0", ...)``). Both take a
:class:`~troopers.Scenario` (or a scenario file, a ready name, or None for the default) and
keyword arguments: scenario fields (``map``, ``robots``, ``seed``, ``t_max``, ``losses``, ...)
and the environment's settings (:class:`~troopers.env.config.EnvConfig`).

A map that names a 3-D scene makes the agents MAVs: their crops are cubes, their velocities and
targets have three components and the reward is the newly known volume (docs/rl.md).

Spaces of one agent (``C`` = 5 channels, :mod:`troopers.env.observe`):

* observation ``Dict(map=Box(0, 1, (C, crop, crop), uint8), velocity=Box(-v_max, v_max, (2,),
  float32))``; with ``action="frontier"`` also ``targets=Box(-1, 1, (k, 2), float32)`` (the
  offered targets' offsets, metres over the map's longer side) and ``action_mask=MultiBinary(k)``;
* action ``Box(-v_max, v_max, (2,), float32)``, a desired velocity [m/s], or with
  ``action="frontier"`` ``Discrete(k)``: the index of a target among the ``k`` closest
  (:mod:`troopers.env.drive`).

Needs the ``rl`` extra: ``pip install 'troopers[rl]'`` (gymnasium, pettingzoo).

Examples
--------
>>> from troopers.env import parallel_env
>>> env = parallel_env(map="open", robots=2, crop=16, max_steps=20)
>>> obs, infos = env.reset(seed=1)
>>> env.agents, obs["robot_0"]["map"].shape
(['robot_0', 'robot_1'], (5, 16, 16))
>>> obs, rewards, terminations, truncations, infos = env.step({a: [0.5, 0.0] for a in env.agents})
>>> sorted(rewards)
['robot_0', 'robot_1']
"""

from __future__ import annotations

try:
    import gymnasium
    import pettingzoo  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError(f"troopers.env needs the rl extra: pip install 'troopers[rl]' ({exc})") from exc

from pathlib import Path
from typing import Any

from ..scenario import Scenario
from .config import EnvConfig, make_config
from .parallel import TroopersParallelEnv
from .single import TroopersGymEnv

__all__ = ["parallel_env", "gym_env", "ENV_ID", "EnvConfig", "TroopersParallelEnv", "TroopersGymEnv"]

#: The Gymnasium id of :func:`gym_env`.
ENV_ID = "troopers/Explore-v0"


def parallel_env(scenario: Scenario | str | Path | None = None, **kwargs: Any) -> TroopersParallelEnv:
    """The PettingZoo parallel environment of ``scenario`` with ``kwargs`` applied.

    Parameters
    ----------
    scenario
        A :class:`~troopers.Scenario`, a scenario file or ready name, or None (the default).
    **kwargs
        Scenario fields (``map``, ``robots``, ``seed``, ``t_max``, ``losses``, ...), ``max_steps``
        (sets ``t_max = max_steps * dt``), and the settings of
        :class:`~troopers.env.config.EnvConfig`: ``crop`` (64), ``action`` (``"velocity"`` or
        ``"frontier"``), ``k_targets`` (4), ``target_spacing`` (1 m), ``reward`` (``"shared"``
        or ``"individual"``), ``collision_penalty`` (0.1), ``render_mode`` (None or
        ``"rgb_array"``). Bad values raise :class:`~troopers.errors.ScenarioError`.
    """
    return TroopersParallelEnv(make_config(scenario, **kwargs))


def gym_env(scenario: Scenario | str | Path | None = None, **kwargs: Any) -> TroopersGymEnv:
    """The Gymnasium environment (the team as one agent) of ``scenario`` with ``kwargs``
    applied, as for :func:`parallel_env` (except ``reward``)."""
    return TroopersGymEnv(scenario, **kwargs)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="troopers.env.single:TroopersGymEnv")
