"""Compiling the simulator's kernels once per machine, and saying so.

The hot loops are numba kernels compiled on first use and cached on disk (``cache=True``), so
only the first run on a machine pays for compilation, and only for the kernels its strategy
calls. Two helpers keep that true when many processes start at once, and visible to the user:

* :func:`warm_up` runs scenarios for a few steps under a machine-wide lock: the first process
  compiles (and writes the cache) while the others wait and then load the cached code, instead
  of every worker of a pool compiling the same kernels side by side. Each process warms up a
  strategy once: the pool's parent before it starts its workers, and each worker (a Dask
  worker on another machine included) before its first run.
* :func:`on_first_compile` calls back once when a troopers kernel starts compiling, for a
  one-line notice.
"""

from __future__ import annotations

import fcntl
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Iterator

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["warm_up", "on_first_compile", "WARM_UP_STEPS"]

WARM_UP_STEPS = 5  # simulated steps a warm-up runs: enough to call the kernels of a step (late ones may follow)

_warm: set[tuple[str, bool, bool]] = set()  # the kinds of run (:func:`_kind`) this process has warmed up


def _kind(sc: "Scenario") -> tuple[str, bool, bool]:
    """What decides which kernels a run calls: its strategy, a limited radio (sub-teams) and walls
    that block the radio (line-of-sight links)."""
    return sc.strategy, math.isfinite(sc.comm_range), bool(sc.walls_block_links)


def _lock_path() -> Path:
    return Path(tempfile.gettempdir()) / f"troopers-compile-{os.getuid()}.lock"


@contextmanager
def _machine_lock() -> Iterator[None]:
    """Held by one process of this machine (and user) at a time; released when it exits, too."""
    try:
        fh = open(_lock_path(), "a")
    except OSError:  # no writable temporary folder: compile unserialised rather than fail
        yield
        return
    with fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def warm_up(scenarios: Iterable["Scenario"], steps: int = WARM_UP_STEPS, builtin_only: bool = False) -> None:
    """Run the first scenario of each kind (strategy, limited radio, walls blocking it) not
    warmed up yet in this process for ``steps`` steps, under the machine-wide compile lock.

    Only compiles (or loads) kernels; the runs are thrown away. A scenario that fails here is
    left for the real run to report. With ``builtin_only`` (a pool's parent) no plugin's code
    runs here: a strategy that is not built in is replaced by ``nearest``, which compiles the
    simulator's own kernels, so that a plugin that crashes takes down a worker, never the parent.
    """
    from .errors import interruption_behind
    from .policies import BUILTIN_STRATEGIES
    from .scenario import build_simulation

    todo = {}
    for sc in scenarios:
        if builtin_only and sc.strategy not in BUILTIN_STRATEGIES:
            sc = sc.replace(strategy="nearest", params=(), plugins=())
        if _kind(sc) not in _warm:
            todo.setdefault(_kind(sc), sc)
    if not todo:
        return
    with _machine_lock():
        for sc in todo.values():
            try:
                build_simulation(sc.replace(t_max=steps * sc.dt)).run(seed=sc.seed)
            except Exception as exc:  # the real run reports it, with its context
                stop = interruption_behind(exc)
                if stop is not None:
                    raise stop from None
            _warm.add(_kind(sc))


@contextmanager
def on_first_compile(callback: Callable[[], None]) -> Iterator[None]:
    """Call ``callback()`` once, when the first troopers kernel starts compiling (not when one
    is loaded from the cache) inside this block."""
    from numba.core import event

    class _Listener(event.Listener):
        fired = False

        def on_start(self, ev: event.Event) -> None:
            if not self.fired and ev.data["dispatcher"].py_func.__module__.startswith("troopers"):
                self.fired = True
                callback()

        def on_end(self, ev: event.Event) -> None:
            pass

    listener = _Listener()
    event.register("numba:compile", listener)
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)
