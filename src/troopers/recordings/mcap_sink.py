"""The MCAP writer: ROS 2 messages (CDR) on documented topics, in simulated time.

Topics and message types are listed in :data:`TOPICS` and in ``docs/recordings.md``. Every
message is stamped (log time, publish time and header stamp) with the simulated time in
nanoseconds, so t = 0 is the start of the run. All positions are in the ``map`` frame (world
metres, the frame of the map's ``origin``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ._ros2 import SCHEMAS, encode
from ._staging import StagedFile, StagedSink
from .recorder import Meta

__all__ = ["McapSink", "TOPICS", "FRAME"]

FRAME = "map"

#: topic -> (ROS 2 message type, what it carries); ``{k}`` is a sub-team label, ``{i}`` a robot.
TOPICS: dict[str, tuple[str, str]] = {
    "/map": ("nav_msgs/msg/OccupancyGrid", "ground truth, once at t = 0"),
    "/belief/team_{k}": ("nav_msgs/msg/OccupancyGrid", "sub-team k's map, in full"),
    "/belief/team_{k}_updates": ("map_msgs/msg/OccupancyGridUpdate", "changed box of sub-team k's map"),
    "/robots/poses": ("geometry_msgs/msg/PoseArray", "every robot's position and heading"),
    "/robots/markers": ("visualization_msgs/msg/MarkerArray", "robots coloured by role"),
    "/robots/roles": ("std_msgs/msg/String", "JSON: role, sub-team and activity per robot, on change"),
    "/robot_{i}/trajectory": ("nav_msgs/msg/Path", "robot i's trajectory so far"),
    "/robots/plans": ("visualization_msgs/msg/MarkerArray", "planned paths of the robots that follow one"),
    "/comm/links": ("visualization_msgs/msg/MarkerArray", "radio links within a sub-team"),
    "/frontier": ("sensor_msgs/msg/PointCloud2", "frontier cells (x, y, z, team)"),
    "/coverage": ("std_msgs/msg/Float64", "explored fraction of the reachable free area"),
}

_LEADER = (0.85, 0.15, 0.15, 1.0)
_TROOPER = (0.15, 0.35, 0.85, 1.0)
_LOST = (0.5, 0.5, 0.5, 0.6)
_LINK = (0.1, 0.7, 0.3, 0.8)
_PLAN = (0.95, 0.6, 0.1, 1.0)
_LINE_STRIP, _LINE_LIST, _SPHERE_LIST, _DELETEALL = 4, 5, 7, 3


def _missing(extra: str) -> Exception:
    from . import MissingExtraError

    return MissingExtraError(f"this needs the optional dependencies of troopers[{extra}]: "
                             f"pip install 'troopers[{extra}]'")


class McapSink(StagedSink):
    """Writes a run to an MCAP file (``ros2`` profile, zstd-compressed chunks by default).

    Parameters
    ----------
    path
        The ``.mcap`` file to write. It is written as ``.NAME.XXXXXXXX.tmp`` beside it (its folder
        is made if missing) and renamed over ``path`` by :meth:`commit`, after :meth:`close`; an
        earlier file at ``path`` stays as it was until then, and :meth:`discard` (an interrupted
        or failed run) removes the temporary file. A write error (a full disk) removes it too and
        raises :class:`~troopers.errors.ScenarioError` naming ``path``.
    compression
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    chunk_size
        Bytes of messages per chunk before compression.
    """

    def __init__(self, path: str | Path, compression: str = "zstd", chunk_size: int = 4 * 1024 * 1024) -> None:
        try:
            from mcap.writer import CompressionType, Writer
        except ImportError:
            raise _missing("mcap") from None
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"compression must be one of {sorted(kinds)}, got {compression!r}")
        self.path = Path(path)
        self._file = StagedFile(self.path)
        try:
            self._w = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
            self._w.start(profile="ros2", library="troopers")
        except BaseException:
            self._file.discard()
            raise
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self.counts: dict[str, int] = {}

    # ------------------------------------------------------------------ plumbing
    def _send(self, topic: str, kind: str, t: int, data: bytes) -> None:
        ch = self._channels.get(topic)
        if ch is None:
            sid = self._schemas.get(kind)
            if sid is None:
                sid = self._schemas[kind] = self._w.register_schema(kind, "ros2msg", SCHEMAS[kind].encode())
            ch = self._channels[topic] = self._w.register_channel(topic, "cdr", sid)
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        self._w.add_message(channel_id=ch, log_time=t, publish_time=t, sequence=seq, data=data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    # ------------------------------------------------------------------ the sink
    def start(self, meta: Meta) -> None:
        self._meta = meta
        self._w.add_metadata("troopers", {"scenario": json.dumps(meta.scenario, default=str, sort_keys=True),
                                          "frame": FRAME, "time": "simulated seconds since the start, as ns"})
        self._send("/map", "nav_msgs/msg/OccupancyGrid", 0,
                   encode.occupancy_grid(0, FRAME, meta.truth, meta.resolution, meta.origin))

    def grid_full(self, t: int, team: int, known: np.ndarray, changed: tuple[int, int, int, int] | None = None) -> None:
        m = self._meta
        self._send(f"/belief/team_{team}", "nav_msgs/msg/OccupancyGrid", t,
                   encode.occupancy_grid(t, FRAME, known, m.resolution, m.origin))

    def grid_update(self, t: int, team: int, r0: int, c0: int, block: np.ndarray, known: np.ndarray) -> None:
        self._send(f"/belief/team_{team}_updates", "map_msgs/msg/OccupancyGridUpdate", t,
                   encode.grid_update(t, FRAME, r0, c0, block))

    def grid_clear(self, t: int, team: int) -> None:
        """A sub-team label no longer in use: an empty (0 x 0) grid on its topic."""
        m = self._meta
        self._send(f"/belief/team_{team}", "nav_msgs/msg/OccupancyGrid", t,
                   encode.occupancy_grid(t, FRAME, np.empty((0, 0), np.int8), m.resolution, m.origin))

    def poses(self, t: int, xy: np.ndarray, roles: np.ndarray, teams: np.ndarray, heading: np.ndarray) -> None:
        self._send("/robots/poses", "geometry_msgs/msg/PoseArray", t, encode.pose_array(t, FRAME, xy, heading))
        colors = np.array([_LOST if tm < 0 else _LEADER if r else _TROOPER for r, tm in zip(roles, teams)])
        marker = dict(stamp_ns=t, frame=FRAME, ns="robots", id=0, type=_SPHERE_LIST, scale=(0.3, 0.3, 0.3),
                      points=xy, colors=colors)
        self._send("/robots/markers", "visualization_msgs/msg/MarkerArray", t, encode.marker_array([marker]))

    def roles(self, t: int, info: dict) -> None:
        self._send("/robots/roles", "std_msgs/msg/String", t, encode.string(json.dumps(info)))

    def coverage(self, t: int, value: float) -> None:
        self._send("/coverage", "std_msgs/msg/Float64", t, encode.float64(value))

    def frontier(self, t: int, points: np.ndarray) -> None:
        self._send("/frontier", "sensor_msgs/msg/PointCloud2", t, encode.point_cloud(t, FRAME, points))

    def links(self, t: int, segments: np.ndarray, teams: np.ndarray) -> None:
        markers = [dict(stamp_ns=t, frame=FRAME, ns="links", id=0, type=_DELETEALL, action=_DELETEALL)]
        if len(segments):
            markers.append(dict(stamp_ns=t, frame=FRAME, ns="links", id=0, type=_LINE_LIST, scale=(0.03, 0.0, 0.0),
                                color=_LINK, points=segments.reshape(-1, 2)))
        self._send("/comm/links", "visualization_msgs/msg/MarkerArray", t, encode.marker_array(markers))

    def plans(self, t: int, paths: dict[int, np.ndarray]) -> None:
        markers = [dict(stamp_ns=t, frame=FRAME, ns="plans", id=0, type=_DELETEALL, action=_DELETEALL)]
        markers += [dict(stamp_ns=t, frame=FRAME, ns="plans", id=int(r), type=_LINE_STRIP, scale=(0.05, 0.0, 0.0),
                         color=_PLAN, points=p) for r, p in sorted(paths.items())]
        self._send("/robots/plans", "visualization_msgs/msg/MarkerArray", t, encode.marker_array(markers))

    def trajectories(self, t: int, paths: list[tuple[np.ndarray, np.ndarray]]) -> None:
        for i, (xy, stamps) in enumerate(paths):
            self._send(f"/robot_{i}/trajectory", "nav_msgs/msg/Path", t, encode.path(t, FRAME, xy, stamps))

    def close(self, summary: dict[str, Any]) -> None:
        """Write the summary and the file's index: the file is complete, under its temporary name."""
        self._w.add_metadata("summary", {"json": json.dumps(summary, default=str, sort_keys=True)})
        self._w.finish()
        self._file.close()

