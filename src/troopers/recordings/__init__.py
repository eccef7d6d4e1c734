"""Recordings of a run for robotics viewers: MCAP (Foxglove, ROS 2 bag tools) and Rerun.

One call records a scenario::

    from troopers import Scenario
    from troopers.recordings import record_run
    result = record_run(Scenario(), mcap="run.mcap", rerun="run.rrd")

or, beside other ``on_step`` callbacks of :meth:`~troopers.sim.Simulation.run`::

    rec = open_recorder(mcap="run.mcap")
    result = sim.run(seed, on_step=chain(rec, other_callback))
    rec.finish(result, sim)

The topics, entity paths, rates and frames are listed in ``docs/recordings.md``. Writing MCAP
needs the ``mcap`` extra, Rerun the ``rerun`` extra; both are imported only when used.

The files are written like run folders: under a temporary name beside the path given
(``.NAME.XXXXXXXX.tmp``; a missing folder is made), renamed over the path only when the recording
is complete. An interrupted or failed run (``rec.abort()``) leaves an earlier file at the path as
it was and no temporary file; a path that cannot be written, or a write error such as a full
disk, raises :class:`~troopers.errors.ScenarioError` naming the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import TroopersError
from .recorder import Rates, RunRecorder, Sink, chain, ns

if TYPE_CHECKING:
    from ..metrics import Result
    from ..scenario import Scenario

__all__ = ["MissingExtraError", "Rates", "RunRecorder", "Sink", "chain", "ns", "open_recorder", "record_run",
           "write_mcap", "write_rerun", "McapSink", "RerunSink", "TOPICS", "ENTITIES"]


class MissingExtraError(TroopersError):
    """An optional dependency a recording needs is not installed (the message says what to install)."""


def __getattr__(name: str):
    if name in ("McapSink", "TOPICS"):
        from . import mcap_sink

        return getattr(mcap_sink, name)
    if name in ("RerunSink", "ENTITIES"):
        from . import rerun_sink

        return getattr(rerun_sink, name)
    raise AttributeError(name)


def open_recorder(mcap: str | Path | None = None, rerun: str | Path | None = None,
                  rates: Rates | None = None) -> RunRecorder:
    """A :class:`RunRecorder` writing to an MCAP file, a Rerun file, or both.

    Raises :class:`MissingExtraError` (before any file is made) when the package a file needs is
    missing, and :class:`~troopers.errors.ScenarioError` naming the path when a file cannot be
    written there (a folder, a folder that is not writable).
    """
    if mcap is None and rerun is None:
        raise ValueError("give mcap= or rerun= (a file path)")
    sinks: list[Sink] = []
    if rerun is not None:  # check both extras before the first file is opened
        from .mcap_sink import _missing

        try:
            import rerun as _rr  # noqa: F401
        except ImportError:
            raise _missing("rerun") from None
    try:
        if mcap is not None:
            from .mcap_sink import McapSink

            sinks.append(McapSink(mcap))
        if rerun is not None:
            from .rerun_sink import RerunSink

            sinks.append(RerunSink(rerun))
        return RunRecorder(sinks, rates)
    except BaseException:
        for s in sinks:
            s.discard()
        raise


def record_run(scenario: "Scenario", mcap: str | Path | None = None, rerun: str | Path | None = None,
               seed: int | None = None, rates: Rates | None = None,
               on_step=None) -> "Result":
    """Run ``scenario`` (with its own seed unless ``seed`` is given) and record it.

    The paths are checked before the simulation is built; an interrupted or failed run writes
    nothing and leaves earlier files at the paths as they were.

    Examples
    --------
    >>> import tempfile, os
    >>> from troopers import Scenario
    >>> d = tempfile.mkdtemp()
    >>> r = record_run(Scenario(map="open", robots=2, t_max=2.0), mcap=os.path.join(d, "run.mcap"))
    >>> r.summary["sim_time"], os.path.getsize(os.path.join(d, "run.mcap")) > 0
    (2.0, True)
    """
    from ..scenario import build_simulation

    rec = open_recorder(mcap=mcap, rerun=rerun, rates=rates)
    try:
        sim = build_simulation(scenario)
        result = sim.run(seed=scenario.seed if seed is None else seed, on_step=chain(rec, on_step))
        return rec.finish(result, sim)
    except BaseException:
        rec.abort()
        raise


def write_mcap(scenario: "Scenario", path: str | Path, seed: int | None = None,
               rates: Rates | None = None) -> "Result":
    """Run ``scenario`` and write its MCAP recording to ``path``; returns the run's result."""
    return record_run(scenario, mcap=path, seed=seed, rates=rates)


def write_rerun(scenario: "Scenario", path: str | Path, seed: int | None = None,
                rates: Rates | None = None) -> "Result":
    """Run ``scenario`` and write its Rerun recording (``.rrd``) to ``path``; returns the result."""
    return record_run(scenario, rerun=path, seed=seed, rates=rates)
