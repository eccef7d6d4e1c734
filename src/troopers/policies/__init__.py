"""Exploration strategies behind one protocol (:class:`~troopers.policies.base.Policy`)."""

from __future__ import annotations

from typing import Any, Callable

from ..errors import ScenarioError
from .base import LEADER, TROOPER, Action, Policy
from .field import PotentialField
from .leader import LeaderTroopers
from .nearest import NearestFrontier

__all__ = ["Action", "Policy", "LEADER", "TROOPER", "STRATEGIES", "make_policy", "strategy_names"]

STRATEGIES: dict[str, Callable[..., Policy]] = {
    "leader": LeaderTroopers,
    "field": PotentialField,
    "nearest": NearestFrontier,
}


def strategy_names() -> list[str]:
    return sorted(STRATEGIES)


def make_policy(name: str, **params: Any) -> Policy:
    """Build a strategy by name; unknown names and parameters raise :class:`ScenarioError`."""
    try:
        factory = STRATEGIES[name]
    except KeyError:
        raise ScenarioError(f"strategy = {name!r}: unknown; choose one of {', '.join(strategy_names())}") from None
    try:
        return factory(**params)
    except TypeError as exc:
        raise ScenarioError(f"strategy {name!r}: {exc}") from None
