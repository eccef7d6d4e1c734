"""A :class:`~troopers.scenario.Scenario` whose map is a voxel scene: a MAV run in 3-D.

The scenario file and the command line are those of the plane; a map that names a 3-D scene
(``gen:city:SEED[:key=value...]`` or a voxel file, :func:`~troopers.space.voxel_file.is_scene_spec`)
makes the run a :class:`~troopers.space.sim.SpaceSimulation`. What changes:

- ``team.sensor``: ``omni`` (all around: 360 x 180 degrees), ``cone:H`` (H degrees across, the
  vertical field :data:`~troopers.params.V_FOV_DEFAULT`) or ``cone:HxV``;
- ``team.start`` / ``team.starts``: points ``[x, y, z]`` in metres, or ``[x, y]`` at the default
  altitude (one voxel above the flight band's floor); none: the scene's default start
  (:func:`~troopers.space.world.default_start`);
- ``team.kinematics`` must be ``holonomic`` (MAVs are points), ``team.turn_rate`` limits the yaw and
  the pitch, and ``strategy.name`` names a strategy that runs in 3-D (every built-in one, or a
  plugin's), with its parameters.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ScenarioError, cut
from ..params import parse_sensor
from ..policies import make_policy

if TYPE_CHECKING:
    from ..scenario import Scenario
    from .sim import SpaceSimulation
    from .world import VoxelWorld

__all__ = ["check_space_scenario", "build_space_simulation"]



def check_space_scenario(scenario: "Scenario", where: str = "") -> None:
    """Check what a 3-D run needs of ``scenario`` without loading the scene; errors name the key."""
    if scenario.kinematics != "holonomic":
        raise ScenarioError(f"{where}team.kinematics = {cut(scenario.kinematics)}: MAVs in 3-D are holonomic "
                            "points; leave it out (or holonomic)")
    if not math.isfinite(scenario.turn_rate):
        raise ScenarioError(f"{where}team.turn_rate = {scenario.turn_rate!r}: must be finite in 3-D (degrees/s)")
    try:
        parse_sensor(scenario.sensor, vertical=True)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}team.{exc}") from None
    try:
        if not scenario.plugins:  # (a plugin's strategy: checked once its plugins load, Scenario.check_strategy)
            make_policy(scenario.strategy, 3, **dict(scenario.params))
    except ScenarioError as exc:
        raise ScenarioError(f"{where}{exc}") from None
    for p in scenario.starts:
        if len(p) not in (2, 3) or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in p):
            raise ScenarioError(f"{where}team.start = {cut(list(p))}: must be [x, y, z] or [x, y] (metres)")


def build_space_simulation(scenario: "Scenario", world: "VoxelWorld") -> "SpaceSimulation":
    """Build the MAV simulation of ``scenario`` over its scene ``world`` (:meth:`Scenario.load_world`)."""
    from .sim import SpaceSimulation
    from .world import default_start

    check_space_scenario(scenario, f"{scenario.source}: " if scenario.source else "")
    altitude = default_start(world)[2]
    points = np.array([(*p, altitude)[:3] for p in scenario.starts], dtype=np.float64).reshape(-1, 3)
    single = len(points) == 1 and scenario.robots > 1
    sim = SpaceSimulation(world, scenario.robots, scenario.strategy, scenario.sim_config(),
                          sensor=parse_sensor(scenario.sensor, vertical=True),
                          starts=None if single or len(points) == 0 else points,
                          start=tuple(points[0]) if single else None, spread=scenario.spread,
                          yaw_rate_deg=scenario.turn_rate, strategy_params=dict(scenario.params))
    sim.scenario = scenario
    return sim
