"""Compiling once per machine: the warm-up under a machine-wide lock, and the compile notice."""

from __future__ import annotations

import subprocess
import sys

from numba import njit

from troopers import warmup
from troopers.scenario import DEFAULT_SCENARIO

PLUGIN = '''
import os
from pathlib import Path
import troopers
from troopers.policies import NearestFrontier

@troopers.register_strategy("marks-its-process")
class Marks(NearestFrontier):
    name = "marks-its-process"

    def reset(self, view, rng):
        Path(os.environ["TROOPERS_TEST_MARKER"]).write_text(str(os.getpid()))
        super().reset(view, rng)
'''


def test_a_pools_parent_never_runs_a_plugins_code_to_warm_up(tmp_path, monkeypatch):
    (tmp_path / "plugin.py").write_text(PLUGIN)
    monkeypatch.setenv("TROOPERS_TEST_MARKER", str(tmp_path / "marker"))
    monkeypatch.setattr(warmup, "_warm", set())
    sc = DEFAULT_SCENARIO.replace(strategy="marks-its-process", plugins=(str(tmp_path / "plugin.py"),), t_max=5.0)
    warmup.warm_up([sc], builtin_only=True)
    assert not (tmp_path / "marker").exists() and warmup._warm == {("nearest", False, False)}
    warmup.warm_up([sc])  # a worker warms up the strategy it runs
    assert (tmp_path / "marker").exists() and warmup._warm == {("nearest", False, False),
                                                               ("marks-its-process", False, False)}


def test_each_strategy_is_warmed_up_once_per_process(monkeypatch):
    runs = []

    class FakeSim:
        def __init__(self, sc):
            self.sc = sc

        def run(self, seed):
            runs.append((self.sc.strategy, self.sc.t_max))

    import troopers.scenario

    monkeypatch.setattr(troopers.scenario, "build_simulation", FakeSim)
    monkeypatch.setattr(warmup, "_warm", set())
    scenarios = [DEFAULT_SCENARIO.replace(strategy=s) for s in ("leader", "nearest", "leader")]
    scenarios.append(DEFAULT_SCENARIO.replace(comm_range=4.0, params=(("r_lead", 3.0),)))  # sub-teams: other kernels
    warmup.warm_up(scenarios)
    warmup.warm_up(scenarios)
    dt = DEFAULT_SCENARIO.dt
    assert runs == [("leader", warmup.WARM_UP_STEPS * dt), ("nearest", warmup.WARM_UP_STEPS * dt),
                    ("leader", warmup.WARM_UP_STEPS * dt)]


def test_the_warm_up_lock_is_held_by_one_process_at_a_time(tmp_path, monkeypatch):
    monkeypatch.setattr(warmup, "_lock_path", lambda: tmp_path / "compile.lock")  # not the machine's own
    probe = ("import fcntl, sys\nf = open(sys.argv[1], 'a')\n"
             "try:\n    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)\nexcept BlockingIOError:\n    sys.exit(3)\n")
    with warmup._machine_lock():
        held = subprocess.run([sys.executable, "-c", probe, str(warmup._lock_path())]).returncode
    free = subprocess.run([sys.executable, "-c", probe, str(warmup._lock_path())]).returncode
    assert (held, free) == (3, 0)


def test_the_compile_notice_fires_once_and_only_for_troopers_kernels():
    def kernel(x):
        return x + 1

    def other(x):
        return x * 2

    kernel.__module__ = "troopers.fake_kernels"  # as if defined in the package
    calls = []
    with warmup.on_first_compile(lambda: calls.append(1)):
        njit(other)(1)
        assert calls == []  # someone else's function compiles: no notice
        njit(kernel)(1)
        njit(kernel)(2.5)  # another specialisation: still one notice
    assert calls == [1]
