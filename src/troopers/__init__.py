"""troopers: multi-robot exploration of unknown environments.

Implements the leader/trooper potential-field method of A. Renzaglia and A. Martinelli,
"Potential field based approach for coordinate exploration with a multi-robot team", IEEE SSRR
2010, with the baselines it is compared against, a fast grid simulator with line-of-sight
sensing, and metrics in simulated time.
"""

from __future__ import annotations

from .api import run
from .errors import MapFormatError, ScenarioError, StartPositionError, TroopersError
from .grid import Grid
from .metrics import Result
from .policies import Action, load_plugin, register_strategy
from .scenario import Scenario, load_scenario, run_scenario
from .sim import SimConfig, Simulation
from .team import Deployment
from .view import Route, TeamView

__version__ = "0.1.0"

__all__ = [
    "Grid", "Result", "Scenario", "SimConfig", "Simulation", "Deployment",
    "run", "load_scenario", "run_scenario",
    "register_strategy", "load_plugin", "Action", "TeamView", "Route",
    "TroopersError", "MapFormatError", "ScenarioError", "StartPositionError",
]
