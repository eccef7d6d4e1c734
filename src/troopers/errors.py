"""One hierarchy for every error a user can cause.

The command line turns any :class:`TroopersError` into one clear message and exit code 2.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TroopersError", "MapFormatError", "ScenarioError", "StartPositionError", "ReplayError", "StrategyError", "cut", "cut_text",
           "interruption_behind", "failed_run_text"]


def cut(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters: a message never prints a whole huge value.

    >>> cut("x" * 100, 10)
    "'xxxxxx..."
    """
    return cut_text(repr(value), limit)


def cut_text(text: str, limit: int = 300) -> str:
    """``text`` on one line, cut to ``limit`` characters."""
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class TroopersError(Exception):
    """Base class of errors caused by bad input (a file, a parameter, a position)."""


class MapFormatError(TroopersError):
    """A map file is missing, malformed, or describes no usable map."""


class ScenarioError(TroopersError):
    """A scenario or parameter value is invalid (names the key and what is allowed)."""


class StartPositionError(TroopersError):
    """A robot would start inside a wall, outside the map, or nowhere free."""


class ReplayError(TroopersError):
    """A run folder cannot be replayed, or its replay does not give the recorded run."""


class StrategyError(TroopersError):
    """A strategy raised, or returned an action the simulator cannot use (names the strategy,
    its file and the step)."""


def interruption_behind(exc: BaseException) -> BaseException | None:
    """The interrupt (Ctrl-C, SIGTERM: a ``BaseException`` that is no ``Exception``) behind
    ``exc``, if any: compiled kernels report one as a ``SystemError`` caused by it."""
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        if not isinstance(cause, Exception):
            return cause
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return None


def failed_run_text(exc: Exception) -> str:
    """The one line a sweep or comparison records for a run that raised ``exc``; the interrupt
    behind it, if any, is raised instead (an interrupted run is no result)."""
    stop = interruption_behind(exc)
    if stop is not None:
        raise stop from None
    import traceback

    return traceback.format_exception_only(type(exc), exc)[-1].strip()
