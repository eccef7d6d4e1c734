"""Running a tuning study: Optuna's storage, sampler and pruner, the trials over the executors, resume."""

from __future__ import annotations

import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._files import atomic_write_text, output_lock
from ..errors import ScenarioError, TroopersError, cut_text
from ..experiments import Trial, finished_trials
from ..scenario import Scenario, load_scenario, scenario_toml
from ..warmup import warm_up
from .objective import _row, score
from .report import _figures, _importances, _report, _write_eval_csv, _write_trials_csv
from .study import Study, _strip


def _evaluate(runs: list[Trial], executor: Executor | None, in_flight: int, labels: list[str],
              on_stage: Callable[[int, list[dict[str, Any]]], bool] | None = None,
              stage_size: int = 0) -> list[dict[str, Any]] | None:
    """Run ``runs`` on the executor; after each full stage (``stage_size`` runs, in order),
    ``on_stage(k, rows so far)`` may stop the rest (returns None then)."""
    results: dict[int, dict[str, Any]] = {}
    stages = len(runs) // stage_size if stage_size else 0
    stage = 0
    gen = finished_trials(runs, executor, in_flight)
    try:
        for outcome in gen:
            row = outcome["row"]
            row["map"] = labels[row["trial"]]
            results[row["trial"]] = _row(row, runs[row["trial"]].scenario.t_max)
            while on_stage is not None and stage < stages - 1 and \
                    all(i in results for i in range((stage + 1) * stage_size)):
                if on_stage(stage, [results[i] for i in range((stage + 1) * stage_size)]):
                    return None
                stage += 1
    finally:
        gen.close()
    return [results[i] for i in range(len(runs))]


# ------------------------------------------------------------------------------ running a study
@dataclass
class TuneRun:
    """What :func:`run_tune` did."""

    out: Path
    ran: int
    before: int
    pruned: int
    failed: int
    best_params: dict[str, Any]
    best_value: Any
    report: Path
    evaluation: dict[str, Any] = field(default_factory=dict)


def import_optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise TroopersError("troopers tune needs Optuna: pip install 'troopers[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def default_storage(out: Path) -> str:
    return f"sqlite:///{(out / 'study.db').resolve()}"


# ------------------------------------------------------------------------------ storage errors
#: Seconds the check of a SQLite study database waits for another program's lock on it.
BUSY_TIMEOUT_S = 5.0

_HINTS = {
    "file is not a database": "damaged, or not a study database",
    "database disk image is malformed": "damaged",
    "database is locked": "another program holds it; close that program, or wait for it, and run again",
    "attempt to write a readonly database": "the file or its folder is read-only",
    "unable to open database file": "a missing folder, or no permission to read and write it",
    "disk i/o error": "the disk failed or is full",
    "database or disk is full": "the disk is full",
}


def _db_file(url: str) -> Path | None:
    """The file of a SQLite storage URL (None for another database, or one in memory)."""
    try:
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
    except Exception:  # noqa: BLE001 - not a URL SQLAlchemy reads: optuna will say so
        return None
    if parsed.get_backend_name() != "sqlite" or not parsed.database or parsed.database == ":memory:" \
            or parsed.query.get("uri") in ("true", "1"):
        return None
    return Path(parsed.database)


def _storage_where(url: str) -> str:
    """What a storage message names: the database file, or the URL without its password."""
    file = _db_file(url)
    if file is not None:
        return str(file)
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001
        return cut_text(url, 120)


def _storage_reason(exc: BaseException) -> str:
    """The database's own reason behind ``exc`` (SQLite's, without SQLAlchemy's SQL and links), on one line."""
    import sqlite3

    seen: set[int] = set()
    cause: BaseException | None = exc
    reason = None
    while cause is not None and id(cause) not in seen:
        seen.add(id(cause))
        orig = getattr(cause, "orig", None)  # a SQLAlchemy DBAPIError: the driver's exception
        if isinstance(cause, sqlite3.Error) or isinstance(orig, BaseException):
            reason = str(orig if isinstance(orig, BaseException) else cause)
            break
        cause = cause.__cause__ or cause.__context__
    if reason is None:
        reason = str(exc)
    lines = [line for line in reason.splitlines() if line.strip() and not line.startswith(("[SQL:", "(Background"))]
    reason = lines[0].strip() if lines else type(exc).__name__
    if reason.startswith("(") and ") " in reason:  # "(sqlite3.OperationalError) database is locked"
        reason = reason.split(") ", 1)[1]
    hint = _HINTS.get(reason.lower().rstrip("."))
    return cut_text(reason + (f" ({hint})" if hint else ""), 240)


def _storage_error(exc: BaseException, url: str) -> TroopersError:
    return TroopersError(f"{_storage_where(url)}: cannot use the study database: {_storage_reason(exc)}")


def _storage_errors() -> tuple[type[BaseException], ...]:
    """The exceptions of a failing storage (any other is no storage error)."""
    import sqlite3

    optuna = import_optuna()
    errors: list[type[BaseException]] = [sqlite3.Error, optuna.exceptions.StorageInternalError]
    try:
        from sqlalchemy.exc import SQLAlchemyError

        errors.append(SQLAlchemyError)
    except ImportError:  # pragma: no cover - optuna's RDB storage needs it
        pass
    return tuple(errors)


def _storage(optuna: Any, url: str) -> Any:
    """The Optuna storage of ``url``, opened once (a SQLite file waits :data:`BUSY_TIMEOUT_S` for a lock)."""
    kwargs = {"connect_args": {"timeout": BUSY_TIMEOUT_S}} if _db_file(url) is not None else {}
    try:
        return optuna.storages.RDBStorage(url, engine_kwargs=kwargs)
    except Exception as exc:  # noqa: BLE001 - any error opening it is the user's URL or file
        raise _storage_error(exc, url) from None


def check_sqlite(url: str) -> None:
    """Refuse a SQLite study database that cannot be used (damaged, not a study database, a
    folder, locked by another program, read-only, or in a read-only folder) before Optuna opens it:
    one line naming the file and the reason, and the file left as it was (it is read, then written
    to in a transaction that is rolled back)."""
    import sqlite3

    path = _db_file(url)
    if path is None or not path.exists():
        return
    where = f"{path}: cannot use the study database"
    if not path.is_file():
        raise TroopersError(f"{where}: it is {'a folder' if path.is_dir() else 'not a file'}")
    uri = path.resolve().as_uri()
    try:
        con = sqlite3.connect(f"{uri}?mode=ro", uri=True, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        try:
            tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        finally:
            con.close()
        if tables and "studies" not in tables:
            raise TroopersError(f"{where}: not an Optuna study database (it holds the tables "
                                f"{cut_text(', '.join(sorted(tables)), 80)})")
        con = sqlite3.connect(f"{uri}?mode=rw", uri=True, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        try:  # the write lock Optuna will need, and a write (its journal beside the file) rolled back
            con.execute("BEGIN IMMEDIATE")
            version = int(con.execute("PRAGMA user_version").fetchone()[0])
            con.execute(f"PRAGMA user_version = {version}")
            con.execute("ROLLBACK")
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise _storage_error(exc, url) from None


def _sampler(optuna: Any, study: Study, finished: int, refused: int = 0) -> Any:
    """The sampler for the next trial: seeded by the study seed, the finished trials and the
    refused combinations since the last finished one (so a refused point is not asked again)."""
    seed = int(np.random.SeedSequence([study.seed, finished, refused]).generate_state(1, np.uint32)[0])
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=study.sampler_startup)


def _pruner(optuna: Any, study: Study) -> Any:
    if study.pruner == "none":
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(n_startup_trials=study.pruner_startup, n_warmup_steps=study.pruner_warmup)


def _finished_trials(ostudy: Any, optuna: Any) -> list[Any]:
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return ostudy.get_trials(deepcopy=False, states=states)


def open_study(study: Study, storage: Any, resume: bool, where: str, single: bool = False) -> tuple[Any, Study]:
    """Create the Optuna study, or load it with ``resume`` (checking that it is the same study
    definition); RUNNING trials left by a killed process are marked FAIL. With ``single`` (the
    folder's own ``study.db``) the storage holds one study: another one there is refused, except
    the same definition under the name of a renamed study file (a study file without ``name``),
    which continues under the name it was written with. Returns the Optuna study and the study
    (renamed so)."""
    optuna = import_optuna()
    try:
        summaries = optuna.study.get_all_study_summaries(storage, include_best_trial=False)
    except Exception as exc:  # noqa: BLE001 - any storage error is the user's URL or file
        raise _storage_error(exc, storage if isinstance(storage, str) else storage.url) from None
    names = [s.study_name for s in summaries]
    if single and names and study.name not in names:
        study = _the_folders_study(study, summaries, where)
    directions = ["maximize", "minimize"] if study.objective == "multi" else ["minimize"]
    if study.name in names:
        ostudy = optuna.load_study(study_name=study.name, storage=storage, sampler=_sampler(optuna, study, 0),
                                   pruner=_pruner(optuna, study))
        if ostudy.trials and not resume:
            raise ScenarioError(f"{where}: already holds study {study.name!r} ({len(ostudy.trials)} trials); "
                                "pass --resume to continue it, or choose another --out / --storage")
        recorded = ostudy.user_attrs.get("definition")
        if recorded is not None and recorded != study.digest():
            raise ScenarioError(f"{where}: study {study.name!r} was written by a different study definition; "
                                "cannot resume it with this file (choose another --out / --storage)")
    else:
        ostudy = optuna.create_study(study_name=study.name, storage=storage, directions=directions,
                                     sampler=_sampler(optuna, study, 0), pruner=_pruner(optuna, study))
    ostudy.set_user_attr("definition", study.digest())
    for t in ostudy.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        ostudy.tell(t.number, state=optuna.trial.TrialState.FAIL)
    return ostudy, study


def _the_folders_study(study: Study, summaries: list[Any], where: str) -> Study:
    """``study`` under the name of the one study in the folder's database when it is the same
    definition and its own name is only its file's; otherwise the refusal (one study a folder)."""
    import dataclasses

    if len(summaries) == 1 and not study.named:
        held = summaries[0]
        renamed = dataclasses.replace(study, name=held.study_name)
        if held.user_attrs.get("definition") == renamed.digest():
            return renamed
        raise ScenarioError(f"{where}: holds study {held.study_name!r}, written by a different study definition "
                            f"than {study.source}; cannot resume it with this file (choose another --out)")
    held_text = ", ".join(f"{s.study_name!r} ({s.n_trials} trial{'' if s.n_trials == 1 else 's'})"
                          for s in summaries)
    raise ScenarioError(f"{where}: holds study {cut_text(held_text, 120)}, not {study.name!r}: a folder holds one "
                        "study; resume it with its own study file, or choose another --out")


def run_tune(study: Study, out: str | Path, executor: Executor | None = None, in_flight: int = 1,
             storage: str | None = None, resume: bool = False, trials: int | None = None,
             progress: Callable[[int, int, str], None] | None = None, figures: bool = True) -> TuneRun:
    """Run ``study`` until ``trials`` (default: the file's) trials are finished (complete or
    pruned), then evaluate the best parameters on the training and test sets and write the
    folder ``out`` (``best.toml``, ``trials.csv``, ``report.md``, figures). The folder is locked
    for the duration; the Optuna storage defaults to ``sqlite:///OUT/study.db``."""
    out = Path(out)
    with output_lock(out):
        return _run_tune(study, out, executor, in_flight, storage, resume, trials or study.trials, progress, figures)


def _run_tune(study: Study, out: Path, executor: Executor | None, in_flight: int, storage: str | None,
              resume: bool, n_trials: int, progress: Callable[[int, int, str], None] | None, figures: bool) -> TuneRun:
    start = time.perf_counter()
    if storage is None and not resume and (out / "study.db").exists():
        raise ScenarioError(f"{out}: already holds a study (study.db); pass --resume to continue it, "
                            "or choose another --out")
    if storage is None:
        out.mkdir(parents=True, exist_ok=True)
    url = storage or default_storage(out)
    check_sqlite(url)
    try:
        return _tune(study, out, executor, in_flight, url, storage is None, resume, n_trials, progress, figures,
                     start)
    except _storage_errors() as exc:  # the database failed under a trial (locked, disk full, ...)
        raise _storage_error(exc, url) from None


def _tune(study: Study, out: Path, executor: Executor | None, in_flight: int, url: str, own_db: bool,
          resume: bool, n_trials: int, progress: Callable[[int, int, str], None] | None, figures: bool,
          start: float) -> TuneRun:
    optuna = import_optuna()
    ostudy, study = open_study(study, _storage(optuna, url), resume, str(out) if own_db else _storage_where(url),
                               single=own_db)
    before = len(_finished_trials(ostudy, optuna))
    t_max_train = study.scenario({}, study.train.maps[0]).t_max
    labels = [m.label for _ in study.train.seeds for m in study.train.maps]
    warm_up([study.scenario({}, m) for m in study.train.maps], builtin_only=True)
    ran = failed_now = 0
    fails_in_a_row = 0
    if progress is not None:
        progress(min(before, n_trials), n_trials, "")
    while len(_finished_trials(ostudy, optuna)) < n_trials:
        finished = len(_finished_trials(ostudy, optuna))
        ostudy.sampler = _sampler(optuna, study, finished, fails_in_a_row)
        trial = ostudy.ask()
        t0 = time.perf_counter()
        try:
            values = {p.name: p.suggest(trial) for p in study.params}
            try:
                runs = study.runs(values, study.train, f"trial{trial.number}")
            except ScenarioError as exc:  # a combination the strategy refuses (the corners were fine)
                trial.set_user_attr("error", _strip(str(exc), study.source))
                ostudy.tell(trial, state=optuna.trial.TrialState.FAIL)
                failed_now += 1
                fails_in_a_row += 1
                if fails_in_a_row >= max(10, n_trials):
                    raise ScenarioError(f"{study.source}: {fails_in_a_row} trials in a row had parameters the "
                                        f"strategy refuses (last: {_strip(str(exc), study.source)}); narrow the ranges")
                continue
            fails_in_a_row = 0
            pruned_at: list[int] = []

            def on_stage(k: int, rows: list[dict[str, Any]]) -> bool:
                if study.objective == "multi":
                    return False
                trial.report(score(rows, study.train.runs, t_max_train)["score"], step=k)
                if trial.should_prune():
                    pruned_at.append(k)
                    return True
                return False

            rows = _evaluate(runs, executor, in_flight, labels, on_stage, stage_size=len(study.train.maps))
        except BaseException:
            try:  # an interrupt: the trial is no result (resume asks it again)
                ostudy.tell(trial, state=optuna.trial.TrialState.FAIL)
            except Exception:  # noqa: BLE001
                pass
            raise
        trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 3))
        ran += 1
        if rows is None:
            trial.set_user_attr("pruned_after_stage", pruned_at[0])
            ostudy.tell(trial, state=optuna.trial.TrialState.PRUNED)
            info = f"trial {trial.number} pruned"
        else:
            s = score(rows, study.train.runs, t_max_train)
            trial.set_user_attr("completion", s["completion"])
            trial.set_user_attr("mean_t99", s["mean_t99"])
            trial.set_user_attr("score", s["score"])
            trial.set_user_attr("mean_explored", s["mean_explored"])
            trial.set_user_attr("runs", rows)
            ostudy.tell(trial, [s["completion"], s["mean_t99"]] if study.objective == "multi" else s["score"])
            info = f"trial {trial.number}: completion {100 * s['completion']:.0f} %, mean t_99 {s['mean_t99']:.1f} s"
        if progress is not None:
            progress(min(len(_finished_trials(ostudy, optuna)), n_trials), n_trials, info)
    return _finish(study, ostudy, out, executor, in_flight, before, ran, figures, start, n_trials)


def _best(study: Study, ostudy: Any, optuna: Any) -> Any:
    complete = ostudy.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        raise TroopersError(f"{study.source}: no trial of study {study.name!r} completed (all pruned or failed)")
    if study.objective == "multi":
        return min(complete, key=lambda t: (-t.values[0], t.values[1], t.number))
    return min(complete, key=lambda t: (t.value, t.number))


def _finish(study: Study, ostudy: Any, out: Path, executor: Executor | None, in_flight: int, before: int, ran: int,
            figures: bool, start: float, n_trials: int) -> TuneRun:
    optuna = import_optuna()
    states = optuna.trial.TrialState
    trials = ostudy.get_trials(deepcopy=False)  # the storage is read before any file is written
    best = _best(study, ostudy, optuna)
    importances = _importances(ostudy, optuna, study)
    best_values = {p.name: best.params[p.name] for p in study.tuned}
    pruned = sum(t.state == states.PRUNED for t in trials)
    failed = sum(t.state == states.FAIL for t in trials)

    # held-out evaluation: the best and the default parameters, on train (best: from its trial) and test
    evaluation: dict[str, list[dict[str, Any]]] = {"tuned/train": best.user_attrs["runs"]}
    todo = [("default/train", {}, study.train)]
    if study.test is not None:
        todo += [("tuned/test", best_values, study.test), ("default/test", {}, study.test)]
    for key, values, which in todo:
        runs = study.runs(values, which, key.replace("/", "-"))
        labels = [m.label for _ in which.seeds for m in which.maps]
        warm_up([r.scenario for r in runs[:1]], builtin_only=True)
        evaluation[key] = _evaluate(runs, executor, in_flight, labels) or []

    out.mkdir(parents=True, exist_ok=True)  # (made before with the folder's own study.db)
    first = (study.test or study.train).maps[0]
    best_sc = study.scenario(best_values, first)
    on_it = [r for r in evaluation["tuned/test" if study.test else "tuned/train"] if r["map"] == first.label]
    done = [r for r in on_it if r["status"] == "ok"]
    measured = (f"on it the tuned parameters explored {100 * sum(r['explored_fraction'] for r in done) / len(done):.0f} % "
                f"on average and completed {sum(r['termination'] == 'complete' for r in done)} of {len(on_it)} runs"
                if done else "no run on it finished")
    text = scenario_toml(best_sc, header=[
        f"The best parameters of study {study.name!r} ({study.source}), trial {best.number} of {len(trials)};",
        f"map: the first {'test' if study.test else 'training'} map; {measured} (report.md has the rest).",
        "Written by `troopers tune`."])
    atomic_write_text(out / "best.toml", text)
    from ..scenario import scenario_to_dict

    loaded = load_scenario(out / "best.toml")  # what `troopers run best.toml` runs
    def settings(sc: Scenario) -> dict[str, Any]:
        return {k: v for k, v in scenario_to_dict(sc).items() if k != "source"}

    if settings(loaded) != settings(best_sc):
        differ = sorted(k for k, v in settings(best_sc).items() if settings(loaded).get(k) != v)
        raise TroopersError(f"{out / 'best.toml'}: does not read back as the best scenario ({', '.join(differ)} differ; "
                            "a bug, please report it)")
    _write_trials_csv(out / "trials.csv", study, trials, states)
    figure_files = _figures(out, study, trials, states, importances) if figures else []
    wall = time.perf_counter() - start
    report = out / "report.md"
    atomic_write_text(report, _report(study, ostudy, best, best_values, evaluation, importances, figure_files,
                                      trials, states, wall, ran, before, n_trials))
    _write_eval_csv(out / "evaluation.csv", evaluation)
    return TuneRun(out=out, ran=ran, before=before, pruned=pruned, failed=failed, best_params=best_values,
                   best_value=best.values if study.objective == "multi" else best.value, report=report,
                   evaluation=evaluation)


