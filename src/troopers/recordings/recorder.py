"""The per-step recorder: what a run shows, thinned in simulated time, handed to file writers.

:class:`RunRecorder` is an ``on_step`` callback of :meth:`~troopers.sim.Simulation.run`. It
streams to one or more sinks (an MCAP writer, a Rerun writer) while the run goes on, so memory
does not grow with the length of the mission, and :meth:`RunRecorder.finish` adds the final
state (the simulator does not call ``on_step`` after the last step) and closes the files. The
files are written under temporary names beside their targets and renamed over them only when
every one is complete; :meth:`RunRecorder.abort` (an interrupted run) removes them and leaves
earlier files at the targets as they were.

What it sends, and how often (:class:`Rates`):

- every step (``pose_every``): robot positions, roles, sub-teams and the explored fraction,
  read from the run's own :class:`~troopers.metrics.Series`, so the first row (t = 0) and the
  last are included;
- every ``grid_period`` s: each sub-team's belief map, as a full grid when the sub-team is new, its
  members changed since the last grid (merged maps change anywhere) or ``full_period`` s have
  passed since its last full grid, otherwise as the bounding box of the cells that changed. Beliefs change only by sensing within
  ``sensor_range`` of the team's robots or by regrouping (Renzaglia & Martinelli 2010: robots in
  range share one map), so the changed cells are searched only in the box the team's robots swept
  since the last grid, grown by the sensor range. The frontier cells go with each grid;
- every ``marker_period`` s: communication links and the leaders' planned paths;
- every ``path_period`` s: each robot's trajectory, thinned to points ``path_spacing`` apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Protocol

import numpy as np

if TYPE_CHECKING:
    from ..metrics import Result
    from ..sim import Simulation

__all__ = ["Rates", "RunRecorder", "Sink", "chain", "ns"]

_EPS = 1e-9


def ns(t: float) -> int:
    """Simulated seconds -> integer nanoseconds (the time stamp of every message)."""
    return int(round(float(t) * 1e9))


@dataclass(frozen=True)
class Rates:
    """How often a recording samples a run, in simulated time.

    Attributes
    ----------
    pose_every
        Steps between two pose / role / coverage samples (1: every step).
    grid_period
        Seconds between two belief grids (and frontier clouds).
    marker_period
        Seconds between two samples of the communication links and the planned paths.
    path_period
        Seconds between two trajectory messages.
    path_spacing
        Metres between two kept points of a trajectory (a robot that stands still adds none).
    full_period
        Seconds between two full grids of a sub-team whose members did not change (0: never):
        viewers that do not apply partial updates show a map at most this old.
    max_frontier_points
        At most this many frontier points per sample: beyond it, frontier cells are pooled into
        square blocks of 2, 4, 8, ... cells and one point is sent per block.
    """

    pose_every: int = 1
    grid_period: float = 1.0
    marker_period: float = 0.5
    path_period: float = 2.0
    path_spacing: float = 0.25
    full_period: float = 10.0
    max_frontier_points: int = 20_000

    def __post_init__(self) -> None:
        if not (isinstance(self.pose_every, int) and self.pose_every >= 1):
            raise ValueError(f"pose_every must be an integer >= 1, got {self.pose_every!r}")
        for name in ("grid_period", "marker_period", "path_period", "path_spacing", "full_period"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.max_frontier_points, int) and self.max_frontier_points >= 1):
            raise ValueError(f"max_frontier_points must be an integer >= 1, got {self.max_frontier_points!r}")


@dataclass(frozen=True)
class Meta:
    """What a sink needs to know about the run before the first sample."""

    shape: tuple[int, int]
    resolution: float
    origin: tuple[float, float]
    robots: int
    comm_range: float
    sensor_range: float
    dt: float
    truth: np.ndarray  # int8 -1/0/1 ground truth (0 free, 1 occupied)
    scenario: dict[str, Any]


class Sink(Protocol):
    """A file writer fed by :class:`RunRecorder` (times in integer nanoseconds of simulated time,
    positions in world metres, maps as troopers ``int8`` arrays, row 0 at the bottom)."""

    def start(self, meta: Meta) -> None: ...
    def grid_full(self, t: int, team: int, known: np.ndarray, changed: tuple[int, int, int, int] | None) -> None:
        """The whole map; ``changed`` is None when the team is new or regrouped, else the box
        ``(r0, r1, c0, c1)`` that changed since the previous sample (a periodic full grid)."""
    def grid_update(self, t: int, team: int, r0: int, c0: int, block: np.ndarray, known: np.ndarray) -> None: ...
    def grid_clear(self, t: int, team: int) -> None: ...
    def poses(self, t: int, xy: np.ndarray, roles: np.ndarray, teams: np.ndarray, heading: np.ndarray) -> None: ...
    def roles(self, t: int, info: dict) -> None: ...
    def coverage(self, t: int, value: float) -> None: ...
    def frontier(self, t: int, points: np.ndarray) -> None: ...
    def links(self, t: int, segments: np.ndarray, teams: np.ndarray) -> None: ...
    def plans(self, t: int, paths: dict[int, np.ndarray]) -> None: ...
    def trajectories(self, t: int, paths: list[tuple[np.ndarray, np.ndarray]]) -> None: ...
    def close(self, summary: dict[str, Any]) -> None:
        """Complete the file. A sink that writes under a temporary name also has ``commit()``
        (rename it over the target) and ``discard()`` (remove it); :class:`RunRecorder` calls
        them when present."""


def role_names(roles, assigns_roles: bool) -> list[str]:
    """What a recording calls each robot: ``leader`` or ``trooper``, or ``robot`` for every one
    when the strategy gives no roles (``nearest``: nobody is a trooper there).

    >>> role_names([1, 0], True), role_names([0, 0], False)
    (['leader', 'trooper'], ['robot', 'robot'])
    """
    return [("leader" if r == 1 else "trooper") if assigns_roles else "robot" for r in list(roles)]


def _due(t: float, last: float, period: float) -> bool:
    """Whether a sample sent at ``last`` is followed by one at ``t``: the first sample, then one at
    every multiple of ``period`` (so grids fall on whole seconds, whatever ``dt``)."""
    if last == -math.inf or period <= 0:
        return True
    return math.floor(t / period + _EPS) > math.floor(last / period + _EPS)


def chain(*callbacks: Callable[["Simulation"], None] | None) -> Callable[["Simulation"], None]:
    """One ``on_step`` callback that calls each of ``callbacks`` (None ones skipped) in turn.

    >>> seen = []
    >>> f = chain(lambda s: seen.append(1), None, lambda s: seen.append(2))
    >>> f(None); seen
    [1, 2]
    """
    calls = [c for c in callbacks if c is not None]

    def on_step(sim: "Simulation") -> None:
        for c in calls:
            c(sim)

    return on_step


def _members(teams: np.ndarray) -> dict[int, frozenset[int]]:
    out: dict[int, frozenset[int]] = {}
    for k in np.unique(teams[teams >= 0]).tolist():
        out[int(k)] = frozenset(np.flatnonzero(teams == k).tolist())
    return out


class RunRecorder:
    """``on_step`` callback that streams a run to recording sinks.

    Parameters
    ----------
    sinks
        Writers such as :class:`~troopers.recordings.McapSink` and
        :class:`~troopers.recordings.RerunSink`.
    rates
        The thinning in simulated time (:class:`Rates`).

    Call :meth:`finish` with the run's result (and the simulation, when no step was recorded)
    once the run has returned; it writes the final state, closes every sink and only then puts
    the files at their paths. Call :meth:`abort` when the run did not return (an interrupt, an
    error): nothing is written, and files already at the paths stay as they were. An error raised
    while recording (a full disk: :class:`~troopers.errors.ScenarioError` naming the file) aborts
    the recorder by itself.
    """

    def __init__(self, sinks: list[Sink], rates: Rates | None = None) -> None:
        self.sinks = list(sinks)
        self.rates = rates or Rates()
        self._sim: "Simulation | None" = None
        self._rows = 0  # series rows written
        self._last_roles: tuple | None = None
        self._copies: dict[int, np.ndarray] = {}  # team label -> map as last sent
        self._dirty: set[int] = set()
        self._t_full: dict[int, float] = {}  # team label -> time of its last full grid
        self._swept: dict[int, list[int]] = {}  # team label -> [r0, r1, c0, c1] swept since the last grid
        self._prev_members: dict[int, frozenset[int]] | None = None
        self._t_grid = self._t_marker = self._t_path = -math.inf
        self._traj: list[list[tuple[float, float, int]]] = []
        self.messages = 0
        self.closed = False
        self.aborted = False

    # ------------------------------------------------------------------ the callback
    def __call__(self, sim: "Simulation") -> None:
        try:
            self._step(sim)
        except BaseException:
            self.abort()
            raise

    def _step(self, sim: "Simulation") -> None:
        if self.closed:
            raise ValueError("this recorder is closed (finished or aborted); open a new one for another run")
        if self._sim is None:
            self._start(sim)
        self._sim = sim
        if sim.steps:  # row 0 (t = 0) takes its roles from the first decision, made in the first step
            self._rows_from(sim.series)
        self._track_teams(sim)
        t, r = sim.t, self.rates
        if _due(t, self._t_grid, r.grid_period):
            self._grids(sim)
        if _due(t, self._t_marker, r.marker_period):
            self._markers(sim)
        if _due(t, self._t_path, r.path_period):
            self._trajectories(sim)

    def finish(self, result: "Result", sim: "Simulation | None" = None) -> "Result":
        """Write the final state of the run (``result``), close every sink and put every file at
        its path (each renamed over an earlier one only once all are complete); returns ``result``.
        On an error (a full disk) nothing is put at any path."""
        if self.aborted:
            raise ValueError("finish(): this recorder was aborted (an interrupted or failed run); nothing was written")
        if self.closed:
            return result
        sim = sim if sim is not None else self._sim
        if sim is None:
            raise ValueError("finish(result, sim): no step was recorded; pass the Simulation the result came from")
        try:
            if self._sim is None:
                self._start(sim)
                self._sim = sim
            self._rows_from(sim.series, final=True)
            self._track_teams(sim)
            self._grids(sim)
            self._markers(sim)
            self._trajectories(sim)
            # the wall clock is left out, so that one seed gives one file, byte for byte
            summary = {k: v for k, v in result.summary.items() if k != "wall_clock_s"}
            for s in self.sinks:
                s.close(summary)
            for s in self.sinks:
                commit = getattr(s, "commit", None)
                if commit is not None:
                    commit()
        except BaseException:
            self.abort()
            raise
        self.closed = True
        return result

    def abort(self) -> None:
        """Drop the recording (a run that was interrupted or failed): the temporary files are
        removed and nothing is put at the paths, so an earlier file there stays as it was. A sink
        without ``discard()`` is closed instead. Does nothing once the recorder is finished."""
        if self.closed:
            return
        self.closed = self.aborted = True
        for s in self.sinks:
            discard = getattr(s, "discard", None)
            if discard is not None:
                discard()
        for s in self.sinks:
            if getattr(s, "discard", None) is None:
                s.close({"termination": "interrupted"})

    # ------------------------------------------------------------------ pieces
    def _start(self, sim: "Simulation") -> None:
        cfg = sim.config
        scenario = getattr(sim, "scenario", None)
        try:
            from ..scenario import scenario_to_dict

            scen = scenario_to_dict(scenario) if scenario is not None else {}
        except Exception:  # a scenario that cannot be written out is no reason to lose the recording
            scen = {}
        meta = Meta(shape=sim.grid.shape, resolution=sim.grid.resolution, origin=sim.grid.origin,
                    robots=sim.n_robots, comm_range=float(cfg.comm_range), sensor_range=float(cfg.sensor_range),
                    dt=float(cfg.dt), truth=sim.truth, scenario=scen)
        self._meta = meta
        self._margin = int(math.ceil(sim.sensor_cells)) + 2
        self._traj = [[] for _ in range(sim.n_robots)]
        for s in self.sinks:
            s.start(meta)

    def _rows_from(self, series, final: bool = False) -> None:
        t_all, xy_all = series.t, series.positions
        roles_all, teams_all, explored = series.roles, series.teams, series.explored
        headings = series.yaw
        n = len(t_all)
        every = self.rates.pose_every
        spacing = self.rates.path_spacing
        for k in range(self._rows, n):
            t = ns(t_all[k])
            xy, teams = xy_all[k], teams_all[k]
            for i, (x, y) in enumerate(xy.tolist()):
                tr = self._traj[i]
                if not tr or teams[i] >= 0 and math.hypot(x - tr[-1][0], y - tr[-1][1]) >= spacing:
                    tr.append((x, y, t))
            key = (tuple(roles_all[k].tolist()), tuple(teams.tolist()))
            if key != self._last_roles:
                self._last_roles = key
                info = {"t": round(float(t_all[k]), 9), "roles": role_names(key[0], self._sim.assigns_roles),
                        "team": list(key[1]), "active": [tm >= 0 for tm in key[1]],
                        "leaders": [i for i, r in enumerate(key[0]) if r and key[1][i] >= 0]}
                for s in self.sinks:
                    s.roles(t, info)
            if k % every == 0 or final and k == n - 1:
                for s in self.sinks:
                    s.poses(t, xy, roles_all[k], teams, headings[k])
                    s.coverage(t, float(explored[k]))
        self._rows = n

    def _track_teams(self, sim: "Simulation") -> None:
        teams = np.where(sim.active, sim.team_of, -1)
        members = _members(teams)
        if self._prev_members is not None and members != self._prev_members:
            for k in set(members) | set(self._prev_members):
                if members.get(k) != self._prev_members.get(k):
                    self._dirty.add(k)
        self._prev_members = members
        h, w = sim.grid.shape
        m = self._margin
        cells = np.floor(sim.xy[:, ::-1]).astype(np.int64)  # (row, col)
        for k, robots in members.items():
            rc = cells[list(robots)]
            box = [max(0, int(rc[:, 0].min()) - m), min(h, int(rc[:, 0].max()) + m + 1),
                   max(0, int(rc[:, 1].min()) - m), min(w, int(rc[:, 1].max()) + m + 1)]
            old = self._swept.get(k)
            self._swept[k] = box if old is None else [min(old[0], box[0]), max(old[1], box[1]),
                                                      min(old[2], box[2]), max(old[3], box[3])]

    def _grids(self, sim: "Simulation") -> None:
        t = ns(sim.t)
        self._t_grid = sim.t
        labels = sorted(self._prev_members or {})
        for k in labels:
            known = sim.beliefs[k].known
            if k not in self._copies or k in self._dirty:
                self._copies[k] = known.copy()
                self._t_full[k] = sim.t
                for s in self.sinks:
                    s.grid_full(t, k, known, None)
                continue
            r0, r1, c0, c1 = self._swept.get(k, (0, 0, 0, 0))
            old = self._copies[k]
            diff = known[r0:r1, c0:c1] != old[r0:r1, c0:c1]
            box = (0, 0, 0, 0)
            if diff.any():
                rows = np.flatnonzero(diff.any(axis=1))
                cols = np.flatnonzero(diff.any(axis=0))
                box = (r0 + int(rows[0]), r0 + int(rows[-1]) + 1, c0 + int(cols[0]), c0 + int(cols[-1]) + 1)
                a, b, c, d = box
                old[a:b, c:d] = known[a:b, c:d]
            if self.rates.full_period > 0 and _due(sim.t, self._t_full[k], self.rates.full_period):
                self._t_full[k] = sim.t
                for s in self.sinks:
                    s.grid_full(t, k, known, box)
            elif box[1] > box[0]:
                a, b, c, d = box
                for s in self.sinks:
                    s.grid_update(t, k, a, c, known[a:b, c:d], known)
        for k in [k for k in self._copies if k not in labels]:
            del self._copies[k]
            self._t_full.pop(k, None)
            for s in self.sinks:
                s.grid_clear(t, k)
        self._dirty.clear()
        self._swept.clear()
        self._frontier(sim, t, labels)

    def _frontier(self, sim: "Simulation", t: int, labels: list[int]) -> None:
        w = sim.grid.shape[1]
        chunks = []
        for k in labels:
            flat = sim.beliefs[k].frontier_flat()
            rows, cols = flat // w, flat % w
            block = 1
            while len(rows) > self.rates.max_frontier_points:
                block *= 2
                keys = np.unique((rows // 2) * (w // block + 2) + cols // 2)
                rows, cols = keys // (w // block + 2), keys % (w // block + 2)
            centre = (np.column_stack([cols, rows]) + 0.5) * block
            xy = sim.grid.to_world(np.minimum(centre, np.array([w, sim.grid.shape[0]], dtype=np.float64)))
            chunks.append(np.column_stack([xy, np.zeros(len(xy)), np.full(len(xy), k, dtype=np.float64)]))
        points = np.concatenate(chunks) if chunks else np.empty((0, 4))
        for s in self.sinks:
            s.frontier(t, points)

    def _markers(self, sim: "Simulation") -> None:
        t = ns(sim.t)
        self._t_marker = sim.t
        xy = sim.xy_world
        teams = sim.labels  # the radio's sub-teams (with maps sent by messages, not the maps)
        i, j = sim.links().T  # as the step drew them (walls, the radio model, random loss)
        segments = np.stack([xy[i], xy[j]], axis=1)
        paths = {r: np.vstack([xy[r], wp]) for r, wp in sim.planned_paths().items()}
        for s in self.sinks:
            s.links(t, segments, teams[i])
            s.plans(t, paths)

    def _trajectories(self, sim: "Simulation") -> None:
        t = ns(sim.t)
        self._t_path = sim.t
        xy = sim.xy_world
        out = []
        for r, tr in enumerate(self._traj):
            pts = np.array([(x, y) for x, y, _ in tr] + [tuple(xy[r])], dtype=np.float64)
            stamps = np.array([s for _, _, s in tr] + [t], dtype=np.int64)
            out.append((pts, stamps))
        for s in self.sinks:
            s.trajectories(t, out)

