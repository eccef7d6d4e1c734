"""Recordings of 3-D runs (:mod:`troopers.space`): ROS 2 messages in MCAP for Foxglove, or a
Rerun ``.rrd`` file, with the same content at the same rates.

A :class:`SpaceMcapRecorder` (or :class:`SpaceRerunRecorder`) is an ``on_step`` callback of
:meth:`~troopers.space.sim.SpaceSimulation.run`; :meth:`~SpaceMcapRecorder.finish` writes the
final state and closes the file. It writes, in the ``map`` frame (world metres from the scene's
corner, z up) and stamped with the simulated time in nanoseconds (t = 0 at the start):

========================  =================================  ==============================================
topic                     type                               what
========================  =================================  ==============================================
``/scene/surface``        ``sensor_msgs/msg/PointCloud2``    the ground truth's surface voxels (occupied,
                                                             with a free face neighbour), once at t = 0
``/mav_{i}/pose``         ``geometry_msgs/msg/PoseStamped``  MAV i's position and attitude (yaw, pitch)
``/belief/occupied_new``  ``sensor_msgs/msg/PointCloud2``    the occupied voxels that became known since
                                                             the previous one, every ``cloud_period`` s
                                                             and at the end
``/belief/occupied``      ``sensor_msgs/msg/PointCloud2``    all the occupied voxels the team knows, every
                                                             ``full_period`` s and at the end
``/mavs/roles``           ``std_msgs/msg/String``            JSON: role and sub-team per MAV, on change
``/coverage``             ``std_msgs/msg/Float64``           explored fraction of the reachable volume
========================  =================================  ==============================================

A point of a cloud is the centre of its voxel, with float32 fields ``x, y, z, team`` (``team``:
the sub-team that knows it, -1 in the ground truth; in a full cloud a voxel several sub-teams know
appears once per sub-team, in the new ones once, under the first sub-team that knew it). A cloud
costs 16 bytes a point, and a city's known surface grows to hundreds of thousands of voxels
(369 077 surface voxels on the default 200 m city, the ground included), so the frequent clouds
carry only what is new (a viewer accumulates them: Foxglove's decay time) and the full ones come
rarely. The attitude is a turn by the yaw about z, then by the pitch about the turned y
axis, nose up for a positive pitch (a ROS body frame: x forward, y left, z up), so the
quaternion turns ``(1, 0, 0)`` into the cone's axis. Needs the ``mcap`` extra.

The Rerun file (the ``rerun`` extra) has, on the timeline ``sim_time``: ``world/scene`` (the
surface voxels, static), ``world/mavs`` (points coloured by role, labelled by id),
``world/mavs/heading`` (an arrow along each cone's axis), ``world/belief/new`` and
``world/belief/occupied`` (the two clouds above, coloured by sub-team), ``coverage`` (a scalar)
and ``roles`` (a text log, on change).

The file is written like a run folder: as ``.NAME.XXXXXXXX.tmp`` beside the path (a missing folder
is made), renamed over the path by :meth:`~SpaceMcapRecorder.finish`; an interrupted or failed run
(:meth:`~SpaceMcapRecorder.abort`) leaves an earlier file there as it was and no temporary file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._ros2 import Cdr, encode
from .mcap_sink import FRAME, McapSink
from .recorder import ns, role_names

if TYPE_CHECKING:
    from ..metrics import Result
    from ..space.sim import SpaceSimulation
    from ..space.world import VoxelWorld

__all__ = ["SpaceMcapRecorder", "SpaceRerunRecorder", "SPACE_TOPICS", "attitude_quaternion", "surface_voxels",
           "voxel_cloud"]

#: topic -> (ROS 2 message type, what it carries); ``{i}`` is a MAV.
SPACE_TOPICS: dict[str, tuple[str, str]] = {
    "/scene/surface": ("sensor_msgs/msg/PointCloud2", "ground truth surface voxels, once at t = 0"),
    "/mav_{i}/pose": ("geometry_msgs/msg/PoseStamped", "MAV i's position and attitude (yaw, pitch)"),
    "/belief/occupied_new": ("sensor_msgs/msg/PointCloud2", "occupied voxels newly known (x, y, z, team)"),
    "/belief/occupied": ("sensor_msgs/msg/PointCloud2", "all occupied voxels the team knows (x, y, z, team)"),
    "/mavs/roles": ("std_msgs/msg/String", "JSON: role and sub-team per MAV, on change"),
    "/coverage": ("std_msgs/msg/Float64", "explored fraction of the reachable flyable volume"),
}


def attitude_quaternion(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """``(n, 4)`` quaternions ``(x, y, z, w)``: a turn by ``yaw`` about z, then a climb by
    ``pitch`` (radians, nose up positive; ROS's pitch is nose down, so it turns by ``-pitch``
    about the body's y axis).

    >>> q = attitude_quaternion(np.array([np.pi / 2]), np.array([0.0]))
    >>> (np.round(q, 4) + 0.0).tolist()
    [[0.0, 0.0, 0.7071, 0.7071]]
    """
    yaw = np.asarray(yaw, dtype=np.float64)
    pitch = np.asarray(pitch, dtype=np.float64)
    sz, cz = np.sin(0.5 * yaw), np.cos(0.5 * yaw)
    sy, cy = np.sin(-0.5 * pitch), np.cos(-0.5 * pitch)
    return np.column_stack([-sz * sy, cz * sy, sz * cy, cz * cy])


def surface_voxels(occupied: np.ndarray) -> np.ndarray:
    """``bool [z, y, x]``: occupied voxels with a free face neighbour inside the scene (what a
    viewer needs to show the buildings; their insides are left out).

    >>> occ = np.zeros((3, 3, 3), bool); occ[:] = True; occ[2, 1, 1] = False
    >>> int(surface_voxels(occ).sum())
    5
    """
    occ = np.asarray(occupied, dtype=bool)
    free = ~occ
    near = np.zeros_like(occ)
    for axis in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, -1), slice(1, None)
        near[tuple(lo)] |= free[tuple(hi)]
        near[tuple(hi)] |= free[tuple(lo)]
    return occ & near


def voxel_cloud(mask: np.ndarray, resolution: float, team: float) -> np.ndarray:
    """``(k, 4)`` float32 rows ``x, y, z, team``: the centres (metres) of the voxels in ``mask``."""
    z, y, x = np.nonzero(mask)
    out = np.empty((len(x), 4), dtype=np.float32)
    out[:, 0], out[:, 1], out[:, 2] = ((x + 0.5) * resolution, (y + 0.5) * resolution, (z + 0.5) * resolution)
    out[:, 3] = team
    return out


def _pose_stamped(stamp_ns: int, x: float, y: float, z: float, q: np.ndarray) -> bytes:
    b = Cdr()
    b.header(stamp_ns, FRAME)
    b.f64s(x, y, z, *(float(v) for v in q))
    return b.bytes()


class SpaceMcapRecorder:
    """Records a 3-D run to an MCAP file (``ros2`` profile), as an ``on_step`` callback.

    Parameters
    ----------
    path
        The ``.mcap`` file, replaced by :meth:`finish` if it exists (until then the recording is a
        temporary file beside it). A path that cannot be written, or a write error such as a full
        disk, raises :class:`~troopers.errors.ScenarioError` naming it, and writes nothing.
    rerun
        Write a Rerun ``.rrd`` file instead (:class:`SpaceRerunRecorder`).
    pose_every
        Steps between two samples of the poses, roles and coverage (1: every step).
    cloud_period
        Simulated seconds between two clouds of the newly known occupied voxels (and one at the end).
    full_period
        Simulated seconds between two clouds of all the known occupied voxels (and one at the end).
    surface
        Write the ground truth's surface voxels once at t = 0.
    compression
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from troopers.params import SimConfig
    >>> from troopers.space import VoxelWorld
    >>> from troopers.space.sim import SpaceSimulation
    >>> occ = np.zeros((6, 12, 12), bool); occ[0] = True; occ[:4, 4:8, 4:8] = True
    >>> sim = SpaceSimulation(VoxelWorld(occ, 0.5, floor=0.5), 2, "nearest", SimConfig(sensor_range=3.0, t_max=5.0))
    >>> rec = SpaceMcapRecorder(pathlib.Path(tempfile.mkdtemp()) / "run.mcap", cloud_period=1.0)
    >>> path = rec.finish(sim.run(seed=1, on_step=rec))
    >>> rec.counts["/mav_0/pose"] == sim.steps + 1, rec.counts["/belief/occupied_new"] >= 5
    (True, True)
    """

    def __init__(self, path: str | Path, pose_every: int = 1, cloud_period: float = 2.0, full_period: float = 30.0,
                 surface: bool = True, compression: str = "zstd", rerun: bool = False) -> None:
        if isinstance(pose_every, bool) or not isinstance(pose_every, int) or pose_every < 1:
            raise ValueError(f"pose_every = {pose_every!r}: must be an integer >= 1 (steps)")
        for key, value in (("cloud_period", cloud_period), ("full_period", full_period)):
            if not (isinstance(value, (int, float)) and value > 0 and value < float("inf")):
                raise ValueError(f"{key} = {value!r}: must be a finite number > 0 (simulated seconds)")
        self.path = Path(path)
        self.pose_every = pose_every
        self.cloud_period = float(cloud_period)
        self.full_period = float(full_period)
        self.surface = surface
        self._sink: Any = _RerunScene(self.path) if rerun else _McapScene(self.path, compression)
        self._started = False
        self._next_cloud = 0.0
        self._next_full = 0.0
        self._published: np.ndarray | None = None  # voxels some new cloud has carried
        self._last_roles: str | None = None
        self._assigns_roles = True  # (until a step says: the strategy gives no roles)
        self._last_step = -1
        self._closed = self._aborted = False

    @property
    def temp(self) -> Path:
        """The temporary file written until :meth:`finish`."""
        return self._sink.temp

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return self._sink.counts

    def _start(self, world: "VoxelWorld", summary: dict[str, Any]) -> None:
        self._started = True
        self._sink.start(world, summary)
        if self.surface:
            self._sink.cloud("/scene/surface", 0, voxel_cloud(surface_voxels(world.occupied), world.resolution, -1.0))

    def _state(self, world: "VoxelWorld", step: int, t: float, pos_m: np.ndarray, yaw: np.ndarray,
               pitch: np.ndarray, roles: np.ndarray, teams: np.ndarray, explored: float,
               beliefs: list[tuple[int, np.ndarray]] | None, poses: bool = False, cloud: bool = False) -> None:
        stamp = ns(t)
        if poses or step % self.pose_every == 0:
            info = json.dumps({"roles": role_names(np.asarray(roles).tolist(), self._assigns_roles),
                               "teams": np.asarray(teams).astype(int).tolist()})
            self._sink.poses(stamp, np.asarray(pos_m, dtype=np.float64), yaw, pitch, roles, teams, explored,
                             info if info != self._last_roles else None)
            self._last_roles = info
        if beliefs is not None and (cloud or t >= self._next_cloud - 1e-9):
            if self._published is None:
                self._published = np.zeros(world.shape, dtype=bool)
            parts = []
            for team, known in beliefs:
                new = (known == 1) & ~self._published
                self._published |= new
                parts.append(voxel_cloud(new, world.resolution, float(team)))
            self._sink.cloud("/belief/occupied_new", stamp, np.concatenate(parts))
            while self._next_cloud <= t + 1e-9:
                self._next_cloud += self.cloud_period
        if beliefs is not None and (cloud or t >= self._next_full - 1e-9):
            full = np.concatenate([voxel_cloud(known == 1, world.resolution, float(team)) for team, known in beliefs])
            self._sink.cloud("/belief/occupied", stamp, full)
            while self._next_full <= t + 1e-9:
                self._next_full += self.full_period
        self._last_step = step

    def __call__(self, sim: "SpaceSimulation") -> None:
        if self._closed:
            raise ValueError("this recorder is closed (finished or aborted); make a new one for another run")
        try:
            self._step(sim)
        except BaseException:
            self.abort()
            raise

    def _step(self, sim: "SpaceSimulation") -> None:
        if sim.steps == 0:  # t = 0 is written from the series once the first decision gave its roles
            return
        self._assigns_roles = sim.assigns_roles
        if not self._started:
            self._start(sim.world, {"strategy": sim.policy.name, "robots": sim.n_robots,
                                    "sensor_range": sim.config.sensor_range, "sensor_fov_deg": [sim.h_fov, sim.v_fov],
                                    "seed": sim.seed})
            # the state at t = 0 from the series: its row 0 holds the roles of the first decision
            s = sim.series
            self._state(sim.world, 0, float(s.t[0]), s.positions[0], s.yaw[0], s.pitch[0], s.roles[0],
                        s.teams[0], float(s.explored[0]), None, poses=True)
        due = sim.t >= min(self._next_cloud, self._next_full) - 1e-9
        beliefs = [(team, b.known) for team, b in enumerate(sim.beliefs) if len(sim._members[team])] if due else None
        self._state(sim.world, sim.steps, sim.t, sim.pos_m, sim.yaw, sim.pitch, sim.roles, sim.labels,
                    sim.explored_fraction, beliefs)

    def abort(self) -> None:
        """Drop the recording (an interrupted or failed run): the temporary file is removed and an
        earlier file at :attr:`path` stays as it was. Does nothing once :meth:`finish` is done."""
        if self._closed:
            return
        self._closed = self._aborted = True
        self._sink.discard()

    def finish(self, result: "Result") -> Path:
        """Write the final state of ``result`` (poses; the occupied voxels known at the end, new
        and all, as team 0; the summary as metadata), close the file and rename it over
        :attr:`path`; returns the path."""
        if self._aborted:
            raise ValueError("finish(): this recorder was aborted (an interrupted or failed run); nothing was written")
        if self._closed:
            return self.path
        try:
            world = result.grid
            if not self._started:
                self._start(world, dict(result.summary))
            k = len(result.t) - 1
            teams = result.teams[k] if result.teams is not None else np.zeros(result.trajectories.shape[1], int)
            beliefs = None if result.belief is None else [(0, result.belief)]
            self._state(world, result.steps, float(result.t[k]), result.trajectories[k], result.yaw[k],
                        result.pitch[k], result.roles[k], teams, float(result.explored[k]), beliefs,
                        poses=self._last_step != result.steps, cloud=True)
            self._sink.close(dict(result.summary))
            self._sink.commit()
        except BaseException:
            self.abort()
            raise
        self._closed = True
        return self.path


class SpaceRerunRecorder(SpaceMcapRecorder):
    """:class:`SpaceMcapRecorder`'s recording as a Rerun ``.rrd`` file (the module docstring)."""

    def __init__(self, path: str | Path, pose_every: int = 1, cloud_period: float = 2.0, full_period: float = 30.0,
                 surface: bool = True) -> None:
        super().__init__(path, pose_every, cloud_period, full_period, surface, rerun=True)


class _SceneFile:
    """A 3-D recording's writer: its file sink (``close``, ``commit``, ``discard``, ``temp``, ``counts``)."""

    def __init__(self, sink: Any) -> None:
        self._sink = sink
        self.temp, self.counts = sink.temp, sink.counts

    def close(self, summary: dict[str, Any]) -> None:
        self._sink.close(summary)

    def commit(self) -> None:
        self._sink.commit()

    def discard(self) -> None:
        self._sink.discard()


class _McapScene(_SceneFile):
    """The ROS 2 messages of a 3-D recording, in an MCAP file."""

    def __init__(self, path: Path, compression: str) -> None:
        super().__init__(McapSink(path, compression=compression))
        self._mcap = self._sink

    def start(self, world: "VoxelWorld", summary: dict[str, Any]) -> None:
        self._mcap._w.add_metadata("troopers", {"scene": world.name, "shape_zyx": json.dumps(list(world.shape)),
                                                "resolution": f"{world.resolution:g}", "frame": FRAME,
                                                "time": "simulated seconds since the start, as ns",
                                                "run": json.dumps(summary, default=str, sort_keys=True)})

    def poses(self, stamp: int, pos: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, roles: np.ndarray,
              teams: np.ndarray, explored: float, roles_changed: str | None) -> None:
        for i, (p, qi) in enumerate(zip(pos, attitude_quaternion(yaw, pitch))):
            self._mcap._send(f"/mav_{i}/pose", "geometry_msgs/msg/PoseStamped", stamp,
                             _pose_stamped(stamp, float(p[0]), float(p[1]), float(p[2]), qi))
        self._mcap._send("/coverage", "std_msgs/msg/Float64", stamp, encode.float64(explored))
        if roles_changed is not None:
            self._mcap._send("/mavs/roles", "std_msgs/msg/String", stamp, encode.string(roles_changed))

    def cloud(self, topic: str, stamp: int, points: np.ndarray) -> None:
        self._mcap._send(topic, "sensor_msgs/msg/PointCloud2", stamp, encode.point_cloud(stamp, FRAME, points))



_RERUN_ENTITY = {"/scene/surface": "world/scene", "/belief/occupied_new": "world/belief/new",
                 "/belief/occupied": "world/belief/occupied"}


class _RerunScene(_SceneFile):
    """The same recording for the Rerun viewer (:class:`~troopers.recordings.rerun_sink.RerunSink`'s file)."""

    def __init__(self, path: Path) -> None:
        from .rerun_sink import RerunSink

        super().__init__(RerunSink(path))
        self._rr_sink = self._sink
        self._rr = self._rr_sink._rr
        self._resolution = 1.0

    def start(self, world: "VoxelWorld", summary: dict[str, Any]) -> None:
        self._resolution = world.resolution
        self._rr_sink._log("run", self._rr.TextDocument(json.dumps(summary, default=str, indent=1, sort_keys=True),
                                                        media_type="text/plain"), static=True)

    def poses(self, stamp: int, pos: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, roles: np.ndarray,
              teams: np.ndarray, explored: float, roles_changed: str | None) -> None:
        from .rerun_sink import role_colours

        rr, log = self._rr, self._rr_sink._log
        colours = role_colours(roles, teams)
        axis = np.column_stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        log("world/mavs", rr.Points3D(pos, colors=colours, radii=0.4, labels=[str(i) for i in range(len(pos))]), t=stamp)
        log("world/mavs/heading", rr.Arrows3D(origins=pos, vectors=2.0 * axis, colors=colours), t=stamp)
        log("coverage", rr.Scalars(explored), t=stamp)
        if roles_changed is not None:
            log("roles", rr.TextLog(roles_changed), t=stamp)

    def cloud(self, topic: str, stamp: int, points: np.ndarray) -> None:
        entity = _RERUN_ENTITY[topic]
        teams = np.asarray(points[:, 3])
        self._rr_sink._log(entity, self._rr.Points3D(points[:, :3], class_ids=np.maximum(teams, 0).astype(np.uint16),
                                                     radii=0.5 * self._resolution),
                           static=entity == "world/scene", t=None if entity == "world/scene" else stamp)