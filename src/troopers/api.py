"""The one-call Python entry point: ``troopers.run(scenario_or_path, **overrides)``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .metrics import Result
from .scenario import DEFAULT_SCENARIO, Scenario, load_scenario, run_scenario

__all__ = ["run"]

def run(scenario: Scenario | str | Path | None = None, **overrides: Any) -> Result:
    """Run one mission and return its :class:`~troopers.metrics.Result`.

    Parameters
    ----------
    scenario
        A :class:`~troopers.scenario.Scenario`, the path of a scenario file, or None for the
        built-in default scenario.
    **overrides
        Settings (``map``, ``robots``, ``strategy``, ``seed``, ``sensor_range``, ...: the names of
        ``docs/parameters.md``) or parameters of the strategy (``k_att``, ``r_lead``, ...), by
        the rule of :meth:`~troopers.scenario.Scenario.with_overrides`; everything is validated.

    Examples
    --------
    >>> import troopers
    >>> r = troopers.run(map="open", robots=2, strategy="nearest", seed=1)
    >>> r.termination, r.explored_fraction >= 0.99, r.wall_contacts
    ('complete', True, 0)
    >>> troopers.run(robots=3, strategy="leader", k_att=1.5, t_max=5.0).termination
    'timeout'
    """
    if scenario is None:
        base = DEFAULT_SCENARIO
    elif isinstance(scenario, Scenario):
        base = scenario
    else:
        base = load_scenario(scenario)
    return run_scenario(base.with_overrides(overrides))
