"""The ``troopers`` command.

Any bad input (a missing or malformed map, a start in a wall, a non-positive range, an unknown
strategy or key) ends with one clear message on stderr and exit code 2, and writes nothing.
"""

from __future__ import annotations

import importlib.util
import math
import signal
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Iterator, Optional

import typer
from rich.console import Console
from rich.table import Table

from ._files import atomic_write_text, output_lock
from .errors import TroopersError, interruption_behind
from .run_folder import animation_targets, check_folder, need_matplotlib, publish
from .schema import BY_NAME, PARAMETER_BY_NAME, SETTINGS, STRATEGY_PARAMETERS, Setting, parse_cli_value

if TYPE_CHECKING:  # the simulator (numpy, numba, scipy) is imported by the commands that run it
    from .metrics import Result
    from .scenario import Scenario

__all__ = ["app", "main"]

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Multi-robot exploration of unknown environments (Renzaglia & Martinelli, SSRR 2010).")
_err = Console(stderr=True, soft_wrap=True)  # one message, one line: never wrapped at the terminal width


class _UsageError(TroopersError):
    pass


def _shown_default(s: Setting) -> str:
    """A setting's default as ``--help`` shows it."""
    v = s.default
    if v is None:
        return "the map's"
    if v == ():
        return "none"
    if s.kind == "points":
        return " ".join(",".join(f"{c:g}" for c in p) for p in v)
    if isinstance(v, float):
        return "unlimited" if math.isinf(v) else f"{v:g}"
    if isinstance(v, bool):
        return "on" if v else "off"
    return str(v)


def _setting_options(command: Any) -> Any:
    """``command`` with one option per setting that has a flag (:data:`troopers.schema.SETTINGS`:
    its flag, help, panel and default) and ``--set NAME=VALUE`` for every setting and strategy
    parameter; the command receives the given ones as ``overrides`` (name -> value, checked by
    :meth:`troopers.scenario.Scenario.with_overrides`)."""
    import functools
    import inspect

    from rich.markup import escape

    kinds = {"int": Optional[int], "float": Optional[float], "str": Optional[str], "bool": Optional[bool]}
    added = []
    for st in (*SETTINGS, *STRATEGY_PARAMETERS):
        if st.flag is None:
            continue
        decls = [f"{st.flag}/--no-{st.flag[2:]}"] if st.kind == "bool" else [st.flag]
        unit = f" ({st.unit})" if st.unit not in ("-", "", "-, s") else ""
        option = typer.Option(*decls, help=escape(st.help + unit), rich_help_panel=st.panel, show_default=_shown_default(st),
                              metavar={"points": "X,Y", "losses": "ROBOT@T", "names": "FILE"}.get(st.kind))
        added.append(inspect.Parameter(st.name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                       annotation=Annotated[kinds.get(st.kind, Optional[list[str]]), option]))
    names = ", ".join(s.name for s in SETTINGS)
    added.append(inspect.Parameter("set_", inspect.Parameter.KEYWORD_ONLY, default=None, annotation=Annotated[
        Optional[list[str]], typer.Option("--set", metavar="NAME=VALUE", show_default="none", help=(
            f"Any setting ({names}) or parameter of the strategy, as a TOML value (2.5, inf, true, "
            "[[1, 2]], cone:90); repeatable. docs/parameters.md lists them all."))]))
    signature = inspect.signature(command)
    kept = [p for p in signature.parameters.values() if p.name != "overrides"]

    @functools.wraps(command)
    def with_settings(*args: Any, **kw: Any) -> Any:
        flagged = [st for st in (*SETTINGS, *STRATEGY_PARAMETERS) if st.flag]
        overrides = {st.name: _from_flag(st, kw.pop(st.name)) for st in flagged if kw.get(st.name) is not None}
        for st in flagged:
            kw.pop(st.name, None)
        for text in kw.pop("set_") or ():
            name, eq, value = text.partition("=")
            if not eq or not name.strip():
                raise _UsageError(f"--set {text!r}: expected NAME=VALUE, e.g. --set spread=0.5")
            overrides[name.strip()] = parse_cli_value(BY_NAME.get(name.strip(), PARAMETER_BY_NAME.get(name.strip())),
                                                      value.strip())
        return command(*args, overrides=overrides, **kw)

    with_settings.__signature__ = signature.replace(parameters=kept + added)  # type: ignore[attr-defined]
    with_settings.__annotations__ = {**{k: v for k, v in command.__annotations__.items() if k != "overrides"},
                                     **{p.name: p.annotation for p in added}}
    return with_settings


def _from_flag(st: Setting, value: Any) -> Any:
    """A flag's value as the setting takes it: ``X,Y`` points, ``ROBOT@T`` losses, plugin paths."""
    if st.kind == "points":
        return tuple(_parse_point(v) for v in value)
    if st.kind == "losses":
        return tuple(_parse_loss(v) for v in value)
    if st.kind == "names":
        return tuple(_plugin_path(p) for p in value)
    return value


def _parse_point(text: str) -> tuple[float, ...]:
    try:
        point = tuple(float(v) for v in text.split(","))
    except ValueError:
        point = ()
    if len(point) not in (2, 3):
        raise _UsageError(f"--start {text!r}: expected X,Y in metres (X,Y,Z in a 3-D scene), e.g. --start 1.0,2.5")
    if not all(math.isfinite(v) for v in point):
        raise _UsageError(f"--start {text!r}: coordinates must be finite numbers")
    return point


def _is_scene(spec: str) -> bool:
    from .scene_names import is_scene_spec

    return is_scene_spec(spec)


def _parse_loss(text: str) -> tuple[int, float]:
    try:
        robot, t = text.split("@")
        return int(robot), float(t)
    except ValueError:
        raise _UsageError(f"--losses {text!r}: expected ROBOT@T, e.g. --losses 0@30 (robot 0 lost at 30 s)") from None


@contextmanager
def _progress_bar(show: bool) -> Iterator[Any]:
    """A rich progress bar on stderr (None when not shown); ``info`` is a free text field."""
    if not show:
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    columns = (TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"),
               TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn())
    with Progress(*columns, console=_err, transient=True) as bar:
        yield bar


@contextmanager
def _compile_notice(quiet: bool) -> Iterator[None]:
    """One line on stderr when the command compiles the simulator's kernels (a machine's first
    run of a strategy), so that the wait is explained."""
    if quiet:
        yield
        return
    from .warmup import on_first_compile

    with on_first_compile(lambda: _err.print("compiling the simulator (once per strategy and machine, then cached) ...",
                                             highlight=False, soft_wrap=True)):
        yield


LONG_RUN_NOTE_S = 60.0  # wall seconds after which a run that may take minutes more says so, once


def _long_run_note(sim, t_max: float, elapsed: float) -> str | None:
    """The note for a run ``elapsed`` wall seconds in, if it may need more than as long again
    to reach ``t_max`` at its pace so far (None otherwise)."""
    if sim.t <= 0.0:
        return None
    left = elapsed * (t_max - sim.t) / sim.t
    if left < max(LONG_RUN_NOTE_S, elapsed):
        return None
    return (f"note: a long run: {sim.t:.0f} s of {t_max:g} s simulated in {elapsed / 60:.1f} min "
            f"({100 * sim.explored_fraction:.0f} % explored); up to {left / 60:.0f} min more if it runs to the limit "
            "(--t-max, fewer robots or a smaller map shorten it; Ctrl-C stops it and writes nothing)")


def _run_with_progress(sim, sc: Scenario, show: bool, on_step=None, note: bool = True) -> Result:
    """Run the mission, with a progress bar in simulated time on a terminal and, unless ``note``
    is False, one note on stderr when the run may take minutes more; ``on_step`` is called
    after every step too."""
    started, noted = time.perf_counter(), not note
    with _progress_bar(show) as bar:
        task = None if bar is None else bar.add_task(f"{sc.strategy} on {Path(sc.map).stem}", total=sc.t_max, info="")

        def tick(s) -> None:
            nonlocal noted
            if on_step is not None:
                on_step(s)
            if s.steps % 20 == 0:
                if task is not None:
                    bar.update(task, completed=s.t, info=f"t = {s.t:.0f} s, {100 * s.explored_fraction:.1f} % explored")
                elapsed = time.perf_counter() - started
                if not noted and s.t > 0 and elapsed >= LONG_RUN_NOTE_S:
                    noted = True
                    text = _long_run_note(s, sc.t_max, elapsed)
                    if text:
                        _err.print(text, markup=False, highlight=False)

        result = sim.run(seed=sc.seed, on_step=tick)
        if bar is None:
            return result
        bar.update(task, completed=sc.t_max, info=f"{result.termination} at t = {result.sim_time:g} s")  # full, also when early
        return result


def _ros_map_target(out: Path) -> Path:
    """Check a ROS map YAML to write (its PNG goes beside it)."""
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise _UsageError(f"{out}: a ROS map is written as FILE.yaml (with FILE.png beside it)")
    check_folder(out, "file")
    if not out.parent.is_dir():
        raise _UsageError(f"cannot write to {out}: folder {out.parent} does not exist")
    return out


def _save_ros_map(grid: Any, out: Path) -> None:
    """Write ``grid`` as the ROS map ``out`` (checked by :func:`_ros_map_target`) and say so."""
    from .maps import write_ros_map

    try:
        write_ros_map(grid, out)
    except OSError as exc:
        raise _UsageError(f"cannot write to {out}: {exc.strerror or exc}") from None
    Console().print(f"wrote {out}")


def _default_out() -> Path:
    base = Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def _print_summary(result: Result, out: Path, console: Console) -> None:
    s = result.summary
    table = Table(title=f"troopers run: {s['strategy']} on {s['map']}", show_header=False, box=None)
    fmt = lambda v: "-" if v is None else (f"{v:g}" if isinstance(v, float) else str(v))  # noqa: E731
    rows = [("termination", s["termination"]), ("explored", f"{100 * s['explored_fraction']:.2f} %"),
            ("sim time", f"{s['sim_time']:g} s ({s['steps']} steps)"), ("t_90 / t_99", f"{fmt(s['t_90'])} / {fmt(s['t_99'])} s"),
            ("path length", f"{s['path_length_total']:g} m total"), ("overlap rate", fmt(s["overlap_rate"])),
            ("stalls", fmt(s["stalls"])), ("role changes", f"{s['role_changes']} (at most {s['leaders_max']} leaders)"),
            *([("radio", f"linked {100 * s['link_uptime']:.0f} % of the time, maps {s['knowledge_age_mean']:.1f} s old on average")]
              if s.get("link_uptime") is not None and s["link_uptime"] < 1.0 else []),
            *([("map messages", f"{s['bytes_sent_total'] / 1e3:,.1f} kB sent")] if s.get("bytes_sent_total") is not None else []),
            ("wall contacts", fmt(s["wall_contacts"])),
            ("min clearance", "-" if s["min_clearance"] is None else f"{_short_length(s['min_clearance'])} (robots in the field)"),
            ("wall clock", f"{s['wall_clock_s']:.2f} s"), ("written to", str(out))]
    for k, v in rows:
        table.add_row(k, str(v))
    console.print(table)


@app.command()
@_setting_options
def run(
    scenario: Annotated[Optional[Path], typer.Argument(help="Scenario file (TOML) or a ready scenario (default, paper-fig2, paper-fig3, paper-fig4, paper-fig6); default: the default one.")] = None,
    out: Annotated[Optional[Path], typer.Option(help="Output folder.", show_default="runs/<timestamp>")] = None,
    figures: Annotated[bool, typer.Option(help="Write map.png and coverage.png (needs matplotlib).", show_default="figures")] = True,
    animate: Annotated[bool, typer.Option("--animate", help="Also write animation.gif (and .mp4 with imageio-ffmpeg).", show_default="off")] = False,
    html: Annotated[bool, typer.Option("--html", help="Also write replay.html: the run to play, scrub and inspect in a browser (one file, offline).", show_default="off")] = False,
    record: Annotated[Optional[Path], typer.Option(help="Also record the run to FILE.mcap (ROS 2 messages, for Foxglove and ros2 bag; pip install 'troopers\\[mcap]').", show_default="none")] = None,
    rerun: Annotated[Optional[Path], typer.Option(help="Also record the run to FILE.rrd for the Rerun viewer (pip install 'troopers\\[rerun]').", show_default="none")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout (where the files went: on stderr).", show_default="off")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.", show_default="off")] = False,
    overrides: dict[str, Any] | None = None,
) -> None:
    """Run one exploration mission; write summary.json, coverage.csv, trajectories.csv, events.csv,
    manifest.json and figures.

    An option left out takes the scenario's value; the defaults shown are the built-in default scenario's. A new map deploys the team at its most open point unless --start is given; a new strategy drops the scenario's strategy parameters; a 3-D scene takes a 10 m sensor unless --sensor-range is given."""
    from .scenario import DEFAULT_SCENARIO, build_simulation, load_scenario

    out_dir = out or _default_out()
    check_folder(out_dir)  # before any simulating
    base: Scenario = load_scenario(scenario) if scenario is not None else DEFAULT_SCENARIO
    changes = dict(overrides or {})
    if "plugins" in changes:  # plugins given on the command line come beside the scenario's
        changes["plugins"] = base.plugins + tuple(changes["plugins"])
    sc = base.with_overrides(changes)
    from .run_folder import output_extras, write_run

    extras = output_extras(sc.is_3d, animate, html, record, rerun)
    if figures and importlib.util.find_spec("matplotlib") is None:
        figures = False
        if not quiet:
            _err.print("note: matplotlib is not installed, no figures written (pip install 'troopers[viz]')",
                       markup=False, highlight=False)
    existed = {t for extra in extras for t in extra.targets(out_dir) if t.exists()}
    show = not (quiet or as_json) and _err.is_terminal
    with _compile_notice(quiet):
        sim = build_simulation(sc)
        with output_lock(out_dir):
            result = write_run(sim, out_dir, figures=figures, extras=extras,
                               run=lambda s, on_step: _run_with_progress(s, sc, show, on_step, note=not quiet))
    if as_json:
        sys.stdout.write(result.summary_json())
        if not quiet:
            _err.print(f"written to {out_dir}", highlight=False, soft_wrap=True)
    elif not quiet:
        _print_summary(result, out_dir, Console())
    for extra in extras if not quiet else ():
        targets = extra.targets(out_dir)
        again = [t.name for t in targets if t in existed]
        _err.print(f"{extra.what}: {', '.join(map(str, targets))}"
                   + (f" (replaced the earlier {', '.join(again)})" if again else ""), highlight=False, soft_wrap=True)


def _short_length(metres: float) -> str:
    """A small length in cm, or in mm below 1 cm (a clearance of 1.1 mm is no "0 cm").

    >>> _short_length(0.234), _short_length(0.0011), _short_length(0.0)
    ('23 cm', '1.1 mm', '0 mm')
    """
    return f"{100 * metres:.0f} cm" if metres >= 0.01 else f"{1000 * metres:.1f} mm".replace("0.0 mm", "0 mm")


@contextmanager
def _workers_may_die() -> Iterator[None]:
    """A worker process that dies (killed, out of memory) stops the command with one line, exit 1."""
    from concurrent.futures.process import BrokenProcessPool

    try:
        yield
    except BrokenProcessPool:
        raise _Stopped("a worker process died (killed, or out of memory?); nothing written", 1) from None


def _plugin_path(spec: str) -> str:
    """A plugin file as an absolute path (worker processes may run elsewhere); a module name as given."""
    return str(Path(spec).resolve()) if spec.endswith(".py") else spec


@app.command("compare")
def compare_cmd(
    scenario: Annotated[Optional[Path], typer.Argument(help="Scenario file (TOML) or a ready scenario name; default: the built-in default.")] = None,
    strategies: Annotated[str, typer.Option(help="Comma-separated strategies.")] = "leader,field,nearest",
    plugin: Annotated[Optional[list[str]], typer.Option(help="A .py file or module that registers strategies; repeatable.", show_default="none")] = None,
    seeds: Annotated[int, typer.Option(help="Number of seeds (0, 1, ... N-1), the same for every strategy.")] = 20,
    workers: Annotated[Optional[int], typer.Option(help="Worker processes.", show_default="one per core")] = None,
    out: Annotated[Optional[Path], typer.Option(help="Output folder.", show_default="runs/compare-<timestamp>")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.", show_default="off")] = False,
) -> None:
    """Run several strategies on the same seeds; write comparison.csv, comparison.md, runs.csv and a figure."""
    import csv
    import io

    from .compare import compare
    from .policies import strategy_names
    from .scenario import DEFAULT_SCENARIO, build_simulation, load_scenario

    base: Scenario = load_scenario(scenario) if scenario is not None else DEFAULT_SCENARIO
    if plugin:
        base = base.replace(plugins=base.plugins + tuple(_plugin_path(p) for p in plugin))
    names = [s.strip() for s in strategies.split(",") if s.strip()]
    base.load_plugins()  # the strategies they register are named next
    for name in names:
        if name not in strategy_names():
            raise _UsageError(f"--strategies: unknown strategy {name!r}; choose from {', '.join(strategy_names())}")
    if not names:
        raise _UsageError("--strategies: give at least one strategy")
    from .experiments import check_trial_count

    check_trial_count(len(names) * seeds, "compare")
    if seeds < 1:
        raise _UsageError(f"--seeds {seeds}: must be >= 1")
    if workers is not None and workers < 1:
        raise _UsageError(f"--workers {workers}: must be >= 1")
    if out is not None:
        check_folder(out)
    build_simulation(base).reset(0)  # validate the scenario (map, starts, parameters) before any work
    with _compile_notice(quiet), _progress_bar(not quiet and _err.is_terminal) as bar, _workers_may_die():
        task = bar.add_task(f"compare on {Path(base.map).stem}", total=len(names) * seeds, info="") if bar else None
        result = compare(base, names, range(seeds), workers=workers,
                         progress=(lambda d, n: bar.update(task, completed=d, info=f"{d}/{n} runs")) if bar else None)
    failed = result.failed
    if failed:
        first = failed[0]
        what = f"every run failed; the first ({first['strategy']}, seed {first['seed']})" if len(failed) == len(result.runs) \
            else f"{len(failed)} of {len(result.runs)} runs failed (status error in runs.csv); the first ({first['strategy']}, seed {first['seed']})"
        if len(failed) == len(result.runs):
            raise _UsageError(f"{what}: {first['error']}")
        _err.print(f"note: {what}: {first['error']}", soft_wrap=True, markup=False, highlight=False)
    out_dir = out or Path("runs") / time.strftime("compare-%Y%m%d-%H%M%S")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".troopers-", dir=out_dir.parent) as tmp:
            atomic_write_text(Path(tmp) / "comparison.csv", result.csv())
            atomic_write_text(Path(tmp) / "comparison.md", result.markdown())
            ordered = sorted(result.runs, key=lambda r: r["status"] != "ok")  # a finished run's columns first
            keys = list(dict.fromkeys(k for r in ordered for k in r if k not in ("events", "path_length")))
            buf = io.StringIO()
            writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
            writer.writeheader()
            writer.writerows({k: ("" if r.get(k) is None else r[k]) for k in keys} for r in result.runs)
            atomic_write_text(Path(tmp) / "runs.csv", buf.getvalue())
            from importlib.util import find_spec

            if find_spec("matplotlib") is not None:
                from .viz import save_comparison_figure

                save_comparison_figure(result, Path(tmp) / "coverage.png",
                                       f"{Path(base.map).stem}: explored over time, {seeds} seeds")
            publish(Path(tmp), out_dir)
    except OSError as exc:
        raise _UsageError(f"cannot write to {out_dir}: {exc.strerror or exc}") from None
    if not quiet:
        sys.stdout.write(result.markdown().rstrip("\n") + "\n")  # as in comparison.md: no terminal width wraps it
        Console().print(f"written to {out_dir}", highlight=False, soft_wrap=True)


def _summary_dimension(run_dir: Path) -> int:
    """The dimension a run folder's summary.json records (2 when it says none or cannot be read:
    the replay then says what is wrong)."""
    import json

    try:
        return int(json.loads((run_dir / "summary.json").read_text(encoding="utf-8")).get("dimension", 2))
    except (OSError, ValueError, TypeError, AttributeError):
        return 2


@app.command("animate")
def animate_cmd(
    run_dir: Annotated[Path, typer.Argument(help="Output folder of `troopers run` (with manifest.json and summary.json).")],
    out: Annotated[Optional[Path], typer.Option(help="FILE.gif (an MP4 is written beside it with imageio-ffmpeg) or FILE.mp4.", show_default="RUN_DIR/animation.gif")] = None,
    fps: Annotated[float, typer.Option(help="Frames per second.")] = 15.0,
    frames: Annotated[int, typer.Option(help="Most frames to draw (evenly spaced in simulated time).")] = 150,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.", show_default="off")] = False,
) -> None:
    """Replay a run from its manifest and animate it: the map growing, robots, trajectories, clock."""
    need_matplotlib("troopers animate")
    if not (math.isfinite(fps) and fps > 0):
        raise _UsageError(f"--fps {fps}: must be a number > 0")
    if frames < 2:
        raise _UsageError(f"--frames {frames}: must be >= 2")
    if run_dir.exists() and not run_dir.is_dir():
        raise _UsageError(f"{run_dir}: not a folder (give the output folder of `troopers run`)")
    gif, mp4 = animation_targets(out or run_dir / "animation.gif")
    for target in (gif, mp4):
        if target is not None:
            check_folder(target, "file")
    target_dir = (gif or mp4).parent
    from .snapshots import replay_run
    from .viz.animate import write_animation

    with _progress_bar(not quiet and _err.is_terminal) as bar:
        task = bar.add_task(f"replaying {run_dir}", total=None, info="") if bar else None

        def tick(sim) -> None:
            if bar is not None and sim.steps % 50 == 0:
                bar.update(task, info=f"t = {sim.t:.0f} s")

        def drawn(k: int, n: int) -> None:
            if bar is not None:
                bar.update(task, description="drawing frames", completed=k, total=n, info=f"{k}/{n}")

        space = _summary_dimension(run_dir) == 3
        if space and gif is None:
            raise _UsageError(f"--out {out}: a 3-D run's animation is a GIF (FILE.gif)")
        mp4 = None if space else mp4
        if space:
            from .viz.space import animate_space, replay_space_run

            result, snapshots = replay_space_run(run_dir, max_frames=frames, on_step=tick)
        else:
            result, snapshots = replay_run(run_dir, max_frames=frames, on_step=tick)
        replaced = [t.name for t in (gif, mp4) if t is not None and t.exists()]
        try:
            target_dir.mkdir(parents=True, exist_ok=True)
            written = [animate_space(snapshots, gif, fps=fps)] if space else \
                write_animation(result, snapshots, gif, mp4, fps=fps, on_frame=drawn)
        except OSError as exc:
            raise _UsageError(f"cannot write to {target_dir}: {exc.strerror or exc}") from None
    if not quiet:
        Console().print(f"{len(snapshots)} frames of {result.summary['sim_time']:g} s: " + ", ".join(map(str, written))
                        + (f" (replaced the earlier {', '.join(replaced)})" if replaced else ""),
                        highlight=False, soft_wrap=True)


@app.command("replay")
def replay_cmd(
    run_dir: Annotated[Path, typer.Argument(help="Output folder of `troopers run` (with manifest.json and summary.json).")],
    out: Annotated[Optional[Path], typer.Option(help="HTML file to write.", show_default="RUN_DIR/replay.html")] = None,
    frames: Annotated[Optional[int], typer.Option(help="Most frames to keep (evenly spaced in simulated time).", show_default="2000; a 3-D run 400")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.", show_default="off")] = False,
) -> None:
    """Replay a run from its manifest into replay.html: play, scrub, toggle layers, follow a robot."""
    from .viz.replay_page import replay_page_for_run

    if frames is not None and frames < 2:
        raise _UsageError(f"--frames {frames}: must be >= 2")
    if run_dir.exists() and not run_dir.is_dir():
        raise _UsageError(f"{run_dir}: not a folder (give the output folder of `troopers run`)")
    target = out or run_dir / "replay.html"
    if target.suffix.lower() not in (".html", ".htm"):
        raise _UsageError(f"--out {target}: must end in .html")
    check_folder(target, "file")
    replaced = target.exists()
    try:
        with _compile_notice(quiet):
            written = replay_page_for_run(run_dir, target, max_frames=frames)
    except OSError as exc:
        raise _UsageError(f"cannot write to {target}: {exc.strerror or exc}") from None
    if not quiet:
        Console().print(f"wrote {written}" + (" (replaced the earlier one)" if replaced else ""),
                        highlight=False, soft_wrap=True)


maps_app = typer.Typer(help="List, show, generate and convert maps.", no_args_is_help=True)
app.add_typer(maps_app, name="maps")


@maps_app.command("list")
def maps_list() -> None:
    """List the built-in scenes and the map generators."""
    from .maps import GENERATORS, builtin_map, builtin_names

    table = Table(title="built-in scenes (use as --map NAME)")
    for col in ("name", "size (m)", "cells", "free"):
        table.add_column(col)
    for name in builtin_names():
        g = builtin_map(name)
        table.add_row(name, f"{g.width_m:g} x {g.height_m:g}", f"{g.shape[1]} x {g.shape[0]}", f"{100 * g.free.mean():.0f} %")
    Console().print(table)
    Console().print("generators (use as --map gen:KIND:SEED): " + ", ".join(sorted(GENERATORS)))
    Console().print("3-D scene generators (MAV runs, docs/3d.md): city")


@maps_app.command("show")
def maps_show(
    spec: Annotated[str, typer.Argument(help="Built-in name, map file or gen:KIND:SEED.")],
    out: Annotated[Optional[Path], typer.Option(help="PNG to write.", show_default="NAME.png")] = None,
    resolution: Annotated[Optional[float], typer.Option(help="Metres per cell, for plain images.", show_default="the map file's")] = None,
) -> None:
    """Draw a map, in metres, to a PNG, with the start a run on it uses by default (a 3-D scene:
    its top view with the buildings' heights)."""
    need_matplotlib("troopers maps show")
    if out is not None:
        if out.suffix.lower() != ".png":
            raise _UsageError(f"--out {out}: must end in .png")
        check_folder(out, "file")
    if _is_scene(spec):
        from .space import load_scene
        from .viz.space import plot_city_top
        from .viz.style import new_figure, save_png

        world = load_scene(spec)
        target = out or Path(f"{world.name}.png")
        fig = new_figure((8.0, 6.0))
        plot_city_top(world, ax=fig.add_subplot())
        try:
            save_png(fig, target)
        except OSError as exc:
            raise _UsageError(f"cannot write to {target}: {exc.strerror or exc}") from None
        Console().print(f"wrote {target}")
        return
    from .maps import load_map
    from .scenario import auto_start
    from .viz import save_map_preview

    g = load_map(spec, resolution=resolution)
    target = out or Path(f"{Path(g.name).stem or 'map'}.png")
    try:
        save_map_preview(g, auto_start(g), target)
    except OSError as exc:
        raise _UsageError(f"cannot write to {target}: {exc.strerror or exc}") from None
    Console().print(f"wrote {target}")


@maps_app.command("generate")
def maps_generate(
    kind: Annotated[str, typer.Argument(help="rooms, cave or obstacles; city: a 3-D scene.")],
    out: Annotated[Path, typer.Option(help="ROS map YAML to write (a PNG is written beside it); a city: a voxel file, .npz.")],
    seed: Annotated[int, typer.Option(help="Generator seed.")] = 0,
    width: Annotated[Optional[float], typer.Option(help="Map width (m).", show_default="the generator's")] = None,
    height: Annotated[Optional[float], typer.Option(help="Map height (m).", show_default="the generator's")] = None,
    resolution: Annotated[Optional[float], typer.Option(help="Metres per cell.", show_default="the generator's")] = None,
) -> None:
    """Generate a seeded map and save it as a ROS map (YAML + PNG); `--map gen:KIND:SEED[:key=value...]`
    makes the same map on the fly (docs/scenarios.md lists every generator's parameters). A city
    is written as a voxel file (docs/3d.md), `--width` and `--height` its sides in metres."""
    if kind == "city":
        _save_city(out, seed, width, height, resolution)
        return
    from .maps import generate

    target = _ros_map_target(out)
    sizes = {"width_m": width, "height_m": height, "resolution": resolution}
    _save_ros_map(generate(kind, seed, **{k: v for k, v in sizes.items() if v is not None}), target)


def _voxel_target(out: Path) -> Path:
    """Check a voxel file to write."""
    if out.suffix.lower() != ".npz":
        raise _UsageError(f"{out}: a 3-D scene is written as a voxel file and must end in .npz")
    check_folder(out, "file")
    return out


def _save_city(out: Path, seed: int, width: float | None, height: float | None, resolution: float | None) -> None:
    from .space import city

    _voxel_target(out)
    res = 0.5 if resolution is None else resolution
    if not (math.isfinite(res) and res > 0):
        raise _UsageError(f"--resolution {resolution}: must be a number > 0 (metres per voxel)")
    sizes = {k: int(round(v / res)) for k, v in (("nx", width), ("ny", height)) if v is not None}
    _save_scene(city(seed, resolution=res, **sizes), out)


def _save_scene(world: Any, out: Path) -> None:
    """Write the 3-D scene ``world`` as the voxel file ``out`` (checked: ``.npz``) and say so."""
    from .space import save_voxels

    try:
        save_voxels(world, out)
    except OSError as exc:
        raise _UsageError(f"cannot write to {out}: {exc.strerror or exc}") from None
    Console().print(f"wrote {out} ({world.shape[2]} x {world.shape[1]} x {world.shape[0]} voxels of {world.resolution:g} m)")


@maps_app.command("convert")
def maps_convert(
    source: Annotated[str, typer.Argument(help="Map file, built-in name or gen:KIND:SEED.")],
    out: Annotated[Path, typer.Argument(help="ROS map YAML to write; for a 3-D scene a voxel file, .npz.")],
    resolution: Annotated[Optional[float], typer.Option(help="Metres per cell, for plain images.", show_default="the map file's")] = None,
) -> None:
    """Convert any map the tool reads into a ROS map (YAML + PNG); a 3-D scene into a voxel file (.npz)."""
    from .maps import load_map

    if _is_scene(source):
        from .space import load_scene

        if resolution is not None:
            raise _UsageError(f"--resolution: applies to plain images only; {source} gives its own")
        _save_scene(load_scene(source), _voxel_target(out))
        return
    target = _ros_map_target(out)
    _save_ros_map(load_map(source, resolution=resolution), target)


@app.command("reproduce")
def reproduce_cmd(
    out: Annotated[Optional[Path], typer.Option(help="Output folder.", show_default="runs/reproduce-<timestamp>")] = None,
    seeds: Annotated[int, typer.Option(help="Seeds per scene and strategy (0, 1, ... N-1).")] = 10,
    workers: Annotated[Optional[int], typer.Option(help="Worker processes.", show_default="one per core")] = None,
    t_max: Annotated[Optional[float], typer.Option(help="Replace the scenarios' time limit (s), for a quick check; the report says so.", show_default="the scenarios'")] = None,
    also: Annotated[Optional[str], typer.Option(help="Comma-separated strategies to add beside leader, field, nearest and utility.", show_default="none")] = None,
    plugin: Annotated[Optional[list[str]], typer.Option(help="A .py file or module that registers strategies; repeatable.", show_default="none")] = None,
    sensor: Annotated[Optional[str], typer.Option(help="Re-measure the claims with another sensor: cone:DEGREES.", show_default="omni, the paper's")] = None,
    kinematics: Annotated[Optional[str], typer.Option(help="Re-measure the claims with unicycle robots.", show_default="holonomic, the paper's")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.", show_default="off")] = False,
) -> None:
    """Run the paper's four scenes with leader, field, nearest and utility; write figures 2-7 and report.md."""
    from .policies import load_plugin, strategy_names
    from .reproduce import SCENES, STRATEGIES, reproduce, write_report
    from .scenario import DEFAULT_SCENARIO

    need_matplotlib("troopers reproduce")
    if seeds < 1:
        raise _UsageError(f"--seeds {seeds}: must be >= 1")
    if workers is not None and workers < 1:
        raise _UsageError(f"--workers {workers}: must be >= 1")
    if t_max is not None and not (math.isfinite(t_max) and t_max > 0):
        raise _UsageError(f"--t-max {t_max}: must be a number > 0 (seconds)")
    if out is not None:
        check_folder(out)
    plugins = tuple(_plugin_path(p) for p in plugin or ())
    for p in plugins:
        load_plugin(p)
    DEFAULT_SCENARIO.with_overrides({k: v for k, v in (("sensor", sensor), ("kinematics", kinematics)) if v is not None})  # a bad one fails now
    extra = [s.strip() for s in (also or "").split(",") if s.strip()]
    for name in extra:
        if name not in strategy_names():
            raise _UsageError(f"--also: unknown strategy {name!r}; choose from {', '.join(strategy_names())}")
    out_dir = out or Path("runs") / time.strftime("reproduce-%Y%m%d-%H%M%S")
    start = time.perf_counter()
    with _compile_notice(quiet), _progress_bar(not quiet and _err.is_terminal) as bar, _workers_may_die():
        total = len(SCENES) * len(dict.fromkeys([*STRATEGIES, *extra])) * seeds
        task = bar.add_task("reproduce", total=total, info="") if bar else None
        scenes = reproduce(seeds, t_max=t_max, workers=workers, also=extra, plugins=plugins, sensor=sensor,
                           kinematics=kinematics,
                           progress=(lambda d, n: bar.update(task, completed=d, info=f"{d}/{n} runs")) if bar else None)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".troopers-", dir=out_dir.parent) as tmp:
            write_report(scenes, Path(tmp), seeds=seeds, wall_s=time.perf_counter() - start)
            publish(Path(tmp), out_dir)
    except OSError as exc:
        raise _UsageError(f"cannot write to {out_dir}: {exc.strerror or exc}") from None
    if not quiet:
        Console().print(f"figures 2-7 and report.md written to {out_dir} ({time.perf_counter() - start:.0f} s)")


@app.command("sweep")
def sweep_cmd(
    sweep_file: Annotated[Path, typer.Argument(help="Sweep file (TOML): docs/sweeps.md.")],
    workers: Annotated[Optional[int], typer.Option(help="Run trials in N worker processes.", show_default="serially")] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Run trials on a Dask cluster, e.g. tcp://HOST:8786 (pip install 'troopers\\[dask]').", show_default="none")] = None,
    out: Annotated[Optional[Path], typer.Option(help="Output folder.", show_default="runs/sweep-<name>")] = None,
    resume: Annotated[bool, typer.Option(help="Finish an interrupted sweep in --out: run the trials not recorded, and those that failed.", show_default="no-resume")] = False,
    keep_errors: Annotated[bool, typer.Option(help="With --resume, keep the failed trials as they are instead of running them again.", show_default="no-keep-errors")] = False,
    figures: Annotated[bool, typer.Option(help="Write t99_vs_team.png and coverage.png (needs matplotlib).", show_default="figures")] = True,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.", show_default="off")] = False,
) -> None:
    """Run the full factorial of a sweep file, times its seeds; write runs.csv, summary.md/csv and figures."""
    from .experiments import load_sweep, open_executor, run_sweep

    sweep = load_sweep(sweep_file)
    out_dir = out or Path("runs") / f"sweep-{sweep.name}"
    check_folder(out_dir)
    show = not quiet and _err.is_terminal
    start = time.perf_counter()
    with _compile_notice(quiet), open_executor(workers, scheduler) as (executor, in_flight), _progress_bar(show) as bar:
        task = bar.add_task(f"sweep {sweep.name}", total=len(sweep.trials), info="") if bar else None

        def tick(done: int, total: int) -> None:
            if bar is not None:
                bar.update(task, completed=done, info=f"{done}/{total} trials")

        try:
            done = run_sweep(sweep, out_dir, executor=executor, resume=resume, in_flight=in_flight,
                             progress=tick, figures=figures, keep_errors=keep_errors)
        except OSError as exc:
            raise _UsageError(f"cannot write to {out_dir}: {exc.strerror or exc}") from None
        except BaseException as exc:
            raise _stopped(exc, f"the finished trials are in {out_dir}/runs.csv; run again with --resume to "
                                "finish the sweep") from None
    if not quiet:
        Console().print(f"{done.ran} trials run ({done.errors} failed), {done.skipped} already done, "
                        f"in {time.perf_counter() - start:.1f} s: {out_dir}/summary.md")


@app.command("tune")
def tune_cmd(
    study_file: Annotated[Path, typer.Argument(help="Study file (TOML): docs/tuning.md.")],
    workers: Annotated[Optional[int], typer.Option(help="Run each trial's runs in N worker processes.", show_default="serially")] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Run each trial's runs on a Dask cluster, e.g. tcp://HOST:8786 (pip install 'troopers\\[dask]').", show_default="none")] = None,
    storage: Annotated[Optional[str], typer.Option(help="Optuna storage URL, e.g. sqlite:///study.db or postgresql://...", show_default="sqlite:///OUT/study.db")] = None,
    out: Annotated[Optional[Path], typer.Option(help="Output folder.", show_default="runs/tune-<name>")] = None,
    trials: Annotated[Optional[int], typer.Option(help="Finished (complete or pruned) trials to reach, instead of the study file's.", show_default="the study file's")] = None,
    resume: Annotated[bool, typer.Option(help="Continue the study in --out / --storage: count its finished trials, ask again those that were running when it stopped.", show_default="no-resume")] = False,
    figures: Annotated[bool, typer.Option(help="Write history.png, importances.png and objective_vs_params.png (needs matplotlib).", show_default="figures")] = True,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors; the progress bar is shown only on a terminal.", show_default="off")] = False,
) -> None:
    """Tune a strategy's parameters with Optuna over training maps and seeds; write best.toml, trials.csv, figures and report.md (with a held-out test)."""
    from .experiments import open_executor
    from .tune import load_study, run_tune
    from .tune.search import import_optuna

    import_optuna()
    if trials is not None and trials < 1:
        raise _UsageError(f"--trials {trials}: must be >= 1")
    study = load_study(study_file)
    out_dir = out or Path("runs") / f"tune-{study.name}"
    check_folder(out_dir)
    show = not quiet and _err.is_terminal
    start = time.perf_counter()
    n_trials = trials or study.trials
    with _compile_notice(quiet), open_executor(workers, scheduler) as (executor, in_flight), _progress_bar(show) as bar:
        task = bar.add_task(f"tune {study.name}", total=n_trials, info="") if bar else None

        def tick(done: int, total: int, info: str) -> None:
            if bar is not None:
                bar.update(task, completed=done, info=f"{done}/{total} trials" + (f"; {info}" if info else ""))

        try:
            done = run_tune(study, out_dir, executor=executor, in_flight=in_flight, storage=storage, resume=resume,
                            trials=n_trials, progress=tick, figures=figures)
        except OSError as exc:
            raise _UsageError(f"cannot write to {out_dir}: {exc.strerror or exc}") from None
        except BaseException as exc:
            raise _stopped(exc, f"the finished trials are in the study's storage ({storage or out_dir / 'study.db'}); "
                                "run again with --resume to finish the study") from None
    if not quiet:
        Console().print(f"{done.ran} trials run now, {done.before} finished before ({done.pruned} pruned, "
                        f"{done.failed} failed in all), in {time.perf_counter() - start:.1f} s; best: "
                        + ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                                    for k, v in done.best_params.items())
                        + f"; {out_dir}/report.md and {out_dir}/best.toml", highlight=False, soft_wrap=True)


def _print_version(value: bool) -> None:
    if value:
        from . import __version__

        Console().print(f"troopers {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_print_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """troopers: multi-robot exploration with leaders and troopers."""


def _command() -> Any:
    """The click command of the app, its flags shown without a value placeholder in the help
    (typer writes ``<bool>`` beside a flag that takes no value)."""
    import click

    def strip(cmd: Any) -> None:
        for param in [*cmd.params, cmd.get_help_option(click.Context(cmd))]:
            if getattr(param, "is_flag", False):
                param.metavar = ""
        for sub in getattr(cmd, "commands", {}).values():
            strip(sub)

    cmd = typer.main.get_command(app)
    strip(cmd)
    return cmd


def _error(message: str) -> int:
    from rich.markup import escape

    _err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    return 2


def _is_usage_error(exc: Exception) -> bool:
    """An error of the command-line parser (typer's own click, or click)."""
    if isinstance(exc, typer.TyperException):
        return True
    try:
        import click
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, click.exceptions.ClickException)


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` and temporary folder runs."""


class _Stopped(Exception):
    """A command interrupted after keeping part of its results: what to say, and the exit code."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code


#: Exit codes of an interrupt (Ctrl-C) and of SIGTERM, by shell convention (128 + signal).
_INTERRUPT_CODE, _TERMINATE_CODE = 130, 143
_STOP_WORD = {_INTERRUPT_CODE: "interrupted", _TERMINATE_CODE: "terminated"}


def _stop_code(exc: BaseException) -> int | None:
    """The exit code of the Ctrl-C or SIGTERM behind ``exc`` (itself, or the exception that compiled
    code wraps it in: numba reports a signal that arrived inside a kernel as a ``SystemError``), or
    None when ``exc`` is no interrupt."""
    stop = interruption_behind(exc)
    if isinstance(stop, KeyboardInterrupt):
        return _INTERRUPT_CODE
    if isinstance(stop, _Terminated):
        return _TERMINATE_CODE
    return None


def _stopped(exc: BaseException, kept: str) -> BaseException:
    """``exc`` as raised again, or, when it is an interrupt, a :class:`_Stopped` saying what was ``kept``."""
    code = _stop_code(exc)
    return exc if code is None else _Stopped(f"{_STOP_WORD[code]}: {kept}", code)


def _on_sigterm(signum: int, frame: Any) -> None:
    raise _Terminated()


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the app, turning bad input into exit code 2 with one message, Ctrl-C into
    130 and SIGTERM into 143 (with one line saying what was kept)."""
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        rc = _command().main(args=argv, standalone_mode=False, prog_name="troopers")
    except TroopersError as exc:
        return _error(str(exc))
    except _Stopped as exc:
        _err.print(str(exc), markup=False, highlight=False)
        return exc.code
    except (typer.Exit, typer.Abort) as exc:
        return getattr(exc, "exit_code", _INTERRUPT_CODE)
    except BaseException as exc:
        code = _stop_code(exc)
        if code is not None:  # Ctrl-C or SIGTERM, raised in Python or wrapped by a compiled kernel
            _err.print(f"{_STOP_WORD[code]}; nothing written")
            return code
        if not isinstance(exc, Exception) or not _is_usage_error(exc):
            raise
        if type(exc).__name__ == "NoArgsIsHelpError":  # `troopers` or `troopers maps` alone: the help
            exc.show()
            return 0
        ctx = getattr(exc, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        return _error(f"{exc.format_message() if hasattr(exc, 'format_message') else exc}{hint}")
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if rc == _INTERRUPT_CODE:  # typer turns a Ctrl-C inside a command into this code
        _err.print("interrupted; nothing written")
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
