"""Start-up cost of troopers as a new user meets it: import, --help, the first and later runs.

Run::

    python benchmarks/bench_startup.py            # everything (about 2 minutes on 2 cores)
    python benchmarks/bench_startup.py --quick    # no per-strategy cold runs, no pool check

Every figure is one fresh process, timed from outside with ``time.perf_counter`` (wall) and
``os.wait4`` (CPU of the process and its children). *Cold* runs get an empty numba cache
(``NUMBA_CACHE_DIR`` pointed at a new temporary folder), as on a fresh install; *warm* runs
reuse the cache the cold run filled, and are repeated (``--repeat``, median shown). Python's own
bytecode caches are used as they are (``pip install`` writes them for the dependencies).

What is measured
----------------
* ``import troopers`` and ``troopers --help``: warm; target at most 0.2 s each.
* ``troopers run`` of the default scenario (figures included): cold, target at most 10 s of
  wall clock, and warm, target at most 1 s of CPU.
* the split of one warm run (``--split`` alone): imports, numba's cache loading per module, the
  simulation, and the figures (matplotlib's import and the drawing).
* the first run of each other strategy (``--no-figures``), each with its own empty caches: what a
  user who starts with that strategy waits.
* ``troopers compare`` over 4 seeds with 2 worker processes, cold: its CPU time against the cold
  run's shows that the workers do not each compile again (the parent compiles once, the workers
  load the cache).

Timings are wall clock on a shared machine: the load average is printed with them.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Targets of the issue on start-up (seconds; "run warm" is CPU time, the others wall clock).
TARGETS = {"import": 0.2, "help": 0.2, "run cold": 10.0, "run warm": 1.0}
CPU_TARGETS = {"run warm"}
STRATEGIES = ("field", "nearest", "utility", "random")

#: Run in a fresh process with a warm cache: where the time of one default run goes.
SPLIT = r"""
import collections, sys, time
t0 = time.perf_counter()
import troopers.cli, troopers.scenario, troopers.sim, troopers.policies
t_imports = time.perf_counter() - t0
from numba.core import caching
from numba.core.registry import cpu_target
t = time.perf_counter()
cpu_target.target_context.refresh()  # what the first kernel loaded would pay
t_numba = time.perf_counter() - t
loads = collections.Counter()
real = caching.Cache.load_overload
def timed_load(self, sig, ctx):
    t = time.perf_counter()
    try:
        return real(self, sig, ctx)
    finally:
        loads[self._py_func.__module__] += time.perf_counter() - t
caching.Cache.load_overload = timed_load
import troopers.viz
drawing = [0.0]
real_fig = troopers.viz.save_figures
def timed_fig(*a, **k):
    t = time.perf_counter()
    try:
        return real_fig(*a, **k)
    finally:
        drawing[0] += time.perf_counter() - t
troopers.viz.save_figures = timed_fig
t = time.perf_counter()
troopers.cli.main(["run", "--quiet", "--out", sys.argv[1]])
t_run = time.perf_counter() - t
rows = [("imports (troopers, numpy, numba, scipy, typer)", t_imports),
        ("numba's code generator set-up (once, at the first kernel)", t_numba)]
rows += [(f"numba cache loading: {m}", v) for m, v in loads.most_common()]
rows += [("simulation and files (the rest of the run)", t_run - sum(loads.values()) - drawing[0]),
         ("figures: matplotlib's import, drawing map.png and coverage.png", drawing[0])]
for name, v in rows:
    print(f"{name}\t{v}")
"""


def _exe() -> str:
    exe = shutil.which("troopers")
    if exe is None:
        raise SystemExit("the troopers command is not on PATH (pip install -e .)")
    return exe


def timed(cmd: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float]:
    """Run ``cmd``; returns (wall seconds, CPU seconds of it and its children)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{proc.stderr.read().decode()}")
    proc.stderr.close()
    return wall, usage.ru_utime + usage.ru_stime


def empty_cache(root: Path) -> dict[str, str]:
    """The environment of a process with a new, empty numba cache."""
    return {**os.environ, "NUMBA_CACHE_DIR": tempfile.mkdtemp(prefix="numba-cache-", dir=root)}


def print_split(text: str) -> None:
    """The table of :data:`SPLIT`'s output (name TAB seconds per line)."""
    print("where one warm default run goes (in process, wall s)")
    for line in text.strip().splitlines():
        name, seconds = line.rsplit("\t", 1)
        print(f"  {name:60s} {float(seconds):6.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="skip the per-strategy cold runs and the pool check")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of each warm figure (median shown)")
    ap.add_argument("--split", action="store_true", help="only where the time of one warm default run goes")
    args = ap.parse_args(argv)
    exe = _exe()
    rows: list[tuple[str, float, float, float | None]] = []
    with tempfile.TemporaryDirectory(prefix="troopers-startup-") as tmp:
        root = Path(tmp)
        out = lambda name: str(root / "out" / name)  # noqa: E731
        env = empty_cache(root)

        wall, cpu = timed([exe, "run", "--out", out("cold")], env, root)
        rows.append(("run cold", wall, cpu, TARGETS["run cold"]))
        split = subprocess.run([sys.executable, "-c", SPLIT, out("split")], env=env, cwd=root, check=True,
                               capture_output=True, text=True).stdout
        if args.split:
            print_split(split)
            return 0
        for name, cmd in (("import", [sys.executable, "-c", "import troopers"]),
                          ("help", [exe, "--help"]),
                          ("run warm", [exe, "run", "--out", out("warm")])):
            samples = [timed(cmd, env, root) for _ in range(args.repeat)]
            rows.append((name, statistics.median(w for w, _ in samples), statistics.median(c for _, c in samples),
                         TARGETS[name]))
        if not args.quick:
            for strategy in STRATEGIES:
                wall, cpu = timed([exe, "run", "--strategy", strategy, "--no-figures", "--out", out(strategy)],
                                  empty_cache(root), root)
                rows.append((f"run cold, {strategy} first", wall, cpu, None))
            wall, cpu = timed([exe, "compare", "--strategies", "leader", "--seeds", "4", "--workers", "2",
                               "--quiet", "--out", out("compare")], empty_cache(root), root)
            rows.append(("compare cold, 4 seeds, 2 workers", wall, cpu, None))

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; python {sys.version.split()[0]}\n")
    print(f"{'what':38s} {'wall s':>8s} {'cpu s':>8s} {'target':>8s}")
    ok_all = True
    for name, wall, cpu, target in rows:
        verdict = ""
        if target is not None:
            ok = (cpu if name in CPU_TARGETS else wall) <= target
            ok_all &= ok
            verdict = f"<= {target:g} {'cpu' if name in CPU_TARGETS else 'wall'} {'PASS' if ok else 'FAIL'}"
        print(f"{name:38s} {wall:8.2f} {cpu:8.2f} {verdict}")
    cold_cpu = rows[0][2]
    pool = [r for r in rows if r[0].startswith("compare cold")]
    if pool:
        print(f"\ncompare cold CPU / run cold CPU = {pool[0][2] / cold_cpu:.2f} "
              "(about 1: the kernels are compiled once, not once per worker)")
    print()
    print_split(split)
    print(f"overall: {'PASS' if ok_all else 'FAIL'}")
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
