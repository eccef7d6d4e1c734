"""`troopers tune`: the study file, a run, resume, the held-out evaluation and determinism."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

optuna = pytest.importorskip("optuna")

from troopers.cli import main  # noqa: E402
from troopers.errors import ScenarioError  # noqa: E402
from troopers.experiments import Trial  # noqa: E402
from troopers.scenario import load_scenario  # noqa: E402
from troopers.tune import load_study, parse_study, score  # noqa: E402
from troopers.tune.search import _evaluate  # noqa: E402

STUDY = """
name = "tiny"
trials = 3
seed = 7

[set]
t_max = 12.0
team.robots = 2
strategy.name = "field"

[params]
k_att = {low = 0.3, high = 4.0, log = true}
nu = {low = 0.8, high = 4.0}
k_rep_obs = 0.3

[train]
maps = ["open", "cup"]
seeds = 2

[test]
maps = ["open"]
seeds = 2
root_seed = 5

[pruner]
startup_trials = 1
"""


def write(tmp_path: Path, text: str = STUDY, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def trials_rows(out: Path) -> list[dict[str, str]]:
    with open(out / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def tuned(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("tune")
    out = tmp / "out"
    assert main(["tune", str(write(tmp)), "--out", str(out), "--quiet"]) == 0
    return out


# ------------------------------------------------------------------------------ the study file
@pytest.mark.parametrize("change, expected", [
    (("seed = 7", "seed = 7\nbogus = 1"), "unknown key bogus"),
    (("k_rep_obs = 0.3", "k_rep_obs = 0.3\nk_nope = {low = 1.0, high = 2.0}"), "params.k_nope"),
    (("nu = {low = 0.8, high = 4.0}", "nu = {low = 4.0, high = 4.0}"), "params.nu: empty range"),
    (("nu = {low = 0.8, high = 4.0}", "nu = {low = 0.8, high = 4.0}\nrho0_obs = {low = 0.2, high = 2.0}"),
     "params.rho0_obs.high = 2.0: outside what strategy 'field' accepts"),
    (("nu = {low = 0.8, high = 4.0}",
      "nu = {low = 0.8, high = 4.0}\nrho0_obs = {low = 0.2, high = 1.0}\nrho0_rob = {low = 0.8, high = 3.0}"),
     "the ranges allow a combination strategy 'field' refuses"),
    (('maps = ["open", "cup"]', 'maps = ["open", "no-such-map.yaml"]'), "train.maps[1] = 'no-such-map.yaml'"),
    (('objective = "x"\n[set]', None), None),
])
def test_bad_study_files_exit_2_and_write_nothing(tmp_path, capsys, change, expected):
    old, new = change
    if new is None:  # an unknown objective
        text, expected = STUDY.replace("[set]", old, 1), "objective = 'x'"
    else:
        assert old in STUDY
        text = STUDY.replace(old, new, 1)
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert str(path) in err and expected in err, err
    assert not out.exists()


def test_log_range_needs_a_positive_low(tmp_path):
    data = {"train": {"maps": ["open"]}, "params": {"k_att": {"low": 0.0, "high": 1.0, "log": True}}}
    with pytest.raises(ScenarioError, match="log range needs low > 0"):
        parse_study(data, where="s.toml")


def test_ranges_and_choices_parse(tmp_path):
    study = load_study(write(tmp_path, STUDY.replace("k_rep_obs = 0.3", "single_leader = [true, false]\nr_lead = {low = 4, high = 9}")
                             .replace('strategy.name = "field"', 'strategy.name = "leader"')))
    kinds = {p.name: p.kind for p in study.params}
    assert kinds == {"k_att": "float", "nu": "float", "single_leader": "categorical", "r_lead": "int"}
    assert study.strategy == "leader" and study.train.runs == 4 and study.test.runs == 2


def test_score_puts_completion_first():
    done = {"status": "ok", "termination": "complete", "t_max": 100.0, "explored_fraction": 1.0}
    slow_but_complete = score([{**done, "t_99": 90.0}] * 2, 2, 100.0)["score"]
    fast_but_one_timeout = score([{**done, "t_99": 10.0}, {**done, "termination": "timeout", "t_99": 10.0}], 2, 100.0)["score"]
    assert slow_but_complete < fast_but_one_timeout
    stuck = {"status": "ok", "termination": "stalled", "t_99": None, "t_max": 100.0}
    assert score([{**stuck, "explored_fraction": 0.8}], 1, 100.0)["score"] < \
        score([{**stuck, "explored_fraction": 0.3}], 1, 100.0)["score"]  # explored breaks ties


# ------------------------------------------------------------------------------ a run
def test_a_study_writes_best_trials_and_report(tuned, tmp_path):
    for name in ("best.toml", "trials.csv", "report.md", "evaluation.csv", "study.db", "history.png"):
        assert (tuned / name).is_file(), name
    rows = trials_rows(tuned)
    assert len(rows) == 3 and {r["state"] for r in rows} <= {"COMPLETE", "PRUNED"}
    best = load_scenario(tuned / "best.toml")
    assert best.strategy == "field" and dict(best.params)["k_rep_obs"] == 0.3
    assert {"k_att", "nu"} <= dict(best.params).keys()
    assert main(["run", str(tuned / "best.toml"), "--out", str(tmp_path / "run"), "--no-figures", "--quiet"]) == 0
    assert (tmp_path / "run" / "summary.json").is_file()
    header = [line for line in (tuned / "best.toml").read_text().splitlines() if line.startswith("#")]
    assert any("tuned parameters explored" in line and "completed" in line for line in header)  # how it did there


def test_report_shows_train_and_test_side_by_side(tuned):
    report = (tuned / "report.md").read_text()
    for row in ("| tuned | train |", "| tuned | test |", "| default | train |", "| default | test |"):
        assert row in report
    assert "Per test map" in report and "95 %" in report
    with open(tuned / "evaluation.csv", newline="") as fh:
        sets = {(r["params"], r["set"]) for r in csv.DictReader(fh)}
    assert sets == {("tuned", "train"), ("tuned", "test"), ("default", "train"), ("default", "test")}


def test_rerun_without_resume_is_refused(tuned, tmp_path, capsys):
    before = (tuned / "trials.csv").read_text()
    assert main(["tune", str(write(tmp_path)), "--out", str(tuned), "--quiet"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (tuned / "trials.csv").read_text() == before


def test_same_study_same_trials(tuned, tmp_path):
    out = tmp_path / "again"
    assert main(["tune", str(write(tmp_path)), "--out", str(out), "--quiet", "--workers", "2"]) == 0
    assert strip_wall(trials_rows(out)) == strip_wall(trials_rows(tuned))

    def settings(path: Path) -> list[str]:
        return [line for line in path.read_text().splitlines() if not line.startswith("#")]

    assert settings(out / "best.toml") == settings(tuned / "best.toml")


# ------------------------------------------------------------------------------ resume
def strip_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_resume_continues_with_the_finished_trials(tuned, tmp_path):
    out = tmp_path / "out"
    path = write(tmp_path)
    assert main(["tune", str(path), "--out", str(out), "--trials", "2", "--quiet"]) == 0
    first = strip_wall(trials_rows(out))
    assert len(first) == 2
    assert main(["tune", str(path), "--out", str(out), "--resume", "--quiet"]) == 0
    rows = strip_wall(trials_rows(out))
    assert rows[:2] == first and len(rows) == 3
    assert rows == strip_wall(trials_rows(tuned))  # as if it had run straight through


def test_a_trial_running_when_killed_is_asked_again(tuned, tmp_path):
    out = tmp_path / "out"
    path = write(tmp_path)
    assert main(["tune", str(path), "--out", str(out), "--trials", "2", "--quiet"]) == 0
    storage = f"sqlite:///{out / 'study.db'}"
    killed = optuna.load_study(study_name="tiny", storage=storage)
    killed.ask()  # a trial left RUNNING, as by a process that was killed
    assert main(["tune", str(path), "--out", str(out), "--resume", "--quiet"]) == 0
    states = [r["state"] for r in trials_rows(out)]
    assert states.count("FAIL") == 1 and len(states) == 4
    def settings(rows):  # the re-asked trial has a new number, and the same parameters and results
        return [{k: v for k, v in r.items() if k not in ("wall_s", "number")} for r in rows]

    assert settings(r for r in trials_rows(out) if r["state"] != "FAIL") == settings(trials_rows(tuned))
    assert "1 failed" in (out / "report.md").read_text()


def test_resume_refuses_a_changed_study(tuned, tmp_path, capsys):
    changed = write(tmp_path, STUDY.replace("seed = 7", "seed = 8"))
    before = (tuned / "trials.csv").read_text()
    assert main(["tune", str(changed), "--out", str(tuned), "--resume", "--quiet"]) == 2
    assert "different study definition" in capsys.readouterr().err
    assert (tuned / "trials.csv").read_text() == before


def test_storage_url_by_option(tmp_path):
    db = tmp_path / "elsewhere.db"
    out = tmp_path / "out"
    assert main(["tune", str(write(tmp_path)), "--out", str(out), "--storage", f"sqlite:///{db}",
                 "--trials", "1", "--quiet", "--no-figures"]) == 0
    assert db.is_file() and not (out / "study.db").exists() and (out / "best.toml").is_file()


# ------------------------------------------------------------------------------ pruning and multi-objective
def test_a_pruned_trial_stops_after_its_first_stage(tmp_path):
    study = load_study(write(tmp_path))
    runs = study.runs({}, study.train, "t")
    labels = [r.params[0][1] for r in runs]
    seen: list[int] = []
    assert _evaluate(runs, None, 1, labels, lambda k, rows: seen.append(len(rows)) or True, stage_size=2) is None
    assert seen == [2]
    full = _evaluate(runs, None, 1, labels, lambda k, rows: False, stage_size=2)
    assert [r["map"] for r in full] == ["open", "cup", "open", "cup"]
    assert all(isinstance(r, dict) for r in full) and isinstance(runs[0], Trial)


def test_multi_objective_study(tmp_path):
    out = tmp_path / "out"
    text = STUDY.replace("seed = 7", 'seed = 7\nobjective = "multi"').replace("[pruner]\nstartup_trials = 1", "")
    assert main(["tune", str(write(tmp_path, text)), "--out", str(out), "--trials", "2", "--quiet", "--no-figures"]) == 0
    assert "maximise completion" in (out / "report.md").read_text()
    load_scenario(out / "best.toml")


def test_map_files_are_relative_to_the_study_file(tmp_path):
    folder = tmp_path / "studies"
    folder.mkdir()
    assert main(["maps", "generate", "rooms", "--seed", "3", "--width", "8", "--height", "6",
                 "--out", str(folder / "small.yaml")]) == 0
    path = write(folder, STUDY.replace('maps = ["open"]', 'maps = ["small.yaml"]'))
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out), "--trials", "1", "--quiet", "--no-figures"]) == 0
    best = load_scenario(out / "best.toml")
    assert Path(best.map).resolve() == (folder / "small.yaml").resolve()
    assert "| small | tuned |" in (out / "report.md").read_text()


def test_a_refused_combination_is_not_asked_again(tmp_path):
    from troopers.tune.search import _sampler

    study = load_study(write(tmp_path))

    def first_ask(refused: int) -> dict:
        ostudy = optuna.create_study(sampler=_sampler(optuna, study, 0, refused))
        trial = ostudy.ask()
        return {p.name: p.suggest(trial) for p in study.params}

    assert first_ask(0) == first_ask(0)  # deterministic
    assert first_ask(0) != first_ask(1)  # after a refusal, another point


# ------------------------------------------------------------------------------ one study a folder
def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


UNNAMED = STUDY.replace('name = "tiny"\n', "")  # the study's name is its file's


@pytest.fixture(scope="module")
def unnamed(tmp_path_factory) -> Path:
    """A folder with one finished trial of a study whose name comes from its file, field.toml."""
    tmp = tmp_path_factory.mktemp("unnamed")
    out = tmp / "out"
    assert main(["tune", str(write(tmp, UNNAMED, "field.toml")), "--out", str(out), "--trials", "1", "--quiet",
                 "--no-figures"]) == 0
    return out


@pytest.fixture
def folder(unnamed, tmp_path) -> Path:
    """A copy of ``unnamed`` (its study.db included), for a test to change."""
    import shutil

    return Path(shutil.copytree(unnamed, tmp_path / "out"))


def studies_in(out: Path) -> list[str]:
    return [s.study_name for s in optuna.study.get_all_study_summaries(f"sqlite:///{out / 'study.db'}")]


@pytest.mark.parametrize("text, expected", [
    (UNNAMED.replace("seed = 7", "seed = 8"), "holds study 'field', written by a different study definition"),
    ('name = "other"\n' + UNNAMED, "holds study 'field' (1 trial), not 'other': a folder holds one study"),
    (STUDY, "holds study 'field' (1 trial), not 'tiny': a folder holds one study"),
])
def test_resume_with_another_study_is_refused_and_the_folder_unchanged(folder, tmp_path, capsys, text, expected):
    before = snapshot(folder)
    path = write(tmp_path, text, "renamed.toml")
    assert main(["tune", str(path), "--out", str(folder), "--resume", "--trials", "2", "--quiet"]) == 2
    line = one_line(capsys)
    assert str(folder) in line and expected in line, line
    assert snapshot(folder) == before and studies_in(folder) == ["field"]


def test_resume_with_a_renamed_study_file_continues_its_study(folder, tmp_path):
    path = write(tmp_path, UNNAMED, "field-renamed.toml")  # the same definition, under another file name
    first = strip_wall(trials_rows(folder))
    assert main(["tune", str(path), "--out", str(folder), "--resume", "--trials", "2", "--quiet", "--no-figures"]) == 0
    assert studies_in(folder) == ["field"]  # one study: the folder's, continued
    rows = strip_wall(trials_rows(folder))
    assert rows[:1] == first and len(rows) == 2
    header = (folder / "best.toml").read_text().splitlines()[0]
    assert "study 'field'" in header and "field-renamed.toml" in header


# ------------------------------------------------------------------------------ storage errors
def damage(out: Path, how: str) -> None:
    import sqlite3

    db = out / "study.db"
    if how == "damaged":
        db.write_bytes(b"not a database" * 100)
    elif how == "a folder":
        db.unlink()
        db.mkdir()
        (db / "keep.txt").write_text("mine")
    elif how == "foreign":
        db.unlink()
        con = sqlite3.connect(db)
        con.execute("CREATE TABLE notes (text TEXT)")
        con.commit()
        con.close()


@pytest.mark.parametrize("how, expected", [
    ("damaged", "file is not a database (damaged, or not a study database)"),
    ("a folder", "it is a folder"),
    ("foreign", "not an Optuna study database (it holds the tables notes)"),
])
def test_a_damaged_study_database_is_one_line(folder, capsys, how, expected):
    damage(folder, how)
    before = snapshot(folder)
    assert main(["tune", str(write(folder.parent, UNNAMED, "field.toml")), "--out", str(folder), "--resume",
                 "--quiet"]) == 2
    line = one_line(capsys)
    assert f"{folder / 'study.db'}: cannot use the study database: {expected}" in line, line
    assert snapshot(folder) == before


@pytest.mark.parametrize("lock", ["EXCLUSIVE", "IMMEDIATE"])  # no reader, or no other writer
def test_a_locked_study_database_is_one_line(folder, capsys, monkeypatch, lock):
    import sqlite3

    from troopers.tune import search

    monkeypatch.setattr(search, "BUSY_TIMEOUT_S", 0.05)
    before = snapshot(folder)
    con = sqlite3.connect(folder / "study.db", isolation_level=None)
    con.execute(f"BEGIN {lock}")
    try:
        assert main(["tune", str(write(folder.parent, UNNAMED, "field.toml")), "--out", str(folder), "--resume",
                     "--trials", "2", "--quiet"]) == 2
    finally:
        con.execute("ROLLBACK")
        con.close()
    line = one_line(capsys)
    assert f"{folder / 'study.db'}: cannot use the study database: database is locked (another program" in line
    assert snapshot(folder) == before


def test_a_read_only_storage_is_one_line(folder, tmp_path, capsys):
    before = snapshot(folder)
    url = f"sqlite:///file:{folder / 'study.db'}?mode=ro&uri=true"
    assert main(["tune", str(write(tmp_path, UNNAMED, "field.toml")), "--out", str(tmp_path / "elsewhere"),
                 "--storage", url, "--resume", "--trials", "2", "--quiet"]) == 2
    line = one_line(capsys)
    assert "cannot use the study database: attempt to write a readonly database (the file or its folder is read-only)" \
        in line, line
    assert snapshot(folder) == before and not (tmp_path / "elsewhere").exists()


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_one_line(folder, capsys):
    before = snapshot(folder)
    folder.chmod(0o555)
    try:
        assert main(["tune", str(write(folder.parent, UNNAMED, "field.toml")), "--out", str(folder), "--resume",
                     "--trials", "2", "--quiet"]) == 2
    finally:
        folder.chmod(0o755)
    line = one_line(capsys)
    assert str(folder) in line and ("read-only" in line or "not a writable folder" in line), line
    assert snapshot(folder) == before


def test_a_database_failing_under_a_trial_is_one_line_and_resume_goes_on(tmp_path, capsys, monkeypatch):
    import sqlite3

    from troopers.tune import search

    monkeypatch.setattr(search, "BUSY_TIMEOUT_S", 0.05)
    real, locks = search._evaluate, []

    def evaluate_then_lock(*args, **kwargs):  # another program takes the database during the first trial
        if not locks:
            locks.append(sqlite3.connect(out / "study.db", isolation_level=None))
            locks[0].execute("BEGIN EXCLUSIVE")
        return real(*args, **kwargs)

    out = tmp_path / "out"
    path = write(tmp_path)
    monkeypatch.setattr(search, "_evaluate", evaluate_then_lock)
    try:
        assert main(["tune", str(path), "--out", str(out), "--trials", "2", "--quiet", "--no-figures"]) == 2
    finally:
        locks[0].execute("ROLLBACK")
        locks[0].close()
    line = one_line(capsys)
    assert f"{out / 'study.db'}: cannot use the study database: database is locked" in line, line
    assert sorted(p.name for p in out.iterdir()) == ["study.db"]  # no report of a study that did not finish
    monkeypatch.setattr(search, "_evaluate", real)
    assert main(["tune", str(path), "--out", str(out), "--trials", "2", "--resume", "--quiet", "--no-figures"]) == 0
    assert [r["state"] for r in trials_rows(out)].count("COMPLETE") + \
        [r["state"] for r in trials_rows(out)].count("PRUNED") == 2


# ------------------------------------------------------------------------------ nothing to tune
PARAMS = "[params]\nk_att = {low = 0.3, high = 4.0, log = true}\nnu = {low = 0.8, high = 4.0}\nk_rep_obs = 0.3\n"


@pytest.mark.parametrize("params, expected", [
    ("", "no [params] table: nothing to tune"),
    ("[params]\n", "[params] is empty: nothing to tune"),
    ("[params]\nk_rep_obs = 0.3\n", "[params] gives one value only (k_rep_obs): every trial would be the same"),
    ("[params]\nk_att = [1.0]\nnu = {low = 1, high = 2, step = 5}\n", "[params] gives one value only (k_att, nu)"),
])
def test_a_study_with_nothing_to_tune_is_refused(tmp_path, capsys, params, expected):
    assert PARAMS in STUDY
    path = write(tmp_path, STUDY.replace(PARAMS, params))
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out), "--quiet"]) == 2
    line = one_line(capsys)
    assert line.startswith(f"error: {path}: {expected}") and "give at least one range" in line, line
    assert not out.exists()
