"""The MAV team's episode loop in 3-D: ``reset(seed)`` -> ``step()`` ... -> :class:`~troopers.metrics.Result`.

The loop of the plane (:mod:`troopers.sim`) over a voxel scene: each step runs decide -> move ->
turn -> sense -> share -> measure; sub-teams and their maps, faults, roles, stalls, way points and
the termination rule are the planar loop's own (:class:`troopers.loop.TeamLoop`). MAVs carry a cone sensor (horizontal and vertical fields of
view about their yaw and pitch, radius ``sensor_range``), since the paper's future work asks for
"a cone of visibility for each robot, instead of an omnidirectional vision" (Renzaglia &
Martinelli, SSRR 2010, section V). Sub-teams form by ``comm_range`` (:func:`troopers.team.components`
on 3-D positions) and merge their beliefs (:class:`~troopers.belief.BeliefMap`). The
termination reasons are those of the plane:

``complete``
    no reachable frontier voxel is left in any sub-team's belief;
``stalled``
    every MAV is stalled and no new voxel has become known for ``stall_time``;
``timeout``
    ``t >= t_max``;
``failed``
    every MAV is lost.

The explored fraction is that of the flyable volume reachable from the starts (6-connected, the
connectivity of the planner's graph, which takes a diagonal step only through free faces).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..belief import BeliefMap
from ..errors import ScenarioError, StartPositionError, cut
from ..loop import TeamLoop
from ..params import SimConfig
from ..policies import Policy, make_policy
from .motion import YAW_RATE_DEG, MAVMotion
from .planning import PLANNER_BYTES_PER_VOXEL, Planner3D, VoxelPlanning
from .world import VoxelWorld, deploy3d, reachable_flyable

__all__ = ["SpaceSimulation", "check_fov", "space_memory_estimate"]


def space_memory_estimate(shape: tuple[int, int, int], robots: int, scan: int, steps: int) -> dict[str, int]:
    """Bytes a 3-D run holds at most, by what holds them: the scene and a sub-team's belief (the
    occupancy, its ``int8`` copy, the flyable and reachable masks, the union of what was seen,
    the belief and its frontier bits), the planner's buffers, each MAV's own sensed voxels (a bit
    a voxel), the scan buffer (``scan`` voxels a MAV) and the per-step history of ``steps`` steps.
    Beliefs of further sub-teams (a byte a voxel each) come on top when the radio splits the team."""
    voxels = int(np.prod(shape))
    return {"scene and belief": voxels * 6 + voxels // 8,
            "planner buffers": voxels * PLANNER_BYTES_PER_VOXEL,
            "each MAV's sensed voxels": robots * (voxels // 8 + 1),
            "scan buffer": robots * scan * 8,
            "per-step history": (steps + 1) * (robots * (24 + 8 + 8 + 8 + 4 + 1) + 16)}


def check_fov(sensor: tuple[float, float]) -> tuple[float, float]:
    """The cone's fields of view ``(horizontal, vertical)`` in degrees, checked: the horizontal
    one in ``(0, 360]``, the vertical one in ``(0, 180]``.

    Raises
    ------
    ScenarioError
        Naming the value and the allowed range.
    """
    try:
        h, v = sensor
    except (TypeError, ValueError):
        raise ScenarioError(f"sensor = {cut(sensor)}: must be (horizontal, vertical) fields of view in degrees") from None
    for key, value, top in (("horizontal", h, 360.0), ("vertical", v, 180.0)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(value) or not 0.0 < value <= top:
            raise ScenarioError(f"sensor {key} field of view = {cut(value)}: must be a number of degrees "
                                f"in (0, {top:g}]")
    return float(h), float(v)


class SpaceSimulation(TeamLoop):
    """A MAV team exploring a voxel scene with a strategy.

    Parameters
    ----------
    world
        The ground truth.
    n_robots
        Team size (>= 1).
    strategy
        A strategy name (the built-in ``"leader"``, ``"field"`` and ``"nearest"`` have their own
        3-D implementations, :mod:`troopers.space.strategies`; a plugin strategy written against
        :class:`~troopers.view.TeamView` runs as it is), or a strategy object (its ``act`` gets
        the run's :class:`~troopers.view.TeamView`).
    config
        Simulator settings (:class:`~troopers.params.SimConfig`; ``sensor_range`` is the cone's
        radius [m]; ``walls_block_links`` tests the line of sight between MAVs in 3-D).
    sensor
        The cone's horizontal and vertical fields of view in degrees (``(0, 360]``, ``(0, 180]``).
    starts
        ``(n_robots, 3)`` start positions in metres, or None: the team deploys around ``start``
        (:func:`~troopers.space.world.deploy3d`, drawn with the seed).
    start, spread
        The deployment's centre in metres (None: :func:`~troopers.space.world.default_start`)
        and radius [m].
    yaw_rate_deg, track_pitch
        The heading's turn-rate limit [deg/s] (also the pitch's; the MAVs start level, facing
        the middle of the scene's footprint) and whether the pitch follows
        the climb angle (default: it does, within 45 degrees; False: a level sensor; see
        :mod:`troopers.space.motion`).
    strategy_params
        Parameters of a strategy given by name.

    Examples
    --------
    >>> occ = np.zeros((6, 12, 12), bool)
    >>> occ[0] = True
    >>> w = VoxelWorld(occ, 0.5, "box", floor=0.5)
    >>> sim = SpaceSimulation(w, 2, "nearest", SimConfig(sensor_range=3.0, t_max=60.0), sensor=(120, 90))
    >>> r = sim.run(seed=1)
    >>> r.summary["termination"], r.summary["explored_fraction"] > 0.99
    ('complete', True)
    """

    def __init__(self, world: VoxelWorld, n_robots: int, strategy: str | Policy = "leader",
                 config: SimConfig | None = None, sensor: tuple[float, float] = (90.0, 60.0),
                 starts: np.ndarray | None = None, *, start: tuple[float, float, float] | None = None,
                 spread: float = 2.0, yaw_rate_deg: float = YAW_RATE_DEG, track_pitch: bool = True,
                 strategy_params: dict[str, Any] | None = None):
        if not isinstance(world, VoxelWorld):
            raise ScenarioError(f"world = {cut(world)}: must be a VoxelWorld (troopers.space.load_scene)")
        if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
            raise StartPositionError(f"number of MAVs = {cut(n_robots)}: must be an integer >= 1")
        self.world = world
        self.n_robots = int(n_robots)
        self.config = config or SimConfig()
        self.h_fov, self.v_fov = check_fov(sensor)
        if isinstance(yaw_rate_deg, bool) or not isinstance(yaw_rate_deg, (int, float)) \
                or not math.isfinite(yaw_rate_deg) or yaw_rate_deg <= 0:
            raise ScenarioError(f"yaw_rate_deg = {cut(yaw_rate_deg)}: must be a number > 0 (degrees per second)")
        if not isinstance(track_pitch, bool):
            raise ScenarioError(f"track_pitch = {cut(track_pitch)}: must be true or false")
        self.motion = MAVMotion(math.radians(yaw_rate_deg), track_pitch)
        if isinstance(strategy, str):
            strategy = make_policy(strategy, 3, **(strategy_params or {}))
        elif strategy_params:
            raise ScenarioError("strategy_params go with a strategy name, not a strategy object")
        self.policy = strategy
        for robot, _ in self.config.losses:
            if robot >= self.n_robots:
                raise ScenarioError(f"lose {robot}@...: there are only {self.n_robots} MAVs (0-{self.n_robots - 1})")
        self.starts = None if starts is None else self._check_starts(starts)
        self.start = start
        self.spread = spread
        self.resolution = world.resolution
        self.band = world.band
        self.truth = world.truth
        nz, ny, nx = world.shape
        self.sensor_cells = min(self.config.sensor_range / world.resolution, math.sqrt(nx * nx + ny * ny + nz * nz) + 2.0)
        from ..sim import check_memory
        from .sensing import ConeSensor3

        self.sensor = ConeSensor3(self.sensor_cells, math.radians(self.h_fov) / 2.0, math.radians(self.v_fov) / 2.0)

        check_memory(self.memory_estimate())
        self.planner = Planner3D(world.shape, world.resolution)
        self._stall_steps = max(1, min(int(round(self.config.stall_time / self.config.dt)), self.max_steps + 1))
        self.seed: int | None = None
        self.scenario: Any = None  # the Scenario it was built from, if any (the result's manifest.json)

    def _check_starts(self, starts: Any) -> np.ndarray:
        try:
            p = np.asarray(starts, dtype=np.float64)
        except (TypeError, ValueError):
            raise StartPositionError(f"starts = {cut(starts)}: must be ({self.n_robots}, 3) positions in metres") from None
        if p.shape != (self.n_robots, 3):
            raise StartPositionError(f"starts has shape {p.shape}: give one (x, y, z) in metres per MAV, "
                                     f"({self.n_robots}, 3)")
        w = self.world
        for i, q in enumerate(p):
            where = f"start of MAV {i} ({q[0]:g}, {q[1]:g}, {q[2]:g}) m"
            if not np.isfinite(q).all():
                raise StartPositionError(f"{where}: must be finite")
            a, b, c = (int(v) for v in np.floor(q / w.resolution))
            if not w.inside(a, b, c):
                raise StartPositionError(f"{where} is outside the scene {w.name!r}")
            if w.occupied[c, b, a]:
                raise StartPositionError(f"{where} is inside a building of scene {w.name!r}")
            if not w.flyable[c, b, a]:
                raise StartPositionError(f"{where} is outside the flight band of scene {w.name!r}")
        return p

    # -------------------------------------------------------------- state a strategy may read
    @property
    def pos_m(self) -> np.ndarray:
        """MAV positions in metres ``(n, 3)``."""
        return self.pos * self.resolution

    def memory_estimate(self) -> dict[str, int]:
        from .sensing import scan_capacity

        return {**space_memory_estimate(self.world.shape, self.n_robots, scan_capacity(self.sensor_cells, self.world.shape),
                                        self.max_steps), **self._exchange_memory(int(np.prod(self.world.shape)))}

    # -------------------------------------------------------------- what 3-D gives the reset
    def _deploy(self, rng: np.random.Generator) -> None:
        n, w = self.n_robots, self.world
        starts = self.starts if self.starts is not None else deploy3d(w, n, rng, near=self.start, spread=self.spread)
        self.pos = w.to_cell_coords(starts).copy()
        self.vel = np.zeros((n, 3))
        nz, ny, nx = w.shape
        centre = np.array([nx / 2.0, ny / 2.0])
        self.yaw = np.arctan2(centre[1] - self.pos[:, 1], centre[0] - self.pos[:, 0])  # facing the scene's middle
        self.pitch = np.zeros(n)

    def _fresh_maps(self) -> None:
        from .sensing import own_bits3d, scan_capacity

        n, w = self.n_robots, self.world
        self.beliefs = [BeliefMap.for_world(w)]
        self._reach = reachable_flyable(w, np.floor(self.pos).astype(np.int64))
        self._seen = np.zeros(w.shape, dtype=np.uint8)
        self._own_bits = own_bits3d(n, w.shape)
        # Map every page of the scene-sized buffers now: np.zeros leaves them to be mapped at
        # their first write, and a step would pay for the pages it writes first, a number that
        # grows with the scene's width (a cone's rows lie nx bytes apart). The frontier bits
        # are all clear at reset: writing zeros changes nothing but the mapping.
        for buf in (self._seen, self._own_bits, self.beliefs[0].frontier_bits):
            buf.fill(0)
        self._new_cells = np.empty(n * scan_capacity(self.sensor_cells, w.shape), dtype=np.int64)

    # -------------------------------------------------------------- what 3-D gives the loop
    def _cells(self) -> np.ndarray:
        return self.pos

    def _metres(self) -> np.ndarray:
        return self.pos_m

    def _planning_service(self) -> VoxelPlanning:
        return VoxelPlanning(self)

    # ---------------------------------------------------------------------------- the result
    def _summary_head(self) -> dict[str, Any]:
        return {"strategy": self.policy.name, "map": self.world.name, "dimension": 3, "seed": self.seed,
                "robots": self.n_robots, "sensor_range": self.config.sensor_range, "sensor": self.config.sensor,
                "sensor_fov_deg": [self.h_fov, self.v_fov], "kinematics": self.config.kinematics}

    def _summary_extras(self) -> dict[str, Any]:
        voxel_m3 = self.resolution ** 3
        return {"explored_volume_m3": round(self.n_explored * voxel_m3, 3),
                "reachable_volume_m3": round(self._n_reach * voxel_m3, 3)}
