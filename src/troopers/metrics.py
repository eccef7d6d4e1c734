"""The result of a run: time series and the summary metrics, all in simulated time.

Metrics follow docs/model.md (and Explore-Bench's T_90 / T_total): the explored fraction of the
free area reachable from the starts over time; the times to 50, 90 and 99 % and to completion;
path length per robot; the overlap rate (each robot's own sensed area summed over the area sensed
by anyone, minus 1) and the coverage spread across robots (coefficient of variation of the own
sensed areas); stalls; role changes; wall contacts and the smallest clearance to a wall; the
termination reason. Wall-clock time is reported apart, and is the only field that differs between
two runs with the same seed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator

import numpy as np

from ._files import atomic_write_text
from .grid import Grid
from .manifest import run_manifest

if TYPE_CHECKING:
    pass

__all__ = ["Series", "Result", "first_time_at", "contact_metrics", "mission_summary", "CLEARANCE_CAP"]

#: ``min_clearance`` is measured up to this distance [m]: a run that never came closer to a wall
#: reports this value.
CLEARANCE_CAP = 0.5


class Series:
    """Per-step records of a run, planar or 3-D: time, explored fraction, positions, the heading
    (yaw, radians; with ``pitch`` the MAVs' pitch too), roles, sub-teams (-1 for a lost robot) and
    which robots the potential field moved in the step that led there. Arrays double when full, so
    a planar step costs ``37 n + 16`` bytes (``n`` robots) however long the mission. Positions are
    kept in cell (voxel) coordinates, :attr:`cells`, and given in metres by ``to_world`` when
    read, :attr:`positions`. Row 0 is t = 0, with the roles of the first decision."""

    def __init__(self, robots: int, dims: int, to_world: Callable[[np.ndarray], np.ndarray], pitch: bool = False,
                 capacity: int = 1024) -> None:
        self._n = 0
        self._to_world = to_world
        self._t = np.empty(capacity)
        self._explored = np.empty(capacity)
        self._pos = np.empty((capacity, robots, dims))
        self._yaw = np.empty((capacity, robots))
        self._pitch = np.empty((capacity, robots)) if pitch else None
        self._roles = np.empty((capacity, robots), dtype=np.int64)
        self._driven = np.empty((capacity, robots), dtype=bool)
        self._teams = np.empty((capacity, robots), dtype=np.int32)

    def record(self, sim: Any) -> None:
        """Append the state of ``sim`` now (it has ``t``, ``explored_fraction``, its positions in
        cells, ``yaw`` (and ``pitch``), ``roles``, ``field_driven`` and ``labels``)."""
        if self._n == len(self._t):
            for name in ("_t", "_explored", "_pos", "_yaw", "_pitch", "_roles", "_driven", "_teams"):
                old = getattr(self, name)
                if old is not None:
                    grown = np.empty((2 * len(old), *old.shape[1:]), dtype=old.dtype)
                    grown[: len(old)] = old
                    setattr(self, name, grown)
        k = self._n
        self._t[k] = sim.t
        self._explored[k] = sim.explored_fraction
        self._pos[k] = sim._cells()
        self._yaw[k] = sim.yaw
        if self._pitch is not None:
            self._pitch[k] = sim.pitch
        self._roles[k] = sim.roles
        self._driven[k] = sim.field_driven
        self._teams[k] = sim.labels
        self._n += 1

    def amend_start(self, sim: Any) -> None:
        """Row 0 (t = 0, recorded before any decision) takes the roles and drive of the first one."""
        self._roles[0] = sim.roles
        self._driven[0] = sim.field_driven

    def __len__(self) -> int:
        return self._n

    @property
    def t(self) -> np.ndarray:
        return self._t[: self._n]

    @property
    def explored(self) -> np.ndarray:
        return self._explored[: self._n]

    @property
    def cells(self) -> np.ndarray:
        """``(steps + 1, n, d)`` positions in cell (voxel) coordinates."""
        return self._pos[: self._n]

    @property
    def positions(self) -> np.ndarray:
        """``(steps + 1, n, d)`` positions in metres (a new array)."""
        return self._to_world(self._pos[: self._n])

    @property
    def yaw(self) -> np.ndarray:
        return self._yaw[: self._n]

    @property
    def pitch(self) -> np.ndarray | None:
        return None if self._pitch is None else self._pitch[: self._n]

    @property
    def roles(self) -> np.ndarray:
        return self._roles[: self._n]

    @property
    def field_driven(self) -> np.ndarray:
        return self._driven[: self._n]

    @property
    def teams(self) -> np.ndarray:
        return self._teams[: self._n]


def first_time_at(t: np.ndarray, fraction: np.ndarray, level: float) -> float | None:
    """First time at which ``fraction`` reaches ``level``; None if it never does."""
    hit = np.flatnonzero(fraction >= level - 1e-12)
    return float(t[hit[0]]) if len(hit) else None


def contact_metrics(t: np.ndarray, teams: np.ndarray) -> tuple[float | None, float | None]:
    """How the radio held the team together, from the sub-teams of every step (``teams``:
    ``(steps + 1, n)`` labels, -1 once lost; robots that share a label share a map):

    - the *link up-time*: each robot's share of its active steps in a sub-team with at least one
      other active robot, averaged over the robots;
    - the *mean knowledge age* [s]: over every step and ordered pair of active robots, how long
      ago the two last shared a sub-team (0 while they do; since the start if never), which is the
      age of what one knows of the other's map when maps merge on contact (when they are sent by
      messages the summary takes the age of the maps as sent instead,
      :meth:`troopers.exchange.MapExchange.mean_age`).

    Both are None for a one-robot team. The cost follows the changes of sub-teams, not the steps.

    >>> t = np.arange(5) * 1.0
    >>> teams = np.array([[0, 0], [0, 1], [0, 1], [0, 0], [0, 0]])
    >>> contact_metrics(t, teams)  # apart at t = 1, 2: ages 1 and 2 s for both ordered pairs
    (0.6, 0.6)
    """
    steps, n = teams.shape
    if n < 2:
        return None, None
    change = np.flatnonzero(np.any(teams[1:] != teams[:-1], axis=1)) + 1
    others = ~np.eye(n, dtype=bool)
    last = np.zeros((n, n))  # when each pair last shared a sub-team (0: the start)
    up = np.zeros(n)
    alive = np.zeros(n)
    age_sum, pair_steps = 0.0, 0
    for s0, s1 in zip(np.concatenate([[0], change]), np.concatenate([change, [steps]])):
        labels = teams[s0]
        act = labels >= 0
        both = act[:, None] & act[None, :] & others
        together = both & (labels[:, None] == labels[None, :])
        apart = both & ~together
        k = int(s1 - s0)
        up += k * together.any(axis=1)
        alive += k * act
        age_sum += float(t[s0:s1].sum()) * int(apart.sum()) - k * float(last[apart].sum())
        pair_steps += k * int(both.sum())
        last[together] = t[s1 - 1]
    seen = alive > 0
    uptime = float((up[seen] / alive[seen]).mean()) if seen.any() else None
    return uptime, (age_sum / pair_steps if pair_steps else None)


def _num(x: float | None, nd: int = 6) -> float | None:
    return None if x is None else round(float(x), nd)


def mission_summary(sim: Any, t: np.ndarray, explored: np.ndarray, head: dict[str, Any], min_clearance: float | None,
                    wall_clock_s: float) -> dict[str, Any]:
    """The summary metrics of a run of ``sim`` (planar or 3-D), after ``head`` (what names the
    run: strategy, map, seed, team, sensor): the settings, how it ended, the explored fraction
    and the times it reached 50, 90 and 99 %, path lengths, overlap, stalls, roles, how the radio
    held the team together (:func:`contact_metrics`), the bytes each robot sent when maps are
    sent by messages (:mod:`troopers.exchange`; None when they merge at once), contacts."""
    own = sim.own_count.astype(np.float64)
    cfg = sim.config
    uptime, age = contact_metrics(t, sim.series.teams)
    sent = None if sim.exchange is None else sim.exchange.bytes_sent
    if sim.exchange is not None:  # the age of the maps as sent, not of the last contact
        age = sim.exchange.mean_age()
    return {
        **head,
        "comm_range": None if math.isinf(cfg.comm_range) else cfg.comm_range,
        "dt": cfg.dt,
        "t_max": cfg.t_max,
        "termination": sim.termination or "running",
        "sim_time": _num(sim.t),
        "steps": sim.steps,
        "explored_fraction": _num(explored[-1]),
        "t_50": _num(first_time_at(t, explored, 0.5)),
        "t_90": _num(first_time_at(t, explored, 0.9)),
        "t_99": _num(first_time_at(t, explored, 0.99)),
        "t_complete": _num(sim.t) if sim.termination == "complete" else None,
        "path_length": [_num(v, 4) for v in sim.travelled],
        "path_length_total": _num(sim.travelled.sum(), 4),
        "overlap_rate": _num(own.sum() / sim.n_seen - 1.0 if sim.n_seen else 0.0),
        "coverage_spread": _num(own.std() / own.mean() if own.mean() > 0 else 0.0),
        "stalls": sim.stalls,
        "stall_time_total": _num(sim.stall_time_total()),
        "role_changes": sim.role_changes,
        "leaders_max": sim.leaders_max,
        "link_uptime": _num(uptime),
        "knowledge_age_mean": _num(age),
        "bytes_sent": None if sent is None else [int(v) for v in sent],
        "bytes_sent_total": None if sent is None else int(sent.sum()),
        "merge_time_mean": None if sim.exchange is None or not sim.exchange.merges
        else _num(float(np.mean([m[3] for m in sim.exchange.merges]))),
        "wall_contacts": int(sim.contacts.sum()),
        "min_clearance": min_clearance,
        "wall_clock_s": round(wall_clock_s, 4),
        "events": len(sim.events),
    }


@dataclass
class Result:
    """Everything a run produced.

    Attributes
    ----------
    summary
        The summary metrics (also readable as attributes: ``result.t_90``).
    t, explored
        Simulated time [s] and explored fraction at every step.
    trajectories
        ``(steps + 1, robots, d)`` positions in world metres (``d`` = 2, or 3 for MAVs).
    roles
        ``(steps + 1, robots)`` role per step (1 leader, 0 trooper).
    teams
        ``(steps + 1, robots)`` sub-team per step (robots that can reach each other over the
        radio share one map); -1 once a robot is lost.
    belief
        The union of the sub-teams' final maps (``int8`` -1 / 0 / 1; voxels in 3-D).
    grid
        The ground truth (a :class:`~troopers.grid.Grid`, or the
        :class:`~troopers.space.world.VoxelWorld` of a 3-D run).
    yaw, pitch
        ``(steps + 1, robots)`` heading per step [rad, from +x towards +y] (None: not
        recorded), and the MAVs' pitch [rad] in 3-D (None in the plane).

    A 3-D run's summary carries the planar keys plus ``dimension`` (3), ``sensor_fov_deg`` and
    the volumes.
    """

    summary: dict[str, Any]
    t: np.ndarray
    explored: np.ndarray
    trajectories: np.ndarray
    roles: np.ndarray
    teams: np.ndarray
    belief: np.ndarray
    grid: Grid
    events: list[dict] = field(default_factory=list)
    scenario: Any = None  # the Scenario that was run, if any (its manifest.json reproduces the run)
    yaw: np.ndarray | None = None
    pitch: np.ndarray | None = None

    def __getattr__(self, name: str) -> Any:
        summary = self.__dict__.get("summary", {})
        if name in summary:
            return summary[name]
        raise AttributeError(name)

    @property
    def coverage(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, explored_fraction)`` arrays."""
        return self.t, self.explored

    def to_frame(self) -> Any:
        """The coverage series as a ``pandas.DataFrame`` (``t``, ``explored_fraction``).

        Needs pandas (not a dependency of the core).
        """
        import pandas as pd

        return pd.DataFrame({"t": self.t, "explored_fraction": self.explored})

    def summary_json(self) -> str:
        return json.dumps(self.summary, indent=2, allow_nan=False) + "\n"

    def coverage_csv(self) -> str:
        lines = ["t,explored_fraction"]
        lines += [f"{t:.6g},{f:.6f}" for t, f in zip(self.t, self.explored)]
        return "\n".join(lines) + "\n"

    def trajectories_csv(self) -> str:
        """One row per step and robot: ``t, robot, x, y, role, team, heading_deg`` (metres; role
        ``leader`` or ``trooper``; the sub-team, -1 once the robot is lost; the heading in degrees
        from +x towards +y, empty when not recorded); in 3-D ``t, robot, x, y, z, yaw_deg,
        pitch_deg, role, team``."""
        return "".join(self._trajectory_rows())

    def _trajectory_rows(self, rows_per_chunk: int = 65536) -> Iterator[str]:
        """:meth:`trajectories_csv` in chunks of about ``rows_per_chunk`` rows (a whole store
        mission of 200 robots is millions of rows)."""
        space = self.trajectories.shape[2] == 3
        yield "t,robot,x,y,z,yaw_deg,pitch_deg,role,team\n" if space else "t,robot,x,y,role,team,heading_deg\n"
        names = ("trooper", "leader")
        yaw = None if self.yaw is None else np.degrees(self.yaw)
        pitch = None if self.pitch is None else np.degrees(self.pitch)
        n = self.trajectories.shape[1]
        steps = max(1, rows_per_chunk // max(n, 1))
        for k0 in range(0, len(self.t), steps):
            lines = []
            for k in range(k0, min(k0 + steps, len(self.t))):
                t = self.t[k]
                for i in range(n):
                    role, team = names[int(self.roles[k, i])], int(self.teams[k, i])
                    if space:
                        x, y, z = self.trajectories[k, i]
                        lines.append(f"{t:.6g},{i},{x:.4f},{y:.4f},{z:.4f},{yaw[k, i]:.2f},{pitch[k, i]:.2f},"
                                     f"{role},{team}\n")
                    else:
                        x, y = self.trajectories[k, i]
                        heading = "" if yaw is None else f"{yaw[k, i]:.2f}"
                        lines.append(f"{t:.6g},{i},{x:.4f},{y:.4f},{role},{team},{heading}\n")
            yield "".join(lines)

    def events_csv(self) -> str:
        """One row per event: ``t, kind, robot, detail`` (``lost``, ``stall``, ``role`` with
        the new role as detail, or ``merged``: two robots' maps agree again after a reconnection,
        the other robot and the seconds it took as detail, with maps sent by messages)."""
        lines = ["t,kind,robot,detail"]
        lines += [f"{e['t']:.6g},{e['kind']},{e['robot']},{e.get('role', e.get('detail', ''))}" for e in self.events]
        return "\n".join(lines) + "\n"

    def save(self, out_dir: str | Path) -> Path:
        """Write ``summary.json``, ``coverage.csv``, ``trajectories.csv``, ``events.csv`` and,
        for a run of a scenario, ``manifest.json`` (which ``troopers animate`` replays) into
        ``out_dir``, each atomically."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "summary.json", self.summary_json())
        atomic_write_text(out / "coverage.csv", self.coverage_csv())
        atomic_write_text(out / "trajectories.csv", self._trajectory_rows())
        atomic_write_text(out / "events.csv", self.events_csv())
        if self.scenario is not None:
            ran = self.scenario.replace(seed=self.summary["seed"])  # the seed the run was given
            atomic_write_text(out / "manifest.json", json.dumps(run_manifest(ran), indent=2) + "\n")
        return out

    def is_finite(self) -> bool:
        """True when no trajectory value or summary number is NaN or infinite."""
        nums = [v for v in self.summary.values() if isinstance(v, float)]
        return bool(np.isfinite(self.trajectories).all()) and all(math.isfinite(v) for v in nums)
