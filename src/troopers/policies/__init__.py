"""Exploration strategies behind one protocol (:class:`~troopers.protocol.Policy`), and the
registry that names them (:mod:`troopers.policies.registry`)."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

from ..errors import ScenarioError
from ..fields import FieldParams
from ..protocol import LEADER, TROOPER, Action, Policy
from .field import PotentialField
from .leader import LeaderTroopers
from .nearest import NearestFrontier
from .planned import FrontierChaser, PlannedTeam, frontier_targets
from .random_frontier import RandomFrontier
from .registry import broken, factories, factory_for, load_plugin, register_strategy
from .team import CoordinatedLeaders
from .utility import CoordinatedUtility

__all__ = ["Action", "Policy", "LEADER", "TROOPER", "BUILTIN_STRATEGIES", "FrontierChaser", "PlannedTeam", "frontier_targets",
           "register_strategy", "load_plugin", "make_policy", "strategy_names", "strategy_parameters"]

#: The strategies that ship with troopers.
BUILTIN_STRATEGIES = {"leader": LeaderTroopers, "field": PotentialField, "nearest": NearestFrontier,
                      "utility": CoordinatedUtility, "random": RandomFrontier, "troopers": CoordinatedLeaders}
for _name, _factory in BUILTIN_STRATEGIES.items():
    register_strategy(_name)(_factory)


def strategy_names() -> list[str]:
    """The names of every registered strategy, sorted."""
    return sorted(factories())


def _factory(name: str, dimension: int = 2) -> Any:
    found = factory_for(name, dimension)
    if found is None:
        why = broken(name)
        raise ScenarioError(f"strategy = {name!r}: " + (why if why else
                            f"unknown; choose one of {', '.join(strategy_names())} (or load a plugin)"))
    return found


def make_policy(name: str, dimension: int = 2, **params: Any) -> Policy:
    """Build a strategy by name for runs in ``dimension`` (2: planar maps, 3: voxel scenes;
    :func:`~troopers.policies.registry.factory_for`); unknown names and parameters raise
    :class:`ScenarioError`."""
    factory = _factory(name, dimension)
    allowed = strategy_parameters(name, dimension)
    for key in params:
        if key not in allowed:
            raise ScenarioError(
                f"strategy {name!r} has no parameter {key!r}; "
                + (f"its parameters: {', '.join(allowed)}" if allowed else "it takes none")
            )
    try:
        policy = factory(**params)
    except ScenarioError:
        raise
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"strategy {name!r}: {exc}") from None
    if not callable(getattr(policy, "act", None)) or not callable(getattr(policy, "reset", None)):
        raise ScenarioError(f"strategy {name!r}: its factory returned {type(policy).__name__}, "
                            "which has no reset(view, rng) and act(view) methods")
    return policy


def strategy_parameters(name: str, dimension: int = 2) -> list[str]:
    """The parameter names a strategy accepts in ``dimension``: its factory's keyword parameters;
    where it takes ``**kwargs``, those of the class it extends (it passes them on), and at the end
    of that chain the potential field's (:class:`~troopers.fields.FieldParams`)."""
    factory = _factory(name, dimension)
    chain = [c.__init__ for c in factory.__mro__ if "__init__" in vars(c)] if inspect.isclass(factory) else [factory]
    names: list[str] = []
    for function in chain:
        params = inspect.signature(function).parameters.values()
        names += [p.name for p in params if p.name not in ("self", "params", "field") and p.name not in names
                  and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
            return names
    return names + [f.name for f in dataclasses.fields(FieldParams) if f.name not in names]
