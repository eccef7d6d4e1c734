"""Interrupts and concurrent writers: Ctrl-C and SIGTERM stop with 130 / 143 and one line, keep
nothing half-written; an interrupted trial is no result; --resume retries failed trials; a second
writer of one output folder is refused; a reused run folder never mixes two runs."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from troopers import cli, experiments
from troopers._files import output_lock
from troopers.cli import main
from troopers.experiments import parse_sweep, run_sweep

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

TINY = {"name": "tiny", "seeds": 2, "root_seed": 7, "set": {"t_max": 8.0, "map": {"source": "cup"}},
        "vary": {"strategy": {"name": ["nearest"]}, "team": {"robots": [1, 2]}}}
SWEEP_TOML = ('name = "tiny"\nseeds = 2\nroot_seed = 7\n\n[set]\nt_max = 8.0\n"map.source" = "cup"\n\n'
              '[vary]\n"strategy.name" = ["nearest"]\n"team.robots" = [1, 2]\n')


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_ctrl_c_in_a_run_exits_130_and_writes_nothing(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_run_with_progress", interrupted)
    out = tmp_path / "run"
    assert main(["run", "--map", "open", "--robots", "1", "--start", "1,1", "--out", str(out), "--quiet"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted; nothing written"
    assert not out.exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize("sent, code, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_a_real_signal_exits_with_its_code_and_leaves_no_temporary_folder(tmp_path, sent, code, word):
    """SIGTERM or Ctrl-C sent to a run busy in its kernels (most of its time is spent in them)."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "troopers.cli", "run", "--map", "gen:rooms:1", "--strategy", "field",
                             "--robots", "6", "--t-max", "100000", "--stall-time", "100000", "--out", str(out),
                             "--quiet", "--no-figures"], stderr=subprocess.PIPE, text=True)
    lock = tmp_path / ".run.troopers-lock"
    deadline = time.monotonic() + 240
    while not lock.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # the lock is taken once the command runs, signal handler installed
    time.sleep(1.5)
    proc.send_signal(sent)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert err.strip() == f"{word}; nothing written"
    assert not out.exists() and leftovers(tmp_path) == []


def wrapped_by_compiled_code(stop: BaseException) -> SystemError:
    """How numba reports a signal that arrived inside a kernel: a SystemError caused by it."""
    try:
        raise stop
    except BaseException as inner:
        try:
            raise SystemError("CPUDispatcher(<function sense>) returned a result with an exception set") from inner
        except SystemError as outer:
            return outer


@pytest.mark.parametrize("stop, code, word", [(KeyboardInterrupt(), 130, "interrupted"),
                                              (cli._Terminated(), 143, "terminated")])
@pytest.mark.parametrize("command", [["run", "--map", "open", "--robots", "1", "--start", "1,1", "--quiet"],
                                     ["compare", "--seeds", "1", "--strategies", "nearest", "--workers", "1", "--quiet"]])
def test_a_signal_inside_a_compiled_kernel_exits_with_its_code_and_one_line(tmp_path, monkeypatch, capsys, stop,
                                                                            code, word, command):
    def inside_a_kernel(*args, **kwargs):
        raise wrapped_by_compiled_code(stop)

    from troopers import compare as compare_module

    monkeypatch.setattr(cli, "_run_with_progress", inside_a_kernel)
    monkeypatch.setattr(compare_module, "compare", inside_a_kernel)
    out = tmp_path / "run"
    assert main([*command, "--out", str(out)]) == code
    assert capsys.readouterr().err.strip() == f"{word}; nothing written"
    assert not out.exists() and leftovers(tmp_path) == []


def test_an_interrupted_trial_is_not_recorded_and_the_sweep_says_what_was_kept(tmp_path, monkeypatch, capsys):
    real = experiments.run_scenario
    calls = []

    def second_interrupted(scenario):
        calls.append(scenario)
        if len(calls) == 2:  # as compiled code reports Ctrl-C: a SystemError caused by it
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as stop:
                raise SystemError("CPUDispatcher(...) returned a result with an exception set") from stop
        return real(scenario)

    monkeypatch.setattr(experiments, "run_scenario", second_interrupted)
    path = tmp_path / "tiny.toml"
    path.write_text(SWEEP_TOML)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 130
    err = capsys.readouterr().err
    assert "interrupted: the finished trials are in" in err and "--resume" in err
    recorded = rows(out / "runs.csv")
    assert len(recorded) == 1 and recorded[0]["status"] == "ok"
    assert not (tmp_path / ".out.troopers-lock").exists()


def test_resume_runs_failed_trials_again_unless_told_to_keep_them(tmp_path, monkeypatch):
    real = experiments.run_scenario
    fail = {"on": True}

    def flaky(scenario):
        if fail["on"] and scenario.robots == 2:
            raise ValueError("a worker ran out of luck")
        return real(scenario)

    monkeypatch.setattr(experiments, "run_scenario", flaky)
    sweep = parse_sweep(TINY)
    first = run_sweep(sweep, tmp_path / "out", figures=False)
    assert first.errors == 2
    fail["on"] = False
    kept = run_sweep(sweep, tmp_path / "out", resume=True, keep_errors=True, figures=False)
    assert kept.ran == 0
    again = run_sweep(sweep, tmp_path / "out", resume=True, figures=False)
    assert (again.ran, again.skipped, again.errors) == (2, 2, 0)
    assert {r["status"] for r in rows(tmp_path / "out" / "runs.csv")} == {"ok"}


def test_a_refused_resume_writes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").write_text("trial,something,else\n1,2,3\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(experiments.ScenarioError, match="columns differ"):
        run_sweep(parse_sweep(TINY), out, resume=True, figures=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_second_writer_of_one_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "busy"
    with output_lock(out):
        assert main(["run", "--map", "open", "--robots", "1", "--start", "1,1", "--out", str(out), "--quiet"]) == 2
        assert f"pid {os.getpid()}" in capsys.readouterr().err
        with pytest.raises(experiments.ScenarioError, match="another troopers process"):
            run_sweep(parse_sweep(TINY), out, figures=False)
    assert not (tmp_path / ".busy.troopers-lock").exists()
    assert main(["run", "--map", "open", "--robots", "1", "--start", "1,1", "--t-max", "5", "--out", str(out),
                 "--quiet", "--no-figures"]) == 0


def test_a_reused_run_folder_holds_only_the_new_runs_files(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "animation.gif").write_bytes(b"GIF89a from an earlier run")
    (out / "map.png").write_bytes(b"an earlier figure")
    (out / "notes.txt").write_text("the user's own file")
    assert main(["run", "--map", "open", "--robots", "1", "--start", "1,1", "--t-max", "5", "--out", str(out),
                 "--quiet", "--no-figures"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["coverage.csv", "events.csv", "manifest.json", "notes.txt",
                                                    "summary.json", "trajectories.csv"]


KILLER = '''
import os, signal
from pathlib import Path
import troopers
from troopers.policies import NearestFrontier

@troopers.register_strategy("dies-once")
class DiesOnce(NearestFrontier):
    """Like nearest, but the first worker to run it is killed, as the OOM killer would."""
    name = "dies-once"

    def reset(self, view, rng):
        marker = Path(os.environ["TROOPERS_TEST_MARKER"])
        if not marker.exists():
            marker.write_text("killed")
            os.kill(os.getpid(), signal.SIGKILL)
        super().reset(view, rng)
'''


def test_a_killed_worker_is_replaced_and_its_trials_run_again(tmp_path, monkeypatch):
    (tmp_path / "killer.py").write_text(KILLER)
    monkeypatch.setenv("TROOPERS_TEST_MARKER", str(tmp_path / "marker"))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'name = "kill"\nseeds = 3\n\n[set]\nt_max = 6.0\n"map.source" = "cup"\n'
                     f'"strategy.plugin" = "{tmp_path / "killer.py"}"\n"strategy.name" = "dies-once"\n\n'
                     '[vary]\n"team.robots" = [1, 2]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--workers", "2", "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert (tmp_path / "marker").exists()  # a worker was killed
    recorded = rows(out / "runs.csv")
    assert len(recorded) == 6 and {r["status"] for r in recorded} == {"ok"}


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
def test_workers_exit_by_themselves_when_the_sweep_process_is_killed(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('name = "long"\nseeds = 8\n\n[set]\nt_max = 100000.0\nstall_time = 100000.0\n'
                     '"map.source" = "gen:rooms:1"\n"strategy.name" = "field"\n\n[vary]\n"team.robots" = [3]\n')
    proc = subprocess.Popen([sys.executable, "-m", "troopers.cli", "sweep", str(sweep), "--workers", "2",
                             "--out", str(tmp_path / "out"), "--quiet", "--no-figures"])
    deadline = time.monotonic() + 120
    workers: list[int] = []
    while len(workers) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
        workers = _children(proc.pid)
    assert len(workers) >= 2
    time.sleep(1.0)
    proc.kill()  # SIGKILL: no cleanup in the main process
    proc.wait()
    deadline = time.monotonic() + 15
    while any(map(_alive, workers)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert [w for w in workers if _alive(w)] == []


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
def test_sigterm_stops_a_sweeps_running_workers_and_keeps_its_finished_rows(tmp_path):
    """Two short trials finish, two endless ones run: SIGTERM ends the sweep without waiting for
    them (they would never end), its workers gone and the finished rows kept."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('name = "mixed"\nseeds = 2\n\n[set]\nstall_time = 100000.0\n"map.source" = "gen:rooms:1"\n'
                     '"strategy.name" = "field"\n"team.robots" = 3\n\n[vary]\nt_max = [2.0, 100000.0]\n')
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "troopers.cli", "sweep", str(sweep), "--workers", "2",
                             "--out", str(out), "--quiet", "--no-figures"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
        if (out / "runs.csv").exists() and len(rows(out / "runs.csv")) == 2:
            break
    workers = _children(proc.pid)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=120)  # without stopping its workers it would wait for endless trials
    except subprocess.TimeoutExpired:
        for pid in [proc.pid, *workers]:
            os.kill(pid, signal.SIGKILL)
        raise
    assert proc.returncode == 143, err
    assert err.strip().startswith("terminated: the finished trials are in") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1  # one line, however long (stderr is no terminal here)
    recorded = rows(out / "runs.csv")
    assert [(r["t_max"], r["status"]) for r in recorded] == [("2.0", "ok"), ("2.0", "ok")]
    assert workers and [w for w in workers if _alive(w)] == []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited


def test_a_dying_worker_stops_compare_with_one_line(tmp_path, monkeypatch, capsys):
    (tmp_path / "killer.py").write_text(KILLER)
    monkeypatch.setenv("TROOPERS_TEST_MARKER", str(tmp_path / "marker"))
    out = tmp_path / "cmp"
    assert main(["compare", "--plugin", str(tmp_path / "killer.py"), "--strategies", "dies-once,nearest",
                 "--seeds", "2", "--workers", "2", "--out", str(out), "--quiet"]) == 1
    assert capsys.readouterr().err.strip() == "a worker process died (killed, or out of memory?); nothing written"
    assert not out.exists()
