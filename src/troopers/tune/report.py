"""What a tuning study writes: best.toml, trials.csv, evaluation.csv, figures and report.md."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any, Sequence

from .._files import atomic_write_text
from ..stats import mean_ci, wilson_interval
from .objective import _t99
from .study import Study


def _csv_text(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    import csv

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if v is None else (json.dumps(v) if isinstance(v, (list, dict)) else v) for v in r])
    return buf.getvalue()


def _write_trials_csv(path: Path, study: Study, trials: Sequence[Any], states: Any) -> None:
    names = [p.name for p in study.tuned]
    header = ["number", "state", "score", "completion", "mean_t99", "mean_explored", "pruned_after_stage", "wall_s", *names, "error"]
    rows = []
    for t in trials:
        if study.objective == "multi":
            value = None
        else:
            value = t.value if t.state == states.COMPLETE else (
                t.intermediate_values[t.last_step] if t.state == states.PRUNED and t.last_step is not None else None)
        rows.append([t.number, t.state.name, value, t.user_attrs.get("completion"), t.user_attrs.get("mean_t99"),
                     t.user_attrs.get("mean_explored"), t.user_attrs.get("pruned_after_stage"), t.user_attrs.get("wall_s"),
                     *(t.params.get(n) for n in names), t.user_attrs.get("error")])
    atomic_write_text(path, _csv_text(header, rows))


def _write_eval_csv(path: Path, evaluation: dict[str, list[dict[str, Any]]]) -> None:
    cols = ["params", "set", "map", "seed", "status", "termination", "explored_fraction", "t_90", "t_99", "t_max", "error"]
    rows = []
    for key, runs in evaluation.items():
        which, part = key.split("/")
        rows += [[which, part, *(r.get(c) for c in cols[2:])] for r in runs]
    atomic_write_text(path, _csv_text(cols, rows))


def _importances(ostudy: Any, optuna: Any, study: Study) -> dict[str, float]:
    """Parameter importances (PED-ANOVA where Optuna has it: no scikit-learn needed), over the
    completed trials; empty when there are too few of them or a single parameter."""
    complete = ostudy.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    names = [p.name for p in study.tuned]
    if len(complete) < 2 or not names:
        return {}
    if len(names) == 1:
        return {names[0]: 1.0}
    imp = optuna.importance
    evaluator = imp.PedAnovaImportanceEvaluator() if hasattr(imp, "PedAnovaImportanceEvaluator") else None
    target = (lambda t: -t.values[0] * 1e6 + t.values[1]) if study.objective == "multi" else None
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if evaluator is None:
                from importlib.util import find_spec

                if find_spec("sklearn") is None:
                    return {}
            found = imp.get_param_importances(ostudy, evaluator=evaluator, params=names, target=target)
    except (ValueError, RuntimeError, ZeroDivisionError):
        return {}
    return {k: float(v) for k, v in found.items()}


def _trial_value(t: Any, study: Study, states: Any) -> float | None:
    if study.objective == "multi":
        return t.user_attrs.get("score")
    if t.state == states.COMPLETE:
        return float(t.value)
    if t.state == states.PRUNED and t.last_step is not None:
        return float(t.intermediate_values[t.last_step])
    return None


def _figures(out: Path, study: Study, trials: Sequence[Any], states: Any, importances: dict[str, float]) -> list[str]:
    try:
        from ..viz.style import new_figure, save_png
    except ImportError:
        return []
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return []
    written = []
    fig = new_figure((6.4, 3.6), layout="constrained")
    ax = fig.add_subplot()
    done = [(t.number, t.value if study.objective != "multi" else t.user_attrs.get("score"))
            for t in trials if t.state == states.COMPLETE]
    pr = [(t.number, _trial_value(t, study, states)) for t in trials if t.state == states.PRUNED]
    if done:
        ax.plot([n for n, _ in done], [v for _, v in done], "o", color="tab:blue", label="complete")
        best, xs, ys = math.inf, [], []
        for n, v in sorted(done):
            best = min(best, v)
            xs.append(n)
            ys.append(best)
        ax.step(xs, ys, where="post", color="tab:red", label="best so far")
    if pr:
        ax.plot([n for n, _ in pr], [v for _, v in pr], "x", color="0.5",
                label="pruned (value at the stage it stopped)")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (lower is better)")
    ax.set_title(f"study {study.name}: optimisation history", fontsize=10)
    ax.legend(fontsize=8)
    save_png(fig, out / "history.png")
    written.append("history.png")
    if importances:
        fig = new_figure((6.4, 0.6 + 0.4 * len(importances)), layout="constrained")
        ax = fig.add_subplot()
        names = list(importances)[::-1]
        ax.barh(names, [importances[n] for n in names], color="tab:blue")
        ax.set_xlabel("importance (PED-ANOVA, completed trials)")
        ax.set_title("parameter importances", fontsize=10)
        save_png(fig, out / "importances.png")
        written.append("importances.png")
    top = list(importances)[:2] if len(importances) >= 2 else [p.name for p in study.tuned][:2]
    pts = [(t.params.get(top[0]), t.params.get(top[1]), _trial_value(t, study, states), t.state == states.PRUNED)
           for t in trials if len(top) == 2 and t.state in (states.COMPLETE, states.PRUNED)]
    pts = [p for p in pts if p[2] is not None and isinstance(p[0], (int, float)) and isinstance(p[1], (int, float))]
    if pts:
        fig = new_figure((5.6, 4.4), layout="constrained")
        ax = fig.add_subplot()
        vals = [p[2] for p in pts]
        sc = ax.scatter([p[0] for p in pts], [p[1] for p in pts], c=vals, cmap="viridis_r",
                        marker="o", s=[18 if p[3] else 40 for p in pts], edgecolors="black", linewidths=0.4)
        fig.colorbar(sc, ax=ax, label="objective (lower is better; small: pruned)")
        for p in study.tuned:
            if p.name == top[0] and p.log:
                ax.set_xscale("log")
            if p.name == top[1] and p.log:
                ax.set_yscale("log")
        ax.set_xlabel(top[0])
        ax.set_ylabel(top[1])
        ax.set_title("objective against the two most important parameters", fontsize=10)
        save_png(fig, out / "objective_vs_params.png")
        written.append("objective_vs_params.png")
    return written


def _summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    k = sum(r.get("status") == "ok" and r.get("termination") == "complete" for r in rows)
    lo, hi = wilson_interval(k, n) if n else (None, None)
    reached = [r["t_99"] for r in rows if r.get("status") == "ok" and r.get("t_99") is not None]
    capped = [_t99(r) if r.get("status") == "ok" else float(r["t_max"]) for r in rows]
    m, h = mean_ci(reached)
    mc, hc = mean_ci(capped)
    ex, hx = mean_ci([r.get("explored_fraction") for r in rows if r.get("status") == "ok"])
    return {"runs": n, "complete": k, "completion": k / n if n else None, "lo": lo, "hi": hi,
            "t99": m, "t99_ci": h, "t99_n": len(reached), "t99c": mc, "t99c_ci": hc, "explored": ex, "explored_ci": hx,
            "errors": sum(r.get("status") != "ok" for r in rows)}


def summary_cells(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Table cells of a set of runs: runs, completion with its Wilson 95 % interval, mean t_99
    over the runs that reached 99 % (95 % t-interval), mean t_99 with t_max for the others, and
    the mean explored fraction."""
    s = _summary(rows)

    def ci(m: float | None, h: float | None, fmt: str = "{:.1f}") -> str:
        if m is None:
            return "never reached"
        return fmt.format(m) + ("" if h is None else f" ± {fmt.format(h)}")

    comp = "-" if s["completion"] is None else \
        f"{100 * s['completion']:.0f} % [{100 * s['lo']:.0f}, {100 * s['hi']:.0f}]"
    return [str(s["runs"]), comp, ci(s["t99"], s["t99_ci"]) + f" (n={s['t99_n']})", ci(s["t99c"], s["t99c_ci"]),
            ci(None if s["explored"] is None else 100 * s["explored"],
               None if s["explored_ci"] is None else 100 * s["explored_ci"], "{:.1f}")]


SUMMARY_HEAD = ["runs", "complete [95 % CI]", "t_99 (s), runs that reached it", "t_99 (s), t_max if not reached",
                "explored (%)"]


def _report(study: Study, ostudy: Any, best: Any, best_values: dict[str, Any], evaluation: dict[str, Any],
            importances: dict[str, float], figures: list[str], trials: Sequence[Any], states: Any, wall: float,
            ran: int, before: int, n_trials: int) -> str:
    from ..params import R_LEAD, FieldParams

    defaults = {**{f: getattr(FieldParams(), f) for f in FieldParams.__dataclass_fields__}, "r_lead": R_LEAD}
    base = study.scenario({}, study.train.maps[0])
    base_params = dict(base.params)
    n_complete = sum(t.state == states.COMPLETE for t in trials)
    n_pruned = sum(t.state == states.PRUNED for t in trials)
    n_failed = sum(t.state == states.FAIL for t in trials)
    lines = [f"# Tuning study `{study.name}`", "",
             f"Study file `{study.source}`, strategy `{study.strategy}`, objective `{study.objective}`"
             + (" (`2 N (1 - completion) + mean_t99 / t_max + (1 - mean_explored)`, N = "
                f"{study.train.runs} training runs; lower is better)" if study.objective != "multi" else
                " (maximise completion, minimise mean t_99)") + ".", "",
             f"- trials: {len(trials)} in the storage: {n_complete} complete, {n_pruned} pruned"
             f" (pruner: {study.pruner}), {n_failed} failed (interrupted, or parameters the strategy refused);"
             f" target {n_trials} finished; {ran} run now, {before} finished before",
             f"- training: {len(study.train.maps)} maps x {len(study.train.seeds)} seeds, t_max = {base.t_max:g} s, "
             f"{base.robots} robots, sensor {base.sensor_range:g} m",
             f"- sampler: TPE, seed {study.seed} (reseeded per trial from it and the number of finished trials), "
             f"{study.sampler_startup} random startup trials",
             f"- wall time of this command: {wall:.0f} s", ""]
    lines += ["## Best parameters", "",
              f"Trial {best.number}: " + (f"objective {best.value:.4f}" if study.objective != "multi" else
                                          f"completion {best.values[0]:.3f}, mean t_99 {best.values[1]:.1f} s")
              + ". `best.toml` is a scenario file with them.", "",
              "| parameter | range | best | default |", "|---|---|---|---|"]
    for p in study.params:
        value = best_values.get(p.name, p.choices[0] if p.kind == "fixed" else None)
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        default = base_params.get(p.key.removeprefix("strategy."), defaults.get(p.name, "-"))
        lines.append(f"| `{p.name}` | {p.describe()} | {shown} | {default} |")
    if importances:
        lines += ["", "## Parameter importances", "",
                  "PED-ANOVA over the completed trials (`optuna.importance.get_param_importances`); they sum to 1.", "",
                  "| parameter | importance |", "|---|---|"]
        lines += [f"| `{k}` | {v:.3f} |" for k, v in importances.items()]
    lines += ["", "## Train and test", "",
              "The best parameters and the defaults (the base scenario with `[set]`, no `[params]`), on the "
              "training maps and seeds and on the held-out test maps and seeds. Completion: Wilson 95 % "
              "interval; times: mean ± half-width of the 95 % Student-t interval.", "",
              "| parameters | set | " + " | ".join(SUMMARY_HEAD) + " |", "|---|---|" + "---|" * len(SUMMARY_HEAD)]
    for key in ("tuned/train", "tuned/test", "default/train", "default/test"):
        if key in evaluation:
            which, part = key.split("/")
            lines.append(f"| {which} | {part} | " + " | ".join(summary_cells(evaluation[key])) + " |")
    if study.test is None:
        lines += ["", "No `[test]` table in the study file: no held-out evaluation."]
    else:
        lines += ["", f"Test: {len(study.test.maps)} maps x {len(study.test.seeds)} seeds.", "",
                  "### Per test map", "", "| map | parameters | " + " | ".join(SUMMARY_HEAD) + " |",
                  "|---|---|" + "---|" * len(SUMMARY_HEAD)]
        for m in study.test.maps:
            for which in ("tuned", "default"):
                rows = [r for r in evaluation[f"{which}/test"] if r["map"] == m.label]
                lines.append(f"| {m.label} | {which} | " + " | ".join(summary_cells(rows)) + " |")
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"
