"""troopers: multi-robot exploration of unknown environments.

Implements the leader/trooper potential-field method of A. Renzaglia and A. Martinelli,
"Potential field based approach for coordinate exploration with a multi-robot team", IEEE SSRR
2010, with the baselines it is compared against, a fast grid simulator with line-of-sight
sensing, and metrics in simulated time.

The names below are imported on first use (PEP 562), so that ``import troopers`` and the
command line's ``--help`` start at once; the simulator's numeric stack loads when it is needed.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_EXPORTS = {
    "run": "api",
    "TroopersError": "errors", "MapFormatError": "errors", "ScenarioError": "errors",
    "StartPositionError": "errors", "StrategyError": "errors",
    "Grid": "grid",
    "Result": "metrics",
    "Action": "policies", "load_plugin": "policies", "register_strategy": "policies",
    "Scenario": "scenario", "load_scenario": "scenario", "run_scenario": "scenario",
    "SimConfig": "params", "Simulation": "sim",
    "Deployment": "team",
    "Route": "view", "TeamView": "view",
    "run_to_folder": "run_folder",
}

__all__ = [
    "Grid", "Result", "Scenario", "SimConfig", "Simulation", "Deployment",
    "run", "load_scenario", "run_scenario", "run_to_folder",
    "register_strategy", "load_plugin", "Action", "TeamView", "Route",
    "TroopersError", "MapFormatError", "ScenarioError", "StartPositionError", "StrategyError",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
    elif not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        value = importlib.import_module(f".{name}", __name__)  # a submodule: troopers.maps, ...
    else:
        raise AttributeError(f"module 'troopers' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


if TYPE_CHECKING:
    from .api import run
    from .errors import MapFormatError, ScenarioError, StartPositionError, StrategyError, TroopersError
    from .grid import Grid
    from .metrics import Result
    from .policies import Action, load_plugin, register_strategy
    from .run_folder import run_to_folder
    from .scenario import Scenario, load_scenario, run_scenario
    from .sim import SimConfig, Simulation
    from .team import Deployment
    from .view import Route, TeamView
