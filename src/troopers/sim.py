"""The episode loop: ``reset(seed)`` -> ``step()`` ... -> :class:`~troopers.metrics.Result`.

Each step runs decide -> move -> sense -> share -> measure (docs/architecture.md). Only this module
changes the state; policies read a :class:`~troopers.view.TeamView` of it. Termination reasons (docs/model.md):

``complete``
    no reachable frontier is left in any sub-team's map;
``stalled``
    every robot is stalled and no new cell has become known for ``stall_time``;
``timeout``
    ``t >= t_max``;
``failed``
    every robot is lost.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from ._limits import env_limit
from .belief import BeliefMap
from .errors import ScenarioError
from .grid import Grid
from .loop import TeamLoop
from .motion import PlanarMotion
from .params import SimConfig, sensor_spec
from .planning import Planner
from .protocol import Policy
from .sensing import PlanarSensor, disc_cell_count
from .team import Deployment, deploy, reachable_free
from .view import Planning

__all__ = ["SimConfig", "Simulation", "memory_estimate", "check_memory", "gib"]




def memory_estimate(shape: tuple[int, int], robots: int, sensor_cells: float, steps: int) -> dict[str, int]:
    """Bytes a run will hold at most, by what holds them: the maps (ground truth, a belief per
    sub-team, the planner's buffers), each robot's own sensed cells (a bit per cell), the scan
    buffers and the per-step history of ``steps`` steps (positions, roles, sub-teams, time, coverage)."""
    cells = shape[0] * shape[1]
    return {"maps and planner buffers": cells * (1 + 1 + 1 + 1 + 8 + 4 + 8) + robots * cells,
            "each robot's sensed cells": robots * shape[0] * ((shape[1] + 7) // 8),
            "scan buffers": robots * 8 * disc_cell_count(sensor_cells, shape),
            "per-step history": (steps + 1) * (robots * (16 + 8 + 1 + 4) + 16)}


def gib(size: float) -> str:
    """A byte count in GiB, short however large it is.

    >>> gib(3 * 2**30), gib(1e300)
    ('3.0 GiB', '9.3e+290 GiB')
    """
    value = size / 2**30
    return f"{value:.1f} GiB" if value < 1e6 else f"{value:.1e} GiB"


def check_memory(estimate: dict[str, int], what: str = "this run",
                 fix: str = "the map, the sensor range, the team or t_max / dt") -> None:
    """Refuse ``what`` (a run, an environment) whose :func:`memory_estimate` exceeds
    ``TROOPERS_MAX_RUN_BYTES`` (default: 80 % of this machine's memory), naming what takes the
    most and what to reduce (``fix``)."""
    try:
        physical = int(0.8 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # no such figure on this system: no default limit
        physical = 1 << 62
    limit = env_limit("TROOPERS_MAX_RUN_BYTES", physical)
    total = sum(estimate.values())
    if total > limit:
        worst = max(estimate, key=estimate.__getitem__)
        raise ScenarioError(f"{what} would need about {gib(total)} ({worst}: {gib(estimate[worst])}), "
                            f"more than the {gib(limit)} allowed; reduce {fix} (or set TROOPERS_MAX_RUN_BYTES)")


class Simulation(TeamLoop):
    """A team exploring a ground-truth map with a policy.

    Parameters
    ----------
    grid
        The ground truth.
    deployment
        Where the team starts (resolved with the seed at :meth:`reset`).
    policy
        The strategy (see :mod:`troopers.policies`).
    config
        Simulator settings.

    Examples
    --------
    >>> from troopers.maps import builtin_map
    >>> from troopers.policies import make_policy
    >>> sim = Simulation(builtin_map("open"), Deployment(((1.0, 1.0),), robots=2), make_policy("nearest"))
    >>> result = sim.run(seed=1)
    >>> result.summary["termination"], result.summary["explored_fraction"] > 0.99
    ('complete', True)
    """

    def __init__(self, grid: Grid, deployment: Deployment, policy: Policy, config: SimConfig | None = None):
        self.grid = grid
        self.deployment = deployment
        self.policy = policy
        self.config = config or SimConfig()
        self.n_robots = deployment.robots
        self.resolution = grid.resolution
        # a sensor that reaches past the whole map senses what one reaching its diagonal does
        self.sensor_cells = min(self.config.sensor_range / grid.resolution, math.hypot(*grid.shape) + 2.0)
        self.truth = grid.occupied.astype(np.int8)
        self.planner = Planner(grid.shape)
        self.sensor = PlanarSensor(self.sensor_cells, math.radians(self.config.sensor_fov) / 2)  # pi: omnidirectional
        self.motion = PlanarMotion(self.config.kinematics == "unicycle", math.radians(self.config.turn_rate))
        for robot, _ in self.config.losses:
            if robot >= self.n_robots:
                raise ScenarioError(f"lose {robot}@...: there are only {self.n_robots} robots (0-{self.n_robots - 1})")
        # a stall window longer than the mission never closes: no longer a buffer than the mission
        self._stall_steps = max(1, min(int(round(self.config.stall_time / self.config.dt)), self.max_steps + 1))
        check_memory(self.memory_estimate())
        self.seed: int | None = None
        self.scenario: Any = None  # the Scenario it was built from, if any (a run's manifest.json)

    @property
    def yaw(self) -> np.ndarray:
        """The headings [rad] (a planar robot's heading is its yaw; its pitch is 0)."""
        return self.heading

    @property
    def pitch(self) -> np.ndarray:
        """The pitches [rad]: 0 in the plane."""
        return self._level

    @property
    def world(self) -> Grid:
        """The ground truth (the world of :class:`~troopers.view.TeamView`)."""
        return self.grid

    @property
    def xy_world(self) -> np.ndarray:
        """Robot positions in world metres."""
        return self.grid.to_world(self.xy)

    def memory_estimate(self) -> dict[str, int]:
        return {**memory_estimate(self.grid.shape, self.n_robots, self.sensor_cells, self.max_steps),
                **self._exchange_memory(self.grid.shape[0] * self.grid.shape[1])}

    # -------------------------------------------------------------- what the plane gives the reset
    def _deploy(self, rng: np.random.Generator) -> None:
        n = self.n_robots
        self.xy = self.grid.to_cell_coords(deploy(self.grid, self.deployment, rng))
        self.vel = np.zeros((n, 2))
        self.heading = np.zeros(n)  # radians from +x: the team starts facing +x
        self._level = np.zeros(n)  # (the pitches)

    def _fresh_maps(self) -> None:
        n, shape = self.n_robots, self.grid.shape
        self.beliefs = [BeliefMap(shape)]
        self._reach = reachable_free(self.grid, np.floor(self.xy[:, ::-1]).astype(np.int64))
        self._seen = np.zeros(shape, dtype=np.uint8)
        self._own_bits = np.zeros((n, shape[0], (shape[1] + 7) // 8), dtype=np.uint8)
        self._new_cells = np.empty(n * disc_cell_count(self.sensor_cells, shape), dtype=np.int64)

    def _summary_head(self) -> dict[str, Any]:
        return {"strategy": self.policy.name, "map": self.grid.name, "seed": self.seed, "robots": self.n_robots,
                "sensor_range": self.config.sensor_range, "sensor": sensor_spec(self.config.sensor_fov),
                "kinematics": self.config.kinematics}

    # ------------------------------------------------------------- what the plane gives the loop
    def _cells(self) -> np.ndarray:
        return self.xy

    def _metres(self) -> np.ndarray:
        return self.xy_world

    def _planning_service(self) -> Planning:
        return Planning(self)

