"""A run folder, written the same way from Python and from the command line.

:func:`run_to_folder` builds a scenario's simulation, runs it and writes what ``troopers run``
writes: ``summary.json``, ``coverage.csv``, ``trajectories.csv``, ``events.csv``,
``manifest.json`` (:meth:`~troopers.metrics.Result.save`), the figures, and on request the
animation, the replay page and recordings at their own paths. The folder's files are written into a
temporary folder beside it and moved in only once all are complete; a recording streams to a
temporary file renamed over its path after that. An interrupted or failed run leaves the folder
and every earlier recording as they were.

>>> import tempfile
>>> from troopers import Scenario
>>> with tempfile.TemporaryDirectory() as tmp:
...     result = run_to_folder(Scenario(map="open", robots=2, t_max=3.0), tmp, figures=False)
...     sorted(p.name for p in Path(tmp).iterdir())
['coverage.csv', 'events.csv', 'manifest.json', 'summary.json', 'trajectories.csv']
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

from .errors import ScenarioError

if TYPE_CHECKING:
    from .metrics import Result
    from .scenario import Scenario

__all__ = ["RUN_FILES", "run_to_folder", "write_run", "output_extras", "check_folder", "publish", "animation_targets",
           "need_matplotlib"]

#: The files a run folder holds; an earlier run's that a new run does not write are removed.
RUN_FILES = ("summary.json", "coverage.csv", "trajectories.csv", "events.csv", "manifest.json", "map.png",
             "coverage.png", "map3d.png", "animation.gif", "animation.mp4", "replay.html")

Runner = Callable[[Any, Any], "Result"]  # (simulation, on_step) -> result: how the run is driven


def check_folder(out: Path, what: str = "folder") -> None:
    """Fail before any work when ``out`` (a folder, or a file with ``what="file"``) cannot be written."""
    if out.exists() and out.is_dir() != (what == "folder"):
        raise ScenarioError(f"cannot write to {out}: it exists and is not a {what}")
    base = out.parent if what == "file" else out
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise ScenarioError(f"cannot write to {out}: {base} is not a writable folder")


def publish(files_dir: Path, out: Path, replaces: tuple[str, ...] = ()) -> None:
    """Move every file of ``files_dir`` into ``out`` (each rename is atomic); then remove the
    files named in ``replaces`` that an earlier run left and this one did not write, so that a
    reused folder never mixes two runs."""
    out.mkdir(parents=True, exist_ok=True)
    written = sorted(files_dir.iterdir())
    for f in written:
        os.replace(f, out / f.name)
    for name in set(replaces) - {f.name for f in written}:
        (out / name).unlink(missing_ok=True)


def animation_targets(out: Path) -> tuple[Path | None, Path | None]:
    """GIF and MP4 paths for ``FILE.gif`` (MP4 beside it when imageio-ffmpeg is there) or ``FILE.mp4``."""
    from .viz.animate import mp4_available

    suffix = out.suffix.lower()
    if suffix == ".gif":
        return out, (out.with_suffix(".mp4") if mp4_available() else None)
    if suffix == ".mp4":
        if not mp4_available():
            raise ScenarioError(f"{out}: writing MP4 needs imageio-ffmpeg: pip install 'troopers[video]'")
        return None, out
    raise ScenarioError(f"{out}: an animation must end in .gif or .mp4")


def need_matplotlib(what: str) -> None:
    """Stop with a clear error when matplotlib (the ``viz`` extra) is missing."""
    from importlib.util import find_spec

    if find_spec("matplotlib") is None:
        raise ScenarioError(f"{what} needs matplotlib: pip install 'troopers[viz]'")


class _Animation:
    """animation.gif (and .mp4): frames recorded during the run, drawn after it."""

    what = "animation"
    own_file = False  # written into the run folder

    def __init__(self, recorder: Any) -> None:
        self.recorder = recorder

    def targets(self, out_dir: Path) -> list[Path]:
        return [p for p in animation_targets(out_dir / "animation.gif") if p is not None]

    def write(self, result: Any, sim: Any, folder: Path) -> None:
        from .snapshots import ANIMATION_FRAMES
        from .viz.animate import write_animation

        write_animation(result, self.recorder.finish(result).thinned(ANIMATION_FRAMES),
                        *animation_targets(folder / "animation.gif"))


class _ReplayPage:
    """replay.html: frames recorded during the run (planar or 3-D), embedded in one self-contained page."""

    what = "replay page"
    own_file = False

    def __init__(self, recorder: Any) -> None:
        self.recorder = recorder

    def targets(self, out_dir: Path) -> list[Path]:
        return [out_dir / "replay.html"]

    def write(self, result: Any, sim: Any, folder: Path) -> None:
        from .viz.replay_page import write_replay_page

        write_replay_page(result, self.recorder.finish(result), folder / "replay.html")


class _SpaceAnimation:
    """animation.gif of a 3-D run: frames of the top view recorded during the run."""

    what = "animation"
    own_file = False

    def __init__(self) -> None:
        from .viz.space import SpaceRecorder

        self.recorder = SpaceRecorder()

    def targets(self, out_dir: Path) -> list[Path]:
        return [out_dir / "animation.gif"]

    def write(self, result: Any, sim: Any, folder: Path) -> None:
        from .viz.space import animate_space

        animate_space(self.recorder.finish(result), folder / "animation.gif")


class _Recording:
    """An MCAP (``kind="mcap"``) or Rerun (``"rerun"``) file at its own path (docs/recordings.md;
    a 3-D run's: :mod:`troopers.recordings.space_mcap`), streamed during the run to a temporary
    file beside it (its folder made if missing) and renamed over it once the run folder is written;
    an interrupted or failed run removes the temporary file and leaves an earlier file as it was."""

    own_file = True  # written at its own path, not into the run folder

    def __init__(self, path: Path, kind: str, space: bool = False):
        suffix = {"mcap": ".mcap", "rerun": ".rrd"}[kind]
        if path.suffix.lower() != suffix:
            raise ScenarioError(f"{path}: {'an MCAP' if kind == 'mcap' else 'a Rerun'} recording must end in {suffix}")
        check_folder(path, "file")
        self.path, self.kind, self.what = path, kind, f"{'MCAP' if kind == 'mcap' else 'Rerun'} recording"
        self.space = space
        self._files: Any = None

    def targets(self, out_dir: Path) -> list[Path]:
        return [self.path]

    def start(self) -> None:
        if self.space:
            from .recordings.space_mcap import SpaceMcapRecorder

            self._files = SpaceMcapRecorder(self.path, rerun=self.kind == "rerun")
            return
        from .recordings import open_recorder

        self._files = open_recorder(**{self.kind: self.path})

    def recorder(self, sim: Any) -> None:
        self._files(sim)

    def abort(self) -> None:
        if self._files is not None:
            self._files.abort()  # removes the temporary file only: an earlier recording at the path stays

    def write(self, result: Any, sim: Any, folder: Path) -> None:
        if self.space:
            self._files.finish(result)
        else:
            self._files.finish(result, sim)


def output_extras(space: bool, animate: bool = False, html: bool = False, record: str | Path | None = None,
                  rerun: str | Path | None = None) -> list[Any]:
    """What a run writes beside its basic files, checked before the run: an animation, a replay
    page, an MCAP recording (``record``, ``.mcap``) and a Rerun one (``.rrd``)."""
    if animate:
        need_matplotlib("an animation")
    if space:
        extras: list[Any] = [_SpaceAnimation()] if animate else []
        if html:
            from .viz.replay_page import SPACE_REPLAY_FRAMES
            from .viz.space import SpaceRecorder

            extras.append(_ReplayPage(SpaceRecorder(max_frames=SPACE_REPLAY_FRAMES)))
    else:
        frames = None
        if animate or html:
            from .snapshots import ANIMATION_FRAMES, Recorder

            if html:
                from .viz.replay_page import REPLAY_FRAMES

                frames = Recorder(max_frames=REPLAY_FRAMES)  # the page keeps more frames; the animation thins a copy
            else:
                frames = Recorder(max_frames=ANIMATION_FRAMES)
        extras = ([_Animation(frames)] if animate else []) + ([_ReplayPage(frames)] if html else [])
    for path, kind in ((record, "mcap"), (rerun, "rerun")):
        if path is not None:
            extras.append(_Recording(Path(path), kind, space=space))
    return extras


def _plain_run(sim: Any, on_step: Any) -> "Result":
    return sim.run(seed=sim.scenario.seed, on_step=on_step)


def write_run(sim: Any, out: str | Path, *, figures: bool = True, extras: Sequence[Any] = (),
              run: Runner | None = None) -> "Result":
    """Run ``sim`` (built from a scenario by :func:`~troopers.scenario.build_simulation`) with
    the recorders of ``extras`` (:func:`output_extras`) and write its folder ``out``, replacing an
    earlier run's files there; returns the result. ``run(sim, on_step)`` drives the run (default:
    ``sim.run`` with the scenario's seed); ``figures`` needs matplotlib."""
    from .recordings import chain

    out = Path(out)
    if figures:
        need_matplotlib("figures (figures=False writes none)")
    try:
        for extra in extras:
            if hasattr(extra, "start"):
                extra.start()
        on_step = chain(*dict.fromkeys(extra.recorder for extra in extras)) if extras else None
        result = (run or _plain_run)(sim, on_step)
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".troopers-", dir=out.parent) as tmp:
            result.save(tmp)  # with manifest.json: the simulation was built from its scenario
            if figures and result.summary.get("dimension") == 3:
                from .viz.space import save_space_figures

                save_space_figures(result, tmp)
            elif figures:
                from .viz import save_figures

                save_figures(result, tmp)
            for extra in extras:
                if not extra.own_file:
                    extra.write(result, sim, Path(tmp))
            publish(Path(tmp), out, replaces=RUN_FILES)
        for extra in extras:  # recordings at their own paths: put there once the run folder is
            if extra.own_file:
                extra.write(result, sim, out)
    except BaseException as exc:
        for extra in extras:  # an interrupted or failed run: no recording is put at its path
            if hasattr(extra, "abort"):
                extra.abort()
        if isinstance(exc, OSError):
            raise ScenarioError(f"cannot write to {out}: {exc.strerror or exc}") from None
        raise
    return result


def run_to_folder(scenario: "Scenario", out: str | Path, *, figures: bool = True, animate: bool = False,
                  html: bool = False, record: str | Path | None = None, rerun: str | Path | None = None,
                  run: Runner | None = None) -> "Result":
    """What ``troopers run SCENARIO --out OUT`` does, from Python: check the outputs, build the
    simulation, run it and write the folder (and the recordings); returns the result."""
    from ._files import output_lock
    from .scenario import build_simulation

    out = Path(out)
    check_folder(out)
    extras = output_extras(scenario.is_3d, animate, html, record, rerun)
    sim = build_simulation(scenario)
    with output_lock(out):
        return write_run(sim, out, figures=figures, extras=extras, run=run)
