"""Experiment sweeps: the full factorial of scenario settings, times seeds, on any executor.

A sweep file (TOML, documented in ``docs/sweeps.md``) names a base scenario, settings applied to
every trial (``[set]``) and lists of values to cross (``[vary]``), both written with the keys of
a scenario file::

    name = "team-size"
    scenario = "../scenarios/paper-fig3.toml"   # base scenario (default: the built-in one)
    seeds = 10                                  # trials per combination
    root_seed = 2010

    [set]
    t_max = 300.0

    [vary]
    strategy.name = ["leader", "nearest"]
    team.robots = [2, 4, 6]

Seed ``k`` of every combination is the ``k``-th child of ``numpy.random.SeedSequence(root_seed)``,
so combinations are compared on the same deployments, and no result depends on the order in
which trials finish or on how many workers run them. Trials run on any
:class:`concurrent.futures.Executor` (a process pool, a Dask client's executor) or serially.

Results go to one folder, written as trials finish: ``runs.csv`` (one tidy row per trial:
parameters, seed, status, every summary metric), ``coverage.csv`` (explored fraction at every
whole second of simulated time) and ``timings.csv`` (wall-clock seconds per trial, kept apart so
that ``runs.csv`` is the same on every machine). An interrupted sweep loses at most the trials in
flight and ``resume=True`` runs only the others. At the end the files are sorted by trial, and
``summary.csv``, ``summary.md`` and the figures are written.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

from ._files import atomic_write_text, output_lock
from ._limits import env_limit
from .errors import ScenarioError, TroopersError, failed_run_text
from .scenario import DEFAULT_SCENARIO, Scenario, overrides_of_paths, parse_scenario, read_toml, resolve_map_source, run_scenario
from .stats import SUMMARY_COLUMNS, markdown_table, summarize_runs
from .warmup import warm_up

__all__ = ["Sweep", "Trial", "SweepRun", "load_sweep", "parse_sweep", "trial_seeds", "run_trial", "run_sweep",
           "open_executor", "RespawningProcessPool", "WORKER_RETRIES", "MAX_TRIALS", "check_trial_count", "read_runs", "read_coverage", "summarize", "RUN_METRICS"]

#: The summary metrics of a run that ``runs.csv`` holds (lists as JSON); ``events`` and the
#: wall-clock time are left out (the time goes to ``timings.csv``).
RUN_METRICS = ["strategy", "map", "robots", "sensor_range", "sensor", "kinematics", "comm_range", "dt", "t_max", "termination", "sim_time", "steps",
               "explored_fraction", "t_50", "t_90", "t_99", "t_complete", "path_length", "path_length_total",
               "overlap_rate", "coverage_spread", "stalls", "stall_time_total", "role_changes", "leaders_max", "link_uptime", "knowledge_age_mean", "bytes_sent", "bytes_sent_total", "merge_time_mean",
               "wall_contacts", "min_clearance"]
_TEXT = {"trial_id", "status", "error", "strategy", "map", "termination", "sensor", "kinematics", "scenario", "strategy.name", "map.source"}
_TOP = {"name", "scenario", "seeds", "root_seed", "set", "vary"}


@dataclass(frozen=True)
class Trial:
    """One run of a sweep: its place in the factorial, its varied values and its seed."""

    index: int
    trial_id: str
    params: tuple[tuple[str, Any], ...]
    seed_index: int
    seed: int
    scenario: Scenario


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its factors (key path -> values) and every trial."""

    name: str
    root_seed: int
    seeds: int
    factors: tuple[tuple[str, tuple[Any, ...]], ...]
    trials: tuple[Trial, ...]
    source: str = ""

    @property
    def keys(self) -> list[str]:
        return [k for k, _ in self.factors]

    @property
    def columns(self) -> list[str]:
        return ["trial", "trial_id", *self.keys, "seed_index", "seed", "status", "error", *RUN_METRICS]

    def definition(self) -> dict[str, Any]:
        """What identifies the sweep's trials (stored as ``sweep.json``, checked on resume)."""
        return {"name": self.name, "root_seed": self.root_seed, "seeds": self.seeds,
                "factors": {k: list(v) for k, v in self.factors},
                "trials": [{"trial": t.index, "trial_id": t.trial_id, "params": dict(t.params),
                            "seed_index": t.seed_index, "seed": t.seed} for t in self.trials]}


# ------------------------------------------------------------------------------ sweep files
def flatten_table(table: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(flatten_table(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def trial_seeds(root_seed: int, n: int) -> list[int]:
    """The seeds of trials ``0..n-1``: a 32-bit draw of each child of ``SeedSequence(root_seed)``.

    >>> trial_seeds(2010, 3) == trial_seeds(2010, 5)[:3]
    True
    """
    return [int(c.generate_state(1, np.uint32)[0]) for c in np.random.SeedSequence(root_seed).spawn(n)]


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every trial's scenario is checked before anything runs."""
    path = Path(path)
    return parse_sweep(read_toml(path, "sweep"), where=str(path), base_dir=path.parent)


#: The most trials a sweep or a comparison may have; ``TROOPERS_MAX_TRIALS`` raises it.
MAX_TRIALS = 100_000


def check_trial_count(n: int, where: str) -> None:
    """Refuse ``n`` trials above :data:`MAX_TRIALS` (or ``TROOPERS_MAX_TRIALS``) before any is built."""
    limit = env_limit("TROOPERS_MAX_TRIALS", MAX_TRIALS)
    if n > limit:
        raise ScenarioError(f"{where}: {n} trials, more than the limit of {limit} "
                            "(set TROOPERS_MAX_TRIALS to allow more)")


def parse_sweep(data: dict, where: str = "sweep", base_dir: Path | None = None) -> Sweep:
    """Validate the table of a sweep file (paths are relative to ``base_dir``)."""
    base_dir = base_dir or Path(".")
    for k in data:
        if k not in _TOP:
            raise ScenarioError(f"{where}: unknown key {k}; allowed: {', '.join(sorted(_TOP))}")
    name = data.get("name", Path(where).stem)
    seeds, root = data.get("seeds", 1), data.get("root_seed", 0)
    for key, v, low in (("seeds", seeds, 1), ("root_seed", root, 0)):
        if not isinstance(v, int) or isinstance(v, bool) or v < low:
            raise ScenarioError(f"{where}: {key} = {v!r}: must be an integer >= {low}")
    for key in ("set", "vary"):
        if not isinstance(data.get(key, {}), dict):
            raise ScenarioError(f"{where}: {key} must be a table ([{key}])")
    fixed = flatten_table(data.get("set", {}))
    vary = flatten_table(data.get("vary", {}))
    if "seed" in fixed or "seed" in vary:
        raise ScenarioError(f"{where}: seed cannot be set or varied: the seeds come from seeds and root_seed")
    if "scenario" in fixed:
        raise ScenarioError(f"{where}: set.scenario: name the base scenario at the top level or in [vary]")
    if "scenario" in data and "scenario" in vary:
        raise ScenarioError(f"{where}: give scenario at the top level or in [vary], not both")
    for key, values in vary.items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where}: vary.{key} = {values!r}: must be a non-empty list of values")
        if len(set(map(json.dumps, values))) != len(values):
            raise ScenarioError(f"{where}: vary.{key} = {values!r}: lists a value twice")
    if "scenario" in data and not isinstance(data["scenario"], str):
        raise ScenarioError(f"{where}: scenario = {data['scenario']!r}: must be a path to a scenario file")

    bases: dict[str, tuple[dict, Path | None]] = {}
    for s in vary.get("scenario", [data["scenario"]] if "scenario" in data else []):
        if not isinstance(s, str):
            raise ScenarioError(f"{where}: vary.scenario = {s!r}: must be a path to a scenario file")
        bases[s] = (read_toml(base_dir / s), (base_dir / s).parent)

    factors = tuple((k, tuple(v)) for k, v in vary.items())
    check_trial_count(math.prod(len(v) for _, v in factors) * seeds, where)
    seed_list = trial_seeds(root, seeds)
    trials: list[Trial] = []
    for combo in itertools.product(*(v for _, v in factors)):
        params = tuple(zip((k for k, _ in factors), combo))
        scenario = trial_scenario(dict(params), fixed, bases, data.get("scenario"), where, base_dir)
        for k, seed in enumerate(seed_list):
            key = json.dumps({"params": params, "seed_index": k, "root_seed": root}, sort_keys=True)
            trials.append(Trial(index=len(trials), trial_id=hashlib.sha1(key.encode()).hexdigest()[:12],
                                params=params, seed_index=k, seed=seed, scenario=scenario.replace(seed=seed)))
    worlds = {(str(t.scenario.map), t.scenario.resolution): t.scenario for t in trials}
    for key in sorted(worlds, key=str):
        worlds[key].load_world()  # a missing or malformed map fails now, not per trial
    return Sweep(name=str(name), root_seed=root, seeds=seeds, factors=factors, trials=tuple(trials), source=where)


def _resolved(value: Any, folder: Path | None) -> Any:
    """Paths (one, or a list) relative to the file that names them."""
    if isinstance(value, list):
        return [resolve_map_source(v, folder) for v in value]
    return resolve_map_source(value, folder)


def trial_scenario(params: dict, fixed: dict, bases: dict, top: str | None, where: str, sweep_dir: Path) -> Scenario:
    """The scenario of one combination: base file, then ``[set]``, then the varied values (map
    paths relative to the file that names them), by the one override rule
    (:meth:`~troopers.scenario.Scenario.with_overrides`)."""
    base_name = params.get("scenario", top)
    label = where + (f" (scenario {base_name})" if base_name else "")
    if base_name is None:
        base = DEFAULT_SCENARIO
    else:
        data, base_dir = bases[base_name]
        base = parse_scenario(copy.deepcopy(data), where=label, base_dir=base_dir)
    changes = {**fixed, **{k: v for k, v in params.items() if k != "scenario"}}
    for key in ("map.source", "strategy.plugin"):
        if key in changes:
            changes[key] = _resolved(changes[key], sweep_dir)
    return dataclasses.replace(base, source=label).with_overrides(overrides_of_paths(changes, label))


# ------------------------------------------------------------------------------ running
def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return str(value)


def _trial_fields(trial: Trial) -> dict[str, Any]:
    """The ``runs.csv`` fields that name a trial: its place, varied values and seed."""
    return {"trial": trial.index, "trial_id": trial.trial_id, **dict(trial.params),
            "seed_index": trial.seed_index, "seed": trial.seed}


def run_trial(trial: Trial) -> dict[str, Any]:
    """Run one trial; never raises: an error is returned in the outcome.

    Returns ``row`` (the ``runs.csv`` fields), ``coverage`` (``(t, explored)`` at every whole
    second of simulated time, and at the end) and ``wall_clock_s``.
    """
    row = _trial_fields(trial)
    warm_up([trial.scenario])  # once per worker process: a machine's workers compile one at a time
    start = time.perf_counter()
    try:
        result = run_scenario(trial.scenario)
    except Exception as exc:  # recorded, so that one bad trial does not stop the sweep
        return {"row": {**row, "status": "error", "error": failed_run_text(exc)}, "coverage": [],
                "wall_clock_s": time.perf_counter() - start}
    s = result.summary
    t, ex = result.t, result.explored
    marks = np.arange(0.0, math.floor(t[-1] + 1e-9) + 1.0)
    idx = np.searchsorted(t, marks + 1e-9, side="right") - 1
    coverage = [(float(m), round(float(ex[i]), 6)) for m, i in zip(marks, idx)]
    if coverage[-1][0] < t[-1]:
        coverage.append((round(float(t[-1]), 6), round(float(ex[-1]), 6)))
    row.update({"status": "ok", "error": None, **{k: s[k] for k in RUN_METRICS}})
    return {"row": row, "coverage": coverage, "wall_clock_s": time.perf_counter() - start}


#: Seconds an interrupted sweep gives its running workers to stop before it kills them.
STOP_GRACE_S = 2.0

#: How many times a trial whose worker process died (the OOM killer, a crash) is run again.
WORKER_RETRIES = 2


def finished_trials(trials: Sequence[Trial], executor: Executor | None, in_flight: int) -> Iterator[dict[str, Any]]:
    """Outcomes of ``trials`` as they finish, with at most ``in_flight`` submitted at a time.

    A trial whose worker died is submitted again (up to :data:`WORKER_RETRIES` times; a
    :class:`RespawningProcessPool` replaces its broken pool), then recorded as an error."""
    if executor is None:
        yield from map(run_trial, trials)
        return
    todo = iter(trials)
    pending: dict[Future, tuple[Trial, int]] = {}

    def fill() -> None:
        for trial in itertools.islice(todo, max(0, in_flight - len(pending))):
            pending[executor.submit(run_trial, trial)] = (trial, 0)

    fill()
    try:
        while pending:
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for future in done:
                trial, tries = pending.pop(future)
                try:
                    yield future.result()
                except BrokenProcessPool as exc:
                    if tries < WORKER_RETRIES:
                        pending[executor.submit(run_trial, trial)] = (trial, tries + 1)
                    else:
                        yield _worker_failed(trial, exc)
                except Exception as exc:  # the worker itself failed otherwise
                    yield _worker_failed(trial, exc)
            fill()
    finally:
        for future in pending:
            future.cancel()


def _worker_failed(trial: Trial, exc: BaseException) -> dict[str, Any]:
    return {"row": {**_trial_fields(trial), "status": "error", "error": f"worker failed: {type(exc).__name__}: {exc}"},
            "coverage": [], "wall_clock_s": None}


def _exit_with_parent(parent: int) -> None:
    """In a worker process: exit when the process that started it is gone (killed, say), instead
    of waiting on its pipe forever."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="troopers-parent-watch").start()


class RespawningProcessPool(Executor):
    """A process pool that replaces itself when a worker dies (the OOM killer, a crash), so that
    the next submissions run; the futures of the broken pool fail with ``BrokenProcessPool``, and
    :func:`finished_trials` submits their trials again. Workers exit by themselves if this process dies."""

    def __init__(self, max_workers: int):
        self._workers = max_workers
        self._pool = self._new()
        self.respawned = 0

    def _new(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self._workers, initializer=_exit_with_parent, initargs=(os.getpid(),))

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        try:
            return self._pool.submit(fn, *args, **kwargs)
        except BrokenProcessPool:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new()
            self.respawned += 1
            return self._pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)

    def stop(self, grace: float = STOP_GRACE_S) -> None:
        """Cancel the trials not started and end the running ones: each worker is asked to stop
        (SIGTERM), and killed if it has not after ``grace`` seconds. For an interrupted sweep,
        whose finished trials are recorded already and whose running ones would be dropped."""
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        deadline = time.monotonic() + grace
        for process in processes:
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(1.0)


class _Store:
    """The sweep's folder: appends rows as trials finish, and can pick up an earlier attempt."""

    FILES = {"runs": "runs.csv", "coverage": "coverage.csv", "timings": "timings.csv"}

    def __init__(self, out: Path, sweep: Sweep, resume: bool, keep_errors: bool = False):
        self.out, self.sweep = out, sweep
        self.headers = {"runs": sweep.columns, "coverage": ["trial_id", "t", "explored_fraction"],
                        "timings": ["trial_id", "wall_clock_s"]}
        definition = json.dumps(sweep.definition(), indent=1) + "\n"
        runs = out / self.FILES["runs"]
        if not resume and runs.exists():
            raise ScenarioError(f"{out}: already holds a sweep (runs.csv); pass --resume to finish it, "
                                "or choose another --out")
        if resume and (out / "sweep.json").exists() and (out / "sweep.json").read_text() != definition:
            raise ScenarioError(f"{out}: was written by a different sweep definition; "
                                "cannot resume it with this file (choose another --out)")
        ids = {t.trial_id for t in sweep.trials}
        # read (and check) everything before writing anything: a refused resume leaves the folder as it was
        runs_rows = [r for r in self._read("runs") if r["trial_id"] in ids and (keep_errors or r["status"] == "ok")]
        self.done = {r["trial_id"] for r in runs_rows}
        kept = {"runs": runs_rows, "coverage": [r for r in self._read("coverage") if r["trial_id"] in self.done],
                "timings": [r for r in self._read("timings") if r["trial_id"] in self.done]}
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "sweep.json", definition)
        for kind, rows in kept.items():  # drops rows of trials in flight when stopped, and failed ones to retry
            self._write(kind, rows)
        self._handles = {kind: open(out / name, "a", newline="", encoding="utf-8") for kind, name in self.FILES.items()}

    def _read(self, kind: str) -> list[dict[str, str]]:
        path = self.out / self.FILES[kind]
        if not path.exists():
            return []
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header != self.headers[kind]:
                if header is not None:
                    raise ScenarioError(f"{path}: its columns differ from this sweep's; cannot resume")
                return []
            return [dict(zip(header, r)) for r in reader if len(r) == len(header)]

    def _write(self, kind: str, rows: Iterable[dict[str, str]]) -> None:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self.headers[kind], lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.out / self.FILES[kind], buf.getvalue())

    def _append(self, kind: str, rows: Iterable[Sequence[Any]]) -> None:
        fh = self._handles[kind]
        csv.writer(fh, lineterminator="\n").writerows([[_cell(v) for v in r] for r in rows])
        fh.flush()
        os.fsync(fh.fileno())

    def add(self, outcome: dict[str, Any]) -> None:
        """Record a finished trial; its ``runs.csv`` row goes last and marks it done."""
        row = outcome["row"]
        self._append("coverage", [(row["trial_id"], t, f) for t, f in outcome["coverage"]])
        self._append("timings", [(row["trial_id"], outcome["wall_clock_s"])])
        self._append("runs", [[row.get(c) for c in self.sweep.columns]])
        self.done.add(row["trial_id"])

    def close(self) -> None:
        for fh in self._handles.values():
            fh.close()

    def finish(self) -> None:
        """Sort every file by trial, so that it is the same however the trials were run."""
        self.close()
        order = {t.trial_id: t.index for t in self.sweep.trials}
        for kind in self.FILES:
            rows = self._read(kind)
            rows.sort(key=lambda r: (order[r["trial_id"]], float(r["t"]) if kind == "coverage" else 0.0))
            self._write(kind, rows)


@dataclass
class SweepRun:
    """What :func:`run_sweep` did: the folder, how many trials ran now and how many were done before."""

    out: Path
    ran: int
    skipped: int
    errors: int
    summary: list[dict[str, Any]]


def run_sweep(sweep: Sweep, out: str | Path, executor: Executor | None = None, resume: bool = False,
              in_flight: int | None = None, progress: Callable[[int, int], None] | None = None,
              figures: bool = True, keep_errors: bool = False) -> SweepRun:
    """Run every trial of ``sweep`` not yet in ``out`` and write the results (see the module doc).

    ``executor`` None runs the trials one after the other in this process; ``in_flight`` bounds
    how many are submitted at once (default: twice the cores), which is what an interruption
    can lose. ``progress(done, total)`` is called at the start and as each trial is recorded.
    With ``resume``, trials recorded as errors are run again unless ``keep_errors``. The folder
    is locked for the duration (:func:`~troopers._files.output_lock`).
    """
    out = Path(out)
    with output_lock(out):
        return _run_sweep(sweep, out, executor, resume, in_flight, progress, figures, keep_errors)


def _run_sweep(sweep: Sweep, out: Path, executor: Executor | None, resume: bool, in_flight: int | None,
               progress: Callable[[int, int], None] | None, figures: bool, keep_errors: bool) -> SweepRun:
    store = _Store(out, sweep, resume, keep_errors)
    todo = [t for t in sweep.trials if t.trial_id not in store.done]
    skipped = len(sweep.trials) - len(todo)
    ran = errors = 0
    if progress is not None:
        progress(skipped, len(sweep.trials))
    warm_up([t.scenario for t in todo], builtin_only=True)  # compiled here once, the workers load the cache
    try:
        for outcome in finished_trials(todo, executor, in_flight or 2 * (os.cpu_count() or 1)):
            store.add(outcome)
            ran += 1
            errors += outcome["row"]["status"] == "error"
            if progress is not None:
                progress(skipped + ran, len(sweep.trials))
    finally:
        store.close()
    store.finish()
    rows = read_runs(out / "runs.csv")
    summary = summarize(rows, sweep.keys)
    _write_summary(out, summary, sweep.keys)
    _write_parquet(out)
    if figures:
        try:
            from .viz.sweeps import save_sweep_figures
        except ImportError:
            pass
        else:
            save_sweep_figures(out, rows, read_coverage(out / "coverage.csv"), sweep.keys)
    return SweepRun(out=out, ran=ran, skipped=skipped, errors=errors, summary=summary)


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[tuple[Executor | None, int]]:
    """The executor for ``--workers N`` (a process pool) or ``--scheduler ADDRESS`` (a Dask
    cluster's), or None (serial), with how many trials to keep in flight on it."""
    if workers is not None and scheduler is not None:
        raise ScenarioError("give --workers or --scheduler, not both")
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            raise TroopersError("--scheduler needs Dask: pip install 'troopers[dask]'") from None
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            raise TroopersError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            yield client.get_executor(), 2 * max(1, sum(client.nthreads().values()))
        finally:
            client.close()
    elif workers is not None:
        if workers < 1:
            raise ScenarioError(f"--workers {workers}: must be >= 1")
        pool = RespawningProcessPool(workers)
        try:
            yield pool, 2 * workers
        except BaseException:  # interrupted, or failed: do not wait for the trials in flight
            pool.stop()
            raise
        pool.shutdown(wait=True, cancel_futures=True)
    else:
        yield None, 1


# ------------------------------------------------------------------------------ results
def _value(column: str, text: str) -> Any:
    """A ``runs.csv`` cell as the value it was written from."""
    if text == "" or column in _TEXT:
        return text or None
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    if text[0] in "[{":
        return json.loads(text)
    return {"true": True, "false": False}.get(text, text)


def read_runs(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``runs.csv``, with numbers as numbers and empty cells as None."""
    with open(path, newline="", encoding="utf-8") as fh:
        return [{k: _value(k, v) for k, v in row.items()} for row in csv.DictReader(fh)]


def read_coverage(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``trial_id -> (t, explored_fraction)`` from a ``coverage.csv``."""
    curves: dict[str, list[tuple[float, float]]] = {}
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            curves.setdefault(row["trial_id"], []).append((float(row["t"]), float(row["explored_fraction"])))
    return {k: (np.array([t for t, _ in v]), np.array([f for _, f in v])) for k, v in curves.items()}


def summarize(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> list[dict[str, Any]]:
    """One row per combination of ``keys`` (every factor but the seed), in the sweep's order:
    the number of failed trials, then :func:`troopers.stats.summarize_runs` over the others."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in sorted(rows, key=lambda r: r["trial"]):
        groups.setdefault(tuple(_cell(r[k]) for k in keys), []).append(r)
    out = []
    for members in groups.values():
        ok = [r for r in members if r["status"] == "ok"]
        out.append({**{k: members[0][k] for k in keys}, "errors": len(members) - len(ok), **summarize_runs(ok)})
    return out


def _write_summary(out: Path, summary: list[dict[str, Any]], keys: Sequence[str]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=[*keys, "errors", *SUMMARY_COLUMNS], lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: _cell(v) for k, v in row.items()} for row in summary)
    atomic_write_text(out / "summary.csv", buf.getvalue())
    errors = sum(r["errors"] for r in summary)
    note = f"\n{errors} trial(s) failed; their messages are in runs.csv (column `error`).\n" if errors else ""
    atomic_write_text(out / "summary.md", f"# Sweep summary\n\n{markdown_table(summary, keys)}{note}")


def _write_parquet(out: Path) -> None:
    """``runs.parquet`` beside ``runs.csv`` when pyarrow is installed."""
    try:
        import pyarrow.csv as pa_csv
        import pyarrow.parquet as pq
    except ImportError:
        return
    table = pa_csv.read_csv(out / "runs.csv")
    tmp = out / ".runs.parquet.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, out / "runs.parquet")
