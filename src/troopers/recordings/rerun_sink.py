"""The Rerun writer: the same content as the MCAP file, in a ``.rrd`` recording.

Time is the timeline ``sim_time`` (simulated seconds, a duration timeline). Everything lives in
a 3-D scene in world metres (z = 0) under ``world/``; maps are ``GridMap`` archetypes with ROS
occupancy values (-1 unknown, 0 free, 100 occupied) and the RViz map colours. Rerun has no
partial image update, so each sub-team's belief is cut into square tiles
(``world/belief/team_{k}/tile_{row}_{col}``) and only the tiles that changed are logged again.
``rerun`` is imported only when a :class:`RerunSink` is made.
"""

from __future__ import annotations

import json
import os
import threading
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import cut_text
from ._ros2 import to_ros_cells
from ._staging import StagedFile, StagedSink, write_error

#: Seconds without the file growing after which a flush of the recording counts as failed.
STALLED_WRITER_S = 5.0
from .recorder import Meta

__all__ = ["RerunSink", "ENTITIES", "TIMELINE"]

TIMELINE = "sim_time"

#: entity path -> what it carries (``{k}``: sub-team label).
ENTITIES: dict[str, str] = {
    "world/truth": "GridMap, ground truth (static)",
    "world/belief/team_{k}/tile_{row}_{col}": "GridMap tiles of sub-team k's map",
    "world/robots": "Points3D, robots coloured by role, labelled by id",
    "world/trajectories": "LineStrips3D, one strip per robot",
    "world/plans": "LineStrips3D, planned paths",
    "world/links": "LineStrips3D, radio links within a sub-team",
    "world/frontier": "Points3D, frontier cells (class id = sub-team)",
    "coverage": "Scalars, explored fraction",
    "roles": "TextLog, roles and sub-teams on change",
}

_LEADER = (217, 38, 38, 255)
_TROOPER = (38, 89, 217, 255)
_LOST = (128, 128, 128, 160)


def role_colours(roles: np.ndarray, teams: np.ndarray) -> list[tuple[int, int, int, int]]:
    """A robot's colour by its role: leader, trooper, or lost (sub-team -1)."""
    return [_LOST if tm < 0 else _LEADER if r else _TROOPER for r, tm in zip(np.asarray(roles).tolist(),
                                                                           np.asarray(teams).tolist())]


class RerunSink(StagedSink):
    """Writes a run to a Rerun ``.rrd`` file.

    Parameters
    ----------
    path
        The ``.rrd`` file to write. Rerun's file sink writes ``.NAME.XXXXXXXX.tmp`` beside it (its
        folder is made if missing), renamed over ``path`` by :meth:`commit` after :meth:`close`;
        until then an earlier file at ``path`` stays as it was, and :meth:`discard` (an interrupted
        or failed run) removes the temporary file. A write error (a full disk) removes it too and
        raises :class:`~troopers.errors.ScenarioError` naming ``path``.
    tile
        Side, in cells, of the square tiles the belief maps are logged in.
    application_id
        The Rerun application id of the recording.
    """

    def __init__(self, path: str | Path, tile: int = 256, application_id: str = "troopers") -> None:
        try:
            import rerun as rr
        except ImportError:
            from .mcap_sink import _missing

            raise _missing("rerun") from None
        self._rr = rr
        self.path = Path(path)
        self.tile = int(tile)
        self._file = StagedFile(self.path, open_file=False)
        self.rec: Any = None
        try:
            self.rec = rr.RecordingStream(application_id)
            self.rec.set_log_time_enabled(False)  # simulated time only: the wall clock says nothing about a run
            self.rec.set_log_tick_enabled(False)
            self.rec.save(str(self._file.temp))
        except RuntimeError as exc:  # rerun's file sink could not start: its message holds the reason
            self.discard()
            raise write_error(self.path, cut_text(str(exc))) from None
        except BaseException:
            self.discard()
            raise
        self.counts: dict[str, int] = {}
        self._team_tiles: dict[int, set[str]] = {}

    def _at(self, t: int) -> None:
        self.rec.set_time(TIMELINE, duration=np.timedelta64(int(t), "ns"))

    def _log(self, entity: str, *archetypes, static: bool = False, t: int | None = None) -> None:
        if t is not None:
            self._at(t)
        self.rec.log(entity, *archetypes, static=static)
        key = entity if not entity.startswith("world/belief/") else "/".join(entity.split("/")[:3])
        self.counts[key] = self.counts.get(key, 0) + 1

    def _grid_map(self, cells: np.ndarray, r0: int, c0: int):
        rr = self._rr
        m = self._meta
        h, w = cells.shape
        data = np.ascontiguousarray(to_ros_cells(cells)).view(np.uint8)
        return rr.GridMap(data=data.tobytes(), format=rr.components.ImageFormat(width=w, height=h, color_model="L",
                                                                                channel_datatype="U8"),
                          cell_size=m.resolution,
                          translation=[m.origin[0] + c0 * m.resolution, m.origin[1] + r0 * m.resolution, 0.0],
                          colormap=rr.components.Colormap.RvizMap)

    # ------------------------------------------------------------------ the sink
    def start(self, meta: Meta) -> None:
        self._meta = meta
        self._log("world/truth", self._grid_map(meta.truth, 0, 0), static=True)
        self._log("scenario", self._rr.TextDocument(json.dumps(meta.scenario, default=str, indent=1, sort_keys=True),
                                                    media_type="text/plain"), static=True)

    def _tiles(self, t: int, team: int, known: np.ndarray, r0: int, r1: int, c0: int, c1: int) -> None:
        s = self.tile
        self._at(t)
        for tr in range(r0 // s, (r1 - 1) // s + 1):
            for tc in range(c0 // s, (c1 - 1) // s + 1):
                a, c = tr * s, tc * s
                entity = f"world/belief/team_{team}/tile_{tr}_{tc}"
                self._team_tiles.setdefault(team, set()).add(entity)
                self._log(entity, self._grid_map(known[a:a + s, c:c + s], a, c))

    def grid_full(self, t: int, team: int, known: np.ndarray, changed: tuple[int, int, int, int] | None = None) -> None:
        # tiles stay until replaced: a periodic full grid only needs the tiles that changed
        r0, r1, c0, c1 = (0, known.shape[0], 0, known.shape[1]) if changed is None else changed
        if r1 > r0 and c1 > c0:
            self._tiles(t, team, known, r0, r1, c0, c1)

    def grid_update(self, t: int, team: int, r0: int, c0: int, block: np.ndarray, known: np.ndarray) -> None:
        self._tiles(t, team, known, r0, r0 + block.shape[0], c0, c0 + block.shape[1])

    def grid_clear(self, t: int, team: int) -> None:
        for entity in sorted(self._team_tiles.pop(team, ())):
            self._log(entity, self._rr.Clear(recursive=False), t=t)

    def poses(self, t: int, xy: np.ndarray, roles: np.ndarray, teams: np.ndarray, heading: np.ndarray) -> None:
        rr = self._rr
        colors = role_colours(roles, teams)
        pos = np.column_stack([xy, np.zeros(len(xy))])
        self._log("world/robots", rr.Points3D(pos, colors=colors, radii=0.15,
                                              labels=[str(i) for i in range(len(xy))]), t=t)

    def roles(self, t: int, info: dict) -> None:
        self._log("roles", self._rr.TextLog(json.dumps(info)), t=t)

    def coverage(self, t: int, value: float) -> None:
        self._log("coverage", self._rr.Scalars(value), t=t)

    def frontier(self, t: int, points: np.ndarray) -> None:
        self._log("world/frontier", self._rr.Points3D(points[:, :3], class_ids=points[:, 3].astype(np.uint16),
                                                      radii=0.5 * self._meta.resolution), t=t)

    def links(self, t: int, segments: np.ndarray, teams: np.ndarray) -> None:
        strips = np.concatenate([segments, np.zeros((*segments.shape[:2], 1))], axis=2) if len(segments) else []
        self._log("world/links", self._rr.LineStrips3D(strips, colors=(26, 179, 77, 200), radii=0.015), t=t)

    def plans(self, t: int, paths: dict[int, np.ndarray]) -> None:
        strips = [np.column_stack([p, np.zeros(len(p))]) for _, p in sorted(paths.items())]
        self._log("world/plans", self._rr.LineStrips3D(strips, colors=(242, 153, 26, 255), radii=0.025,
                                                       labels=[str(r) for r in sorted(paths)]), t=t)

    def trajectories(self, t: int, paths: list[tuple[np.ndarray, np.ndarray]]) -> None:
        strips = [np.column_stack([xy, np.zeros(len(xy))]) for xy, _ in paths]
        self._log("world/trajectories", self._rr.LineStrips3D(strips, radii=0.02,
                                                              labels=[str(i) for i in range(len(paths))]), t=t)

    def close(self, summary: dict[str, Any]) -> None:
        self._log("summary", self._rr.TextDocument(json.dumps(summary, default=str, indent=1, sort_keys=True),
                                                   media_type="text/plain"), static=True)
        written = self._flushed()
        written &= self._disconnected()  # writes the footer (an error there is only logged: _complete checks)
        if not (written and _complete(self._file.temp)):
            reason = _write_probe(self._file.temp)
            self.discard()
            raise write_error(self.path, reason or "rerun's file writer stopped before the end of the recording")

    def _disconnected(self) -> bool:
        """Close rerun's file sink; False when it failed, or hung on a file writer that died (it
        then gets :data:`STALLED_WRITER_S` seconds, and rerun's own exit handler, which would wait
        on the same writer, is removed)."""
        outcome: list[bool] = []

        def disconnect() -> None:
            try:
                self.rec.disconnect()
                outcome.append(True)
            except Exception:  # noqa: BLE001 - reported as a failed write
                outcome.append(False)

        worker = threading.Thread(target=disconnect, daemon=True, name="troopers-rerun-disconnect")
        worker.start()
        worker.join(STALLED_WRITER_S)
        if worker.is_alive():
            self._rr.unregister_shutdown()
            return False
        return outcome == [True]

    def _flushed(self) -> bool:
        """Wait until rerun has written everything logged; False when its file writer failed.
        rerun raises when the writer stopped on an error, but may also wait for ever on a writer
        that died (a full disk): the wait is given up once the file has not grown for
        :data:`STALLED_WRITER_S` seconds."""
        size, still = -1, 0.0
        while still < STALLED_WRITER_S:
            try:
                self.rec.flush(timeout_sec=1.0)
                return True
            except TimeoutError:
                pass  # not all written within the second: go on waiting while the file grows
            except RuntimeError as exc:
                if "time" not in str(exc).lower():
                    return False  # the writer stopped on an error
            now = self._file.temp.stat().st_size if self._file.temp.exists() else -1
            still = still + 1.0 if now == size else 0.0
            size = now
        return False

    def discard(self) -> None:
        """Stop writing and remove the temporary file; a file at :attr:`path` is left as it was."""
        if self.rec is not None and self._file.pending:
            self._disconnected()
        self._file.discard()


def _complete(path: Path) -> bool:
    """Whether the ``.rrd`` at ``path`` ends with its footer (rerun's reader warns when it does
    not: a write that failed at the end); True where this rerun-sdk cannot tell."""
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        return True
    try:
        from rerun.error_utils import RerunWarning
    except ImportError:  # pragma: no cover
        RerunWarning = Warning  # noqa: N806
    with warnings.catch_warnings():
        warnings.simplefilter("error", RerunWarning)
        try:
            RrdReader(path)
        except Exception:  # noqa: BLE001 - unreadable, or no footer
            return False
    return True


def _write_probe(path: Path) -> str | None:
    """The operating system's reason why ``path`` cannot grow (rerun logs it but does not raise
    it): a full disk, a quota, a file-size limit; None when a probe write goes through."""
    try:
        with open(path, "ab") as fh:
            fh.write(bytes(1 << 16))
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        return exc.strerror or str(exc)
    return None
