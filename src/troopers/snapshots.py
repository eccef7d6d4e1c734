"""Belief snapshots for animations, recorded during a run or by replaying a run folder.

A :class:`Recorder` is an ``on_step`` callback of :meth:`~troopers.sim.Simulation.run`. It keeps
at most ``max_frames`` snapshots of what the team knows (the union of the sub-teams' maps), each
stored as the cells that became known since the previous one. Knowledge only grows
(docs/model.md), so every cell enters one delta and the memory is bounded by the map size, whatever
the length of the mission. It starts with a snapshot at t = 0 and after every step; whenever more than
``max_frames`` are kept, neighbours are merged pairwise and the interval doubles, so the frames
stay evenly spaced in simulated time. With each snapshot it keeps the way points left to every
robot that follows a planned path (the leaders' shortest paths to their frontier, Renzaglia &
Martinelli 2010, section III-A), so that a frame can show where each leader is heading.

Runs are deterministic, so :func:`replay_run` rebuilds a run from its ``manifest.json`` and
checks it against its ``summary.json`` before anything is drawn.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .belief import union_known
from .errors import ReplayError, cut_text
from .scenario import build_simulation, read_manifest

if TYPE_CHECKING:
    from .metrics import Result
    from .sim import Simulation

__all__ = ["Snapshots", "Recorder", "replay_run", "replay_checked", "run_folder_summary",
           "frame_interval", "ReplayError", "CHECKED_KEYS", "ANIMATION_FRAMES"]

#: Summary fields a replay must reproduce exactly.
CHECKED_KEYS = ("termination", "steps", "sim_time", "explored_fraction", "path_length_total", "role_changes")


@dataclass
class Snapshots:
    """Frames of a run: the step of each and the cells (flat indices) that became known by then;
    ``paths`` (optional) holds, per frame, ``robot -> way points left (k, 2)`` in world metres for
    the robots that follow a planned path, the last way point being the target; ``links``
    (optional) the radio links of the frame's step as the run recorded them
    (:meth:`troopers.loop.TeamLoop.links`: ``(k, 2)`` pairs ``i < j``).

    Examples
    --------
    >>> s = Snapshots(shape=(2, 2), steps=[1, 2], cells=[np.array([0]), np.array([3])],
    ...               values=[np.array([0], np.int8), np.array([1], np.int8)])
    >>> [k.tolist() for k in s.beliefs()]
    [[[0, -1], [-1, -1]], [[0, -1], [-1, 1]]]
    """

    shape: tuple[int, int]
    steps: list[int]
    cells: list[np.ndarray]
    values: list[np.ndarray]
    paths: list[dict[int, np.ndarray]] | None = None
    links: list[np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self.steps)

    def thinned(self, max_frames: int) -> "Snapshots":
        """The same run in at most ``max_frames`` frames: neighbours merged pairwise (as the
        :class:`Recorder` does) until few enough are left; the last frame is kept.

        >>> s = Snapshots((1, 4), [1, 2, 3, 4], [np.array([k]) for k in range(4)],
        ...               [np.array([0], np.int8)] * 4)
        >>> t = s.thinned(2)
        >>> t.steps, [c.tolist() for c in t.cells]
        ([2, 4], [[0, 1], [2, 3]])
        >>> Snapshots((1, 3), [0, 1, 2], [np.array([k]) for k in range(3)], [np.array([0], np.int8)] * 3).thinned(2).steps
        [0, 2]
        """
        if max_frames < 2:
            raise ValueError("max_frames must be >= 2")
        steps, cells, values = list(self.steps), list(self.cells), list(self.values)
        paths = list(self.paths) if self.paths is not None else [{} for _ in steps]
        links = list(self.links) if self.links is not None else [_NO_LINKS for _ in steps]
        while len(steps) > max_frames:
            steps, cells, values, paths, links = _merge_pairs(steps, cells, values, paths, links)
        return Snapshots(self.shape, steps, cells, values, paths if self.paths is not None else None,
                         links if self.links is not None else None)

    def beliefs(self):
        """Yield the known map (``int8`` -1 / 0 / 1) of every frame in turn (one buffer, updated)."""
        known = np.full(self.shape, -1, dtype=np.int8)
        for cells, values in zip(self.cells, self.values):
            known.flat[cells] = values
            yield known


_NO_LINKS = np.zeros((0, 2), dtype=np.int64)


def _merge_pairs(steps: list[int], cells: list[np.ndarray], values: list[np.ndarray],
                 paths: list[dict[int, np.ndarray]], links: list[np.ndarray]) -> tuple[list, list, list, list, list]:
    """Frames merged pairwise: each pair becomes its later frame, with the cells of both; the
    frame of t = 0 (step 0) is kept as it is."""
    first = 1 if steps and steps[0] == 0 else 0
    out: tuple[list, list, list, list, list] = (steps[:first], cells[:first], values[:first], paths[:first],
                                                links[:first])
    for i in range(first, len(steps), 2):
        j = min(i + 2, len(steps))
        out[0].append(steps[j - 1])
        out[1].append(np.concatenate(cells[i:j]))
        out[2].append(np.concatenate(values[i:j]))
        out[3].append(paths[j - 1])
        out[4].append(links[j - 1])
    return out


#: Frames an animation keeps by default (a replay page keeps more: ``viz.replay_page.REPLAY_FRAMES``).
ANIMATION_FRAMES = 150


class Recorder:
    """``on_step`` callback keeping at most ``max_frames`` evenly spaced belief snapshots.

    ``every`` is the first interval in steps; when the length of the run is known (a replay),
    ``ceil(steps / (max_frames - 2))`` gives at most ``max_frames`` frames (t = 0, every
    ``every`` steps, the end) with no merging. Call
    :meth:`finish` with the run's result to add the final state.

    Examples
    --------
    >>> from troopers import Scenario
    >>> from troopers.scenario import build_simulation
    >>> rec = Recorder(max_frames=10)
    >>> result = build_simulation(Scenario(map="open", robots=2, t_max=20.0)).run(seed=0, on_step=rec)
    >>> snaps = rec.finish(result)
    >>> 5 <= len(snaps) <= 11 and snaps.steps[-1] == result.steps
    True
    """

    def __init__(self, max_frames: int = ANIMATION_FRAMES, every: int = 1) -> None:
        if max_frames < 2 or every < 1:
            raise ValueError("max_frames must be >= 2 and every >= 1")
        self.max_frames = max_frames
        self.every = every
        self._known: np.ndarray | None = None
        self._steps: list[int] = []
        self._cells: list[np.ndarray] = []
        self._values: list[np.ndarray] = []
        self._paths: list[dict[int, np.ndarray]] = []
        self._links: list[np.ndarray] = []
        self._sim: Any = None

    def __call__(self, sim: "Simulation") -> None:
        self._sim = sim  # (its final state gives the last frame's links)
        if sim.steps % self.every == 0 and sim.beliefs:
            self._capture(sim.steps, union_known(sim.beliefs), sim.planned_paths(), sim.links())

    def _capture(self, step: int, union: np.ndarray, paths: dict[int, np.ndarray] | None = None,
                 links: np.ndarray | None = None) -> None:
        if self._known is None:
            self._known = np.full(union.shape, -1, dtype=np.int8)
        cells = np.flatnonzero((self._known < 0) & (union >= 0))
        values = union.flat[cells].astype(np.int8)
        self._known.flat[cells] = values
        self._steps.append(step)
        self._cells.append(cells)
        self._values.append(values)
        self._paths.append(paths or {})
        self._links.append(_NO_LINKS if links is None else np.asarray(links, dtype=np.int64).reshape(-1, 2))
        if len(self._steps) > self.max_frames:
            self._thin()

    def _thin(self) -> None:
        """Merge frames pairwise and double the interval."""
        self._steps, self._cells, self._values, self._paths, self._links = _merge_pairs(
            self._steps, self._cells, self._values, self._paths, self._links)
        self.every *= 2

    def finish(self, result: "Result") -> Snapshots:
        """The snapshots, ending with the final state of ``result``."""
        shape = result.grid.shape
        if not self._steps or self._steps[-1] != result.steps:
            final = result.belief if result.belief is not None else self._known
            sim = self._sim if self._sim is not None and self._sim.steps == result.steps else None
            self._capture(result.steps, final if final is not None else np.full(shape, -1, dtype=np.int8),
                          links=None if sim is None else sim.links())
        return Snapshots(shape=shape, steps=list(self._steps), cells=list(self._cells),
                         values=list(self._values), paths=list(self._paths), links=list(self._links))



def _summary_of(run_dir: Path) -> dict:
    path = run_dir / "summary.json"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReplayError(f"{path}: not found; it is needed to check the replay") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ReplayError(f"{path}: unreadable ({cut_text(str(exc) or type(exc).__name__, 200)})") from None
    if not isinstance(summary, dict):
        raise ReplayError(f"{path}: must be a JSON object of summary metrics, got {type(summary).__name__}")
    return summary


def _version_changes(manifest: dict) -> list[str]:
    from importlib import metadata

    changes = []
    versions = manifest.get("versions")
    if not isinstance(versions, dict):
        return ["versions: not recorded as a table of package versions"] if versions is not None else []
    for pkg, recorded in versions.items():
        try:
            now = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            now = None
        if recorded != now and pkg != "matplotlib":
            changes.append(f"{pkg} {recorded} -> {now}")
    return changes


def replay_checked(run_dir: str | Path, recorder: Callable[[Any], None],
              on_step: Callable[[Any], None] | None) -> "Result":
    """Re-simulate the run in ``run_dir`` from its ``manifest.json`` with ``recorder`` (and
    ``on_step``) called at t = 0 and after every step; checked against its ``summary.json``."""
    run_dir = Path(run_dir)
    scenario, manifest = read_manifest(run_dir / "manifest.json")
    recorded = _summary_of(run_dir)

    def step(sim: Any) -> None:
        recorder(sim)
        if on_step is not None:
            on_step(sim)

    result = build_simulation(scenario).run(seed=scenario.seed, on_step=step)
    diff = [f"{k} {recorded.get(k)!r} (recorded) vs {result.summary.get(k)!r} (replayed)"
            for k in CHECKED_KEYS if recorded.get(k) != result.summary.get(k)]
    if diff:
        changes = _version_changes(manifest)
        why = ("versions changed since the run: " + ", ".join(changes)) if changes else \
            "the map file or the code changed since the run"
        raise ReplayError(f"{run_dir}: the replay does not reproduce the recorded run ({'; '.join(diff)}); {why}")
    return result


def run_folder_summary(run_dir: str | Path) -> tuple[Path, dict]:
    """The run folder and its ``summary.json``, once its ``manifest.json`` reads (a clear
    :class:`ReplayError` or :class:`~troopers.errors.ScenarioError` before anything runs)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ReplayError(f"{run_dir}: not a folder; give the output folder of `troopers run`")
    read_manifest(run_dir / "manifest.json")  # a clear error before anything runs
    return run_dir, _summary_of(run_dir)


def frame_interval(recorded: dict, max_frames: int) -> int:
    """Steps between frames so that t = 0, the evenly spaced frames and the end fit ``max_frames``."""
    steps = recorded.get("steps")
    return -(-steps // max(1, max_frames - 2)) if isinstance(steps, int) and steps > 0 else 1


def replay_run(run_dir: str | Path, max_frames: int = 150,
               on_step: Callable[["Simulation"], None] | None = None) -> tuple["Result", Snapshots]:
    """Re-simulate the planar run in ``run_dir`` from its ``manifest.json``, recording snapshots.

    Raises :class:`ReplayError` when the folder is not a run folder, holds a 3-D run
    (:func:`troopers.viz.space.replay_space_run`) or when the replay differs from ``summary.json`` in any of
    :data:`CHECKED_KEYS` (naming the versions that changed).
    """
    run_dir, recorded = run_folder_summary(run_dir)
    if recorded.get("dimension") == 3:
        raise ReplayError(f"{run_dir}: a 3-D run; replay it with troopers.viz.space.replay_space_run")
    recorder = Recorder(max_frames, every=frame_interval(recorded, max_frames))
    result = replay_checked(run_dir, recorder, on_step)
    return result, recorder.finish(result)
