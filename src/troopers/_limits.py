"""Limits that keep a run from hanging or exhausting memory, each raised by an environment variable."""

from __future__ import annotations

import os

from .errors import ScenarioError, cut

__all__ = ["env_limit"]


def env_limit(name: str, default: int) -> int:
    """The whole number >= 1 in the environment variable ``name``, or ``default`` when unset."""
    text = os.environ.get(name)
    if text is None:
        return default
    try:
        value = int(float(text))
    except ValueError:
        value = 0
    if value < 1:
        raise ScenarioError(f"{name} = {cut(text)}: must be a whole number >= 1")
    return value
