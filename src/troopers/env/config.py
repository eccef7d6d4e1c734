"""The settings of an RL environment: a scenario plus what the agents see, do and earn.

Everything is checked when built; a bad value raises :class:`~troopers.errors.ScenarioError`
naming the key, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ScenarioError, cut
from ..scenario import DEFAULT_SCENARIO, Scenario, load_scenario

__all__ = ["EnvConfig", "make_config", "ACTIONS", "REWARDS", "RENDER_MODES", "SCENARIO_KEYS", "MAX_CROP",
           "MAX_K_TARGETS"]

ACTIONS = ("velocity", "frontier")
REWARDS = ("shared", "individual")
RENDER_MODES = (None, "rgb_array")

#: The largest crop side [cells]: a 1024 x 1024 crop is 5 MiB a robot and step, and covers 51 m of a
#: map of 5 cm cells (the whole map is :meth:`~troopers.env.parallel.TroopersParallelEnv.state`).
MAX_CROP = 1024
#: The most frontier targets an agent may be offered (the size of its ``Discrete`` action).
MAX_K_TARGETS = 1024

#: Scenario fields an environment accepts as keyword arguments (the env's agents are the strategy).
SCENARIO_KEYS = tuple(f.name for f in dataclasses.fields(Scenario) if f.name not in ("params", "source", "strategy", "plugins"))


def _int_at_least(name: str, value: Any, low: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ScenarioError(f"{name} = {cut(value)}: must be an integer >= {low}")
    return value


def _int_in(name: str, value: Any, low: int, high: int, unit: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise ScenarioError(f"{name} = {cut(value)}: must be an integer from {low} to {high} ({unit})")
    return value


def _choice(name: str, value: Any, allowed: tuple) -> Any:
    if value not in allowed:
        raise ScenarioError(f"{name} = {value!r}: choose one of {', '.join(repr(a) for a in allowed)}")
    return value


@dataclass(frozen=True)
class EnvConfig:
    """What an environment is built from (see :func:`troopers.env.parallel_env`).

    Attributes
    ----------
    scenario
        Map, team, faults and simulator settings; its ``seed`` is the first episode's seed.
    crop
        Side of the ego-centric map crop [cells], 1 to :data:`MAX_CROP` (1024).
    action
        ``"velocity"`` (a desired velocity [m/s]) or ``"frontier"`` (one of the ``k_targets``
        closest frontier targets, reached along a planned path).
    k_targets
        Frontier targets offered to an agent (``action="frontier"``), 1 to :data:`MAX_K_TARGETS` (1024).
    target_spacing
        Size [m] of the squares that split the frontier into targets (``action="frontier"``).
    reward
        ``"shared"`` or ``"individual"`` (see :mod:`troopers.env.reward`).
    collision_penalty
        Subtracted from an agent's reward in every step its move was blocked (a wall contact,
        or the guard stopping it short of a cell its map does not know free).
    render_mode
        None or ``"rgb_array"``.
    """

    scenario: Scenario = DEFAULT_SCENARIO
    crop: int = 64
    action: str = "velocity"
    k_targets: int = 4
    target_spacing: float = 1.0
    reward: str = "shared"
    collision_penalty: float = 0.1
    render_mode: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, Scenario):
            raise ScenarioError(f"scenario = {self.scenario!r}: must be a troopers.Scenario, a file or a ready name")
        _int_in("crop", self.crop, 1, MAX_CROP, "cells")
        _choice("action", self.action, ACTIONS)
        _int_in("k_targets", self.k_targets, 1, MAX_K_TARGETS, "targets")
        _choice("reward", self.reward, REWARDS)
        _choice("render_mode", self.render_mode, RENDER_MODES)
        for name in ("target_spacing", "collision_penalty"):
            value = getattr(self, name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and (value > 0 if name == "target_spacing" else value >= 0)):
                bound = "> 0 (metres)" if name == "target_spacing" else ">= 0"
                raise ScenarioError(f"{name} = {cut(value)}: must be a finite number {bound}")

    @property
    def max_steps(self) -> int:
        """Steps until the episode is truncated by the scenario's ``t_max``."""
        return int(math.ceil(self.scenario.t_max / self.scenario.dt - 1e-9))


_ENV_KEYS = tuple(f.name for f in dataclasses.fields(EnvConfig) if f.name != "scenario")


def make_config(scenario: Scenario | str | Path | None = None, *, max_steps: int | None = None,
                **kwargs: Any) -> EnvConfig:
    """An :class:`EnvConfig` from a scenario (object, file, ready name or None for the default)
    and keyword arguments: environment settings (``crop``, ``action``, ...) and scenario fields
    (``map``, ``robots``, ``seed``, ``t_max``, ``losses``, ...).

    ``max_steps`` sets ``t_max = max_steps * dt``. A new ``map`` without ``starts`` deploys the
    team at the map's most open point.

    Examples
    --------
    >>> cfg = make_config(map="open", robots=2, crop=32, max_steps=50)
    >>> cfg.scenario.robots, cfg.crop, cfg.max_steps
    (2, 32, 50)
    >>> make_config(crop=0)
    Traceback (most recent call last):
    ...
    troopers.errors.ScenarioError: crop = 0: must be an integer from 1 to 1024 (cells)
    """
    if scenario is None:
        base = DEFAULT_SCENARIO
    elif isinstance(scenario, Scenario):
        base = scenario
    elif isinstance(scenario, (str, Path)):
        base = load_scenario(scenario)
    else:
        raise ScenarioError(f"scenario = {scenario!r}: must be a troopers.Scenario, a file or a ready name")
    env_kw = {k: kwargs.pop(k) for k in list(kwargs) if k in _ENV_KEYS}
    if "strategy" in kwargs:
        raise ScenarioError("strategy: the environment's agents drive the robots; a strategy has no effect here")
    for key in kwargs:
        if key not in SCENARIO_KEYS:
            raise ScenarioError(f"unknown environment setting {key!r}; allowed: "
                                f"{', '.join(sorted(_ENV_KEYS + SCENARIO_KEYS + ('max_steps', 'scenario')))}")
    if max_steps is not None:
        _int_at_least("max_steps", max_steps, 1)
        if "t_max" in kwargs:
            raise ScenarioError("give max_steps or t_max, not both")
        dt = kwargs.get("dt", base.dt)
        if isinstance(dt, (int, float)) and not isinstance(dt, bool):  # else the scenario refuses dt
            try:
                t_max = float(max_steps * dt)
            except OverflowError:
                t_max = math.inf
            if not math.isfinite(t_max):
                raise ScenarioError(f"max_steps = {cut(max_steps)}: too many steps (max_steps * dt is no finite time)")
            kwargs["t_max"] = t_max
    scen = base.with_overrides(kwargs)
    return EnvConfig(scenario=scen, **env_kw)
