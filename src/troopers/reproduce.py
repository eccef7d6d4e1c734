"""The paper's report: its four scenes with the paper's method, its baseline and two classical
ones; figures 2-7 and ``report.md``.

Renzaglia & Martinelli (SSRR 2010), section IV, shows four simulations; each is a scenario file
in ``scenarios/``. Every scene runs with ``leader`` (the paper's method), ``field`` (the same
potential field without leaders, the paper's comparison) and the baselines ``nearest``
(Yamauchi 1998) and ``utility`` (Burgard et al. 2005) on the same seeds, through
:func:`~troopers.compare.compare`; each figure's claim is judged from paired statistics
(:mod:`troopers.claims`). The map figures show seed 0; the coverage figures the mean and the
spread over all seeds.

======  ====================  ==================================================================
figure  scenario              what the paper shows
======  ====================  ==================================================================
2       ``paper-fig2.toml``   three robots (r = 2 m) spread out over a complex non-convex scene
3       ``paper-fig3.toml``   r = 2.5 m: (a) with a leader the map is explored, (b) without
                              leaders it is not, at the same time
4, 5    ``paper-fig4.toml``   four robots, r = 1.5 m, another deployment: both methods finish,
                              the leader sooner (fig. 5: explored fraction over time)
6, 7    ``paper-fig6.toml``   other obstacles: without leaders the team stops in a local minimum;
                              the leader's coverage keeps rising (fig. 7)
======  ====================  ==================================================================
"""

from __future__ import annotations

from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .claims import Claim, baseline_rows, explored_at_time, scene_claims
from .compare import Comparison, compare
from .errors import ScenarioError
from .metrics import Result
from .policies import make_policy
from .scenario import SCENARIOS_DIR, Scenario, load_scenario, run_scenario
from .stats import EFFECT_MIN_N, mean_ci

__all__ = ["SCENES", "STRATEGIES", "Scene", "reproduce", "write_report", "explored_at"]

#: The paper's method, the paper's comparison, and two classical baselines.
STRATEGIES = ("leader", "field", "nearest", "utility")

#: Scene name -> (scenario file, figures it reproduces).
SCENES = {"paper-fig2": ("paper-fig2.toml", (2,)), "paper-fig3": ("paper-fig3.toml", (3,)),
          "paper-fig4": ("paper-fig4.toml", (4, 5)), "paper-fig6": ("paper-fig6.toml", (6, 7))}


def explored_at(curves: list[tuple[np.ndarray, np.ndarray]], times: list[float]) -> list[float]:
    """Mean explored fraction over runs at each of ``times`` [s] (a finished run keeps its last value).

    >>> explored_at([(np.array([0.0, 10.0]), np.array([0.0, 1.0])), (np.array([0.0, 5.0]), np.array([0.0, 0.5]))], [5.0, 20.0])
    [0.5, 0.75]
    """
    return [float(np.mean([explored_at_time(t, e, x) for t, e in curves])) for x in times]


@dataclass
class Scene:
    """One scene's comparison over seeds and the seed-0 runs its map figures show.

    ``file_t_max`` is the scenario file's own time limit; ``scenario.t_max`` the one used.
    """

    name: str
    figures: tuple[int, ...]
    scenario: Scenario
    comparison: Comparison
    maps: dict[str, Result]
    file_t_max: float

    @property
    def strategies(self) -> list[str]:
        """The strategies run: :data:`STRATEGIES` and any added ones."""
        return list(self.comparison.curves)

    def runs(self, strategy: str) -> list[tuple[dict, np.ndarray, np.ndarray]]:
        """``(summary, t, explored)`` of every seed of ``strategy``, in seed order."""
        summaries = [r for r in self.comparison.runs if r["strategy"] == strategy]
        return [(s, t, e) for s, (t, e) in zip(summaries, self.comparison.curves[strategy])]

    @property
    def shortened_to(self) -> float | None:
        """The time limit used, when it is shorter than the file's."""
        return self.scenario.t_max if self.scenario.t_max < self.file_t_max else None

    def claims(self) -> list[Claim]:
        """The claims of this scene's figures, judged on its runs."""
        return scene_claims(self.name, {s: self.runs(s) for s in self.strategies}, self.shortened_to)


def _map_runs(sc: Scenario, strategies: Sequence[str], same_time: bool) -> dict[str, Result]:
    """Seed 0 of each strategy as :func:`compare` runs it; with ``same_time`` the others stop
    when the leader's run ended (runs are deterministic, so this is the same run cut short)."""
    leader = run_scenario(sc.replace(strategy="leader", seed=0))
    t_max = leader.sim_time if same_time else sc.t_max
    return {"leader": leader} | {s: run_scenario(sc.replace(strategy=s, seed=0, params=(), t_max=t_max))
                                 for s in strategies if s != "leader"}


def reproduce(seeds: int = 10, scenarios_dir: Path | None = None, t_max: float | None = None,
              executor: Executor | None = None, workers: int | None = None,
              progress: Callable[[int, int], None] | None = None, also: Sequence[str] = (),
              plugins: Sequence[str] = (), sensor: str | None = None, kinematics: str | None = None) -> list[Scene]:
    """Run every scene with every strategy of :data:`STRATEGIES`, and the registered strategies
    ``also`` (their default parameters; ``plugins`` register them), on seeds ``0 .. seeds-1``.

    ``t_max`` replaces the scenario files' time limit (a quicker, weaker check; the report says
    so). ``sensor`` (``cone:DEGREES``) and ``kinematics`` (``unicycle``) replace the paper's
    omnidirectional sensor and holonomic robots: the claims re-measured for robots with a heading.
    ``progress(done, total)`` counts finished runs.
    """
    strategies = list(STRATEGIES) + [s for s in dict.fromkeys(also) if s not in STRATEGIES]
    folder = scenarios_dir or SCENARIOS_DIR
    files = {}
    for name, (file, _) in SCENES.items():
        if not (folder / file).is_file():
            raise ScenarioError(f"{folder / file}: the paper's scenario file is missing")
        sc = load_scenario(folder / file)
        files[name] = sc.with_overrides({"plugins": tuple(plugins)}) if plugins else sc
    for name in strategies:
        make_policy(name)  # an unknown strategy fails before any run
    total = len(SCENES) * len(strategies) * seeds
    scenes = []

    def run_all(pool: Executor) -> None:
        for k, (name, file_sc) in enumerate(files.items()):
            given = {"t_max": t_max, "sensor": sensor, "kinematics": kinematics}
            sc = file_sc.with_overrides({k: v for k, v in given.items() if v is not None})
            tick = None if progress is None else (lambda d, _n, k=k: progress(k * len(strategies) * seeds + d, total))
            result = compare(sc, strategies, range(seeds), executor=pool, progress=tick)
            figs = SCENES[name][1]
            scenes.append(Scene(name, figs, sc, result, _map_runs(sc, strategies, same_time=3 in figs), file_sc.t_max))

    if executor is None:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            run_all(pool)
    else:
        run_all(executor)
    return scenes


# ------------------------------------------------------------------------------------ report
CAPTIONS = {"leader": "with the leader (the paper's method)", "field": "without leaders (the paper's comparison)",
            "nearest": "nearest frontier (Yamauchi 1998)", "utility": "cost-utility (Burgard et al. 2005)"}
MARK = {True: "holds", False: "fails", None: "undecided"}


def _ci(values: list[float | None], unit: str = " s", scale: float = 1.0) -> str:
    m, h = mean_ci(values)
    n = sum(v is not None for v in values)
    if m is None:
        return "never reached"
    return f"{scale * m:.1f}" + (f" ± {scale * h:.1f}" if h is not None else "") + f"{unit} (n = {n})"


def _curve_line(scene: Scene) -> str:
    """The mean explored fraction at a few times, per strategy (what figs. 5 and 7 plot)."""
    times = [t for t in (30.0, 60.0, 120.0, 300.0) if t <= scene.scenario.t_max] or [scene.scenario.t_max]
    parts = []
    for strategy in scene.strategies:
        runs = [s for s, _, _ in scene.runs(strategy)]
        at = explored_at(scene.comparison.curves[strategy], times)
        parts.append(f"`{strategy}`: " + ", ".join(f"{100 * f:.1f} % at {t:g} s" for t, f in zip(times, at))
                     + f"; stall time per run, summed over its {scene.scenario.robots} robots, "
                       f"{_ci([r['stall_time_total'] for r in runs])}")
    return "Mean explored fraction over the seeds: " + ". ".join(parts) + "."


def _baselines(scene: Scene) -> tuple[list[str], list[str]]:
    """The paired table of every strategy against ``leader``, and a sentence per strategy that
    beats it."""
    rows = baseline_rows({s: scene.runs(s) for s in scene.strategies})
    lines = ["| strategy | complete | t_99 minus `leader`'s t_99, paired per seed |", "|---|---|---|"]
    wins = []
    for r in rows:
        lines.append(f"| `{r['strategy']}` | {r['complete']}/{r['runs']} | {r['t99_diff'].text(' s')} |")
        if r["beats_reference"]:
            wins.append(f"On `{scene.name}`, `{r['strategy']}` reaches 99 % sooner than `leader`: "
                        f"{r['t99_diff'].text(' s')}.")
    lines.append("")
    lines.append("t_99 of a run that never reached 99 % counts as its time limit; d_z is the mean difference over "
                 f"the standard deviation of the differences (given from {EFFECT_MIN_N} seeds on).")
    return lines, wins


def _map_figure(scene: Scene, path: Path, same_time: bool) -> Any:
    """The seed-0 map of every strategy, a panel each, with one legend for every colour and mark.

    With ``same_time`` (fig. 3) the other strategies' runs were stopped when the leader's run
    ended, and their panels say so instead of calling it a timeout."""
    from .viz.figures import belief_classes, map_handles, plot_map
    from .viz.style import map_layout, new_figure, save_png

    results = [scene.maps[s] for s in scene.strategies]
    g = results[0].grid
    cols, rows = 2, -(-len(results) // 2)
    (w, h), _ = map_layout(g.width_m, g.height_m, long_side=4.4, side=0.0, top=0.0, min_height=0.0)
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    side = 2.0  # inches of legend on the right
    size = (cols * (w + 0.2) + side, rows * (h + 0.75) + 0.3)
    fig = new_figure(size, layout=ConstrainedLayoutEngine(rect=(0, 0, 1 - side / size[0], 1)))
    axes = fig.subplots(rows, cols, squeeze=False)
    lead = scene.maps["leader"]
    state = ("stopped at the leader's completion time" if lead.termination == "complete"
             else "stopped when the leader's run ended")
    for ax in axes.flat[len(results):]:
        ax.set_visible(False)
    for ax, strategy, result, letter in zip(axes.flat, scene.strategies, results, "abcdefghijklmnop"):
        cut = same_time and result.termination == "timeout" and strategy != "leader"
        plot_map(result, ax=ax, legend=None, state=state if cut else None)
        ax.set_title(f"({letter}) {CAPTIONS.get(strategy, strategy)}\n" + ax.get_title(), fontsize=8)
    title = (f"Every run shown at t = {lead.sim_time:g} s, when the leader's run "
             f"{'completed' if lead.termination == 'complete' else 'ended'}") if same_time else ""
    if scene.shortened_to is not None:
        title = "; ".join(filter(None, [title, _cut_note(scene).removeprefix("; ")]))
    if title:
        fig.suptitle(title, fontsize=9)
    classes = np.unique(np.concatenate([np.unique(belief_classes(r.belief, r.grid.occupied)) for r in results]))
    handles = list({h.get_label(): h for r in results for h in map_handles(r, classes)}.values())
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(1 - side / size[0], 0.97), fontsize=7,
               frameon=False)
    save_png(fig, path)
    return fig


def _cut_note(scene: Scene) -> str:
    """What a figure's title adds when its runs' time limit was shortened."""
    cut = scene.shortened_to
    return "" if cut is None else f"; time limit shortened to {cut:g} s (the scenario's: {scene.file_t_max:g} s)"


def _coverage_figure(scene: Scene, path: Path, title: str) -> None:
    from .viz.figures import save_comparison_figure

    save_comparison_figure(scene.comparison, path, title)


def _limit_line(scenes: list[Scene]) -> str:
    files = ", ".join(sorted({f"{s.file_t_max:g}" for s in scenes}))
    used = sorted({s.scenario.t_max for s in scenes})
    if any(s.shortened_to is not None for s in scenes):
        return (f"**Time limit shortened to {', '.join(f'{t:g}' for t in used)} s** (the scenario files use "
                f"{files} s): a quick check, weaker than the full report; each verdict says when the limit may "
                "explain it.")
    return f"Time limit: {', '.join(f'{t:g}' for t in used)} s (the scenario files use {files} s)."


def _robot_line(scenes: list[Scene]) -> str:
    sc = scenes[0].scenario
    if sc.sensor == "omni" and sc.kinematics == "holonomic":
        return "The paper's robots: holonomic, with an omnidirectional sensor."
    return (f"**Not the paper's robots**: sensor `{sc.sensor}`, `{sc.kinematics}` kinematics, turning at most "
            f"{sc.turn_rate:g} degrees/s (the paper's are holonomic, with an omnidirectional sensor).")


def write_report(scenes: list[Scene], out_dir: Path, seeds: int, wall_s: float) -> list[Path]:
    """Write ``fig2.png`` ... ``fig7.png``, one comparison CSV per scene and ``report.md``."""
    import matplotlib

    matplotlib.use("Agg")
    from . import __version__
    from ._files import atomic_write_text

    by = {s.name: s for s in scenes}
    n = f"{seeds} seed{'s' if seeds > 1 else ''}"
    for name, same_time in (("paper-fig2", False), ("paper-fig3", True), ("paper-fig4", False), ("paper-fig6", False)):
        _map_figure(by[name], out_dir / f"fig{SCENES[name][1][0]}.png", same_time)
    _coverage_figure(by["paper-fig4"], out_dir / "fig5.png", f"Fig. 5 (scene of fig. 4): explored over time, mean and "
                     f"min-max range of {n}{_cut_note(by['paper-fig4'])}")
    _coverage_figure(by["paper-fig6"], out_dir / "fig7.png", f"Fig. 7 (scene of fig. 6): explored over time, mean and "
                     f"min-max range of {n}{_cut_note(by['paper-fig6'])}")
    written = [out_dir / f"fig{k}.png" for k in range(2, 8)]

    lines = ["# Reproducing Renzaglia & Martinelli (SSRR 2010), figures 2-7", "",
             f"`leader` (the paper's method), `field` (the same potential field without leaders, the paper's "
             f"comparison) and the baselines `nearest` (Yamauchi 1998) and `utility` (Burgard et al. 2005) on the "
             f"paper's four scenes, {n} each (0 to {seeds - 1}; the same deployments for every strategy). Map "
             f"figures show seed 0; coverage figures the mean and range over the seeds. Times are simulated "
             f"seconds. {_limit_line(scenes)} {_robot_line(scenes)} troopers {__version__}, {wall_s:.0f} s of "
             "wall-clock time.", "",
             "Each claim is split into parts judged on paired runs (the same seed for every strategy): a rate by "
             "its Wilson 95 % interval against one half, a difference by the 95 % interval of the mean per-seed "
             "difference against 0; a part holds, fails or is undecided. A claim **agrees** when every part holds, "
             "**disagrees** when none does, and is reproduced **partly** otherwise. Where troopers departs from the "
             "paper's text, and what that changes, is measured in troopers' `docs/deviations.md`.", "",
             "| figure | the paper | parts that hold | verdict |", "|---|---|---|---|"]
    claims = [(s, c) for s in scenes for c in s.claims()]
    for _, c in claims:
        held = sum(p.holds is True for p in c.parts)
        lines.append(f"| [{c.figure}](#fig-{c.figure}) | {c.paper} | {held} of {len(c.parts)} | {c.verdict} |")
    baselines = {s.name: _baselines(s) for s in scenes}
    wins = [w for _, scene_wins in baselines.values() for w in scene_wins]
    lines += ["", "**Where a baseline beats the paper's method.** " + (" ".join(wins) if wins else
              "Nowhere: no baseline reaches 99 % significantly sooner than `leader` on these scenes."), ""]
    for s, c in claims:
        lines += [f"## Fig. {c.figure}", "", f"![fig. {c.figure}](fig{c.figure}.png)", "",
                  f"**Paper.** {c.paper}", "", f"**Measured** (`scenarios/{SCENES[s.name][0]}`): **{c.verdict}**.", ""]
        lines += [f"- {MARK[p.holds]}: {p.says}. {p.measured}." for p in c.parts]
        lines += ["", *([f"*{c.note}*", ""] if c.note else [])]
        if c.figure in (5, 7):
            lines += [_curve_line(s), ""]
        else:
            lines += [s.comparison.markdown(), *baselines[s.name][0], ""]
    for s in scenes:
        atomic_write_text(out_dir / f"{s.name}.csv", s.comparison.csv())
        written.append(out_dir / f"{s.name}.csv")
    atomic_write_text(out_dir / "report.md", "\n".join(lines))
    written.append(out_dir / "report.md")
    return written
