"""Sweeps: the factorial and its seeds, identical rows on every executor, resume, failures, summary."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from troopers.cli import main
from troopers.errors import ScenarioError, TroopersError
from troopers.experiments import RUN_METRICS, load_sweep, parse_sweep, read_runs, run_sweep, trial_seeds
from troopers.stats import mean_ci

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

ROOT = Path(__file__).resolve().parents[1]

#: 2 strategies x 2 team sizes x 2 seeds of 12 s on a small scene: 8 quick trials.
TINY = {"name": "tiny", "seeds": 2, "root_seed": 7, "set": {"t_max": 12.0, "map": {"source": "cup"}},
        "vary": {"strategy": {"name": ["leader", "nearest"]}, "team": {"robots": [1, 2]}}}


def _write(tmp_path: Path, data: dict, name: str = "sweep.toml") -> Path:
    def toml(table: dict, prefix: str = "") -> list[str]:
        lines, subs = [], []
        for k, v in table.items():
            (subs if isinstance(v, dict) else lines).append((k, v))
        out = [f"{k} = {json.dumps(v)}" for k, v in lines]
        for k, v in subs:
            out += [f"[{prefix}{k}]", *toml(v, f"{prefix}{k}.")]
        return out

    path = tmp_path / name
    path.write_text("\n".join(toml(data)) + "\n")
    return path


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def test_factorial_order_seeds_and_ids():
    sweep = parse_sweep(TINY)
    assert len(sweep.trials) == 8 and sweep.keys == ["strategy.name", "team.robots"]
    combos = [(dict(t.params)["strategy.name"], dict(t.params)["team.robots"], t.seed_index) for t in sweep.trials]
    assert combos == [(s, r, k) for s in ("leader", "nearest") for r in (1, 2) for k in (0, 1)]
    seeds = trial_seeds(7, 2)
    assert seeds == [int(c.generate_state(1, np.uint32)[0]) for c in np.random.SeedSequence(7).spawn(2)]
    assert [t.seed for t in sweep.trials] == seeds * 4  # every combination on the same deployments
    assert all(t.scenario.seed == t.seed and t.scenario.map == "cup" and t.scenario.t_max == 12.0 for t in sweep.trials)
    assert [t.trial_id for t in parse_sweep(TINY).trials] == [t.trial_id for t in sweep.trials]
    assert len({t.trial_id for t in sweep.trials}) == 8
    other = parse_sweep({**TINY, "root_seed": 8})
    assert {t.trial_id for t in other.trials}.isdisjoint(t.trial_id for t in sweep.trials)


def test_base_scenario_parameters_stay_with_their_strategy(tmp_path):
    (tmp_path / "base.toml").write_text('[map]\nsource = "cup"\n[strategy]\nname = "leader"\nr_lead = 4.0\n')
    sweep = parse_sweep({"scenario": "base.toml", "vary": {"strategy": {"name": ["leader", "nearest"]}}},
                        base_dir=tmp_path)
    assert [t.scenario.params for t in sweep.trials] == [(("r_lead", 4.0),), ()]


def test_map_paths_are_relative_to_the_sweep_file_and_deploy_at_their_open_point(tmp_path, monkeypatch):
    from troopers.maps import generate, write_ros_map

    (tmp_path / "maps").mkdir()
    (tmp_path / "sweeps").mkdir()
    write_ros_map(generate("rooms", 1, width_m=8, height_m=6), tmp_path / "maps" / "mine.yaml")
    (tmp_path / "base.toml").write_text('[map]\nsource = "cup"\n[team]\nstart = [5.0, 5.0]\n')
    data = {"scenario": "../base.toml", "vary": {"map": {"source": ["../maps/mine.yaml", "cup"]}}}
    ids = []
    for cwd in (tmp_path, tmp_path / "maps"):
        monkeypatch.chdir(cwd)
        sweep = parse_sweep(data, base_dir=tmp_path / "sweeps")
        mine, cup = (t.scenario for t in sweep.trials)
        assert Path(mine.map).resolve() == (tmp_path / "maps" / "mine.yaml").resolve() and cup.map == "cup"
        assert mine.starts == () and cup.starts == ((5.0, 5.0),)  # a new map: its own most open point; the base's keeps its start
        assert dict(sweep.trials[0].params)["map.source"] == "../maps/mine.yaml"
        ids.append([t.trial_id for t in sweep.trials])
    assert ids[0] == ids[1]


@pytest.mark.parametrize("change, message", [
    ({"colour": 1}, "unknown key colour"),
    ({"seeds": 0}, "seeds = 0: must be an integer >= 1"),
    ({"vary": {"team": {"robots": []}}}, "vary.team.robots = []: must be a non-empty list"),
    ({"vary": {"team": {"robots": 3}}}, "must be a non-empty list"),
    ({"vary": {"seed": [1, 2]}}, "the seeds come from seeds and root_seed"),
    ({"set": {"team": {"wheels": 4}}}, "unknown key team.wheels"),
    ({"set": {"team": {"sensor_range": -1.0}}}, "team.sensor_range = -1.0: must be a number > 0"),
    ({"vary": {"strategy": {"name": ["leader", "teleport"]}}}, "'teleport': unknown"),
    ({"set": {"map": {"source": "no-such-map.yaml"}}}, "no-such-map.yaml"),
])
def test_bad_sweep_files_name_the_problem(change, message):
    with pytest.raises(TroopersError, match=re.escape(message)):
        parse_sweep({**TINY, **change})


def test_serial_and_process_pool_give_identical_files(tmp_path):
    sweep = parse_sweep(TINY)
    serial = run_sweep(sweep, tmp_path / "serial", figures=False)
    with ProcessPoolExecutor(2) as pool:
        run_sweep(sweep, tmp_path / "pool", executor=pool, in_flight=3, figures=False)
    assert serial.ran == 8 and serial.errors == 0
    for name in ("runs.csv", "coverage.csv", "summary.csv", "summary.md", "sweep.json"):
        assert (tmp_path / "serial" / name).read_bytes() == (tmp_path / "pool" / name).read_bytes(), name
    rows = read_runs(tmp_path / "serial" / "runs.csv")
    assert [r["trial"] for r in rows] == list(range(8))
    assert all(r["status"] == "ok" and r["steps"] > 0 and 0 < r["explored_fraction"] <= 1 for r in rows)
    assert all(r["robots"] == r["team.robots"] and r["strategy"] == r["strategy.name"] for r in rows)


def test_rows_hold_every_summary_metric(tmp_path):
    from troopers.scenario import run_scenario

    sweep = parse_sweep({**TINY, "seeds": 1, "vary": {"strategy": {"name": ["nearest"]}}})
    run_sweep(sweep, tmp_path, figures=False)
    (row,) = read_runs(tmp_path / "runs.csv")
    summary = run_scenario(sweep.trials[0].scenario).summary
    assert set(summary) - set(RUN_METRICS) == {"seed", "wall_clock_s", "events"}
    assert {k: row[k] for k in RUN_METRICS} == {k: summary[k] for k in RUN_METRICS}
    curve = _rows(tmp_path / "coverage.csv")[1:]
    assert [float(t) for _, t, _ in curve][:3] == [0.0, 1.0, 2.0]
    assert float(curve[-1][2]) == row["explored_fraction"] and float(curve[-1][1]) == row["sim_time"]


def test_parquet_holds_the_same_table(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    run_sweep(parse_sweep({**TINY, "seeds": 1}), tmp_path, figures=False)
    table = pq.read_table(tmp_path / "runs.parquet").to_pylist()
    rows = read_runs(tmp_path / "runs.csv")
    assert len(table) == len(rows) == 4
    for got, want in zip(table, rows):
        assert got["trial_id"] == want["trial_id"] and got["t_99"] == want["t_99"] and got["steps"] == want["steps"]


def test_summary_matches_a_recomputation_from_runs_csv(tmp_path):
    run_sweep(parse_sweep(TINY), tmp_path, figures=False)
    runs = _rows(tmp_path / "runs.csv")
    head, body = runs[0], [dict(zip(runs[0], r)) for r in runs[1:]]
    summary = list(csv.DictReader(open(tmp_path / "summary.csv")))
    assert len(summary) == 4
    for s in summary:
        group = [r for r in body if r["strategy.name"] == s["strategy.name"] and r["team.robots"] == s["team.robots"]]
        assert int(s["runs"]) == len(group) == 2
        assert float(s["completion_rate"]) == np.mean([r["termination"] == "complete" for r in group])
        t99 = [float(r["t_99"]) for r in group if r["t_99"]]
        assert int(s["t_99_runs"]) == len(t99)
        if t99:
            assert float(s["t_99_mean"]) == pytest.approx(np.mean(t99), rel=1e-12)
        path_mean, path_half = mean_ci(float(r["path_length_total"]) for r in group)
        assert float(s["path_length_mean"]) == pytest.approx(path_mean, rel=1e-12)
        assert float(s["path_length_ci95"]) == pytest.approx(path_half, rel=1e-12)
    assert "trial_id" in head and "leader" in (tmp_path / "summary.md").read_text()


def test_interrupted_sweep_resumes_without_losing_or_repeating_a_trial(tmp_path):
    sweep = parse_sweep(TINY)
    whole = tmp_path / "whole"
    run_sweep(sweep, whole, figures=False)

    part = tmp_path / "part"

    def stop_after_three(done: int, total: int) -> None:
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, part, progress=stop_after_three, figures=False)
    assert len(_rows(part / "runs.csv")) == 1 + 3
    with open(part / "runs.csv", "a") as fh:  # a hard kill in the middle of writing a row
        fh.write("5,abc,leader")
    with pytest.raises(ScenarioError, match="--resume"):
        run_sweep(sweep, part, figures=False)
    seen = []
    again = run_sweep(sweep, part, resume=True, progress=lambda done, total: seen.append(done), figures=False)
    assert (again.skipped, again.ran) == (3, 5) and seen[0] == 3 and seen[-1] == 8
    for name in ("runs.csv", "coverage.csv", "summary.csv"):
        assert (part / name).read_bytes() == (whole / name).read_bytes(), name
    assert run_sweep(sweep, part, resume=True, figures=False).ran == 0


def test_resume_refuses_another_sweep_definition(tmp_path):
    run_sweep(parse_sweep({**TINY, "seeds": 1}), tmp_path, figures=False)
    with pytest.raises(ScenarioError, match="different sweep definition"):
        run_sweep(parse_sweep(TINY), tmp_path, resume=True, figures=False)


def test_a_failing_trial_is_recorded_and_the_sweep_goes_on(tmp_path):
    data = {"seeds": 1, "set": {"t_max": 5.0, "map": {"source": "cup"}},
            "vary": {"team": {"start": [[5.0, 5.0], [0.02, 0.02]]}}}  # the second start is in the wall
    done = run_sweep(parse_sweep(data), tmp_path, figures=False)
    ok, bad = read_runs(tmp_path / "runs.csv")
    assert (done.ran, done.errors) == (2, 1)
    assert ok["status"] == "ok" and bad["status"] == "error" and "StartPositionError" in bad["error"]
    assert bad["steps"] is None
    assert [(s["errors"], s["runs"]) for s in done.summary] == [(0, 1), (1, 0)]
    assert "1 trial(s) failed" in (tmp_path / "summary.md").read_text()


def test_ready_sweep_files():
    smoke = load_sweep(ROOT / "sweeps" / "smoke.toml")
    assert len(smoke.trials) <= 20
    paper = load_sweep(ROOT / "sweeps" / "paper.toml")
    assert len(paper.trials) == 4 * 5 * 5 * 10
    assert {dict(t.params)["strategy.name"] for t in paper.trials} == {"leader", "field", "nearest", "utility", "random"}
    assert {t.scenario.robots for t in paper.trials} == {2, 3, 4, 5, 6}
    fig4 = [t.scenario for t in paper.trials if dict(t.params)["scenario"].endswith("paper-fig4.toml")]
    assert {s.sensor_range for s in fig4} == {1.5} and {s.starts for s in fig4} == {((5.0, 1.0),)}


def test_cli_sweep_writes_summary_and_figures(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    path = _write(tmp_path, {**TINY, "vary": {"strategy": {"name": ["nearest"]}, "team": {"robots": [1, 2]}}})
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    for name in ("runs.csv", "coverage.csv", "timings.csv", "summary.csv", "summary.md", "t99_vs_team.png", "coverage.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0, name
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "w0")]) == 2
    assert main(["sweep", str(path), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert not (tmp_path / "w0").exists()


def _wait_for(predicate, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise TimeoutError("Dask processes did not start")
        time.sleep(0.2)


def test_dask_scheduler_and_two_workers_give_the_same_rows(tmp_path):
    pytest.importorskip("distributed")
    dask = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
    if dask is None:
        pytest.skip("the dask command is not installed")
    path = _write(tmp_path, TINY)
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(info)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        _wait_for(lambda: info.exists() and info.stat().st_size > 0)
        address = json.loads(info.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                                           "--host", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        assert main(["sweep", str(path), "--scheduler", address, "--out", str(tmp_path / "dask"), "--quiet"]) == 0
    finally:
        for p in procs:
            os.kill(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
    run_sweep(parse_sweep(TINY), tmp_path / "serial", figures=False)
    assert _rows(tmp_path / "dask" / "runs.csv") == _rows(tmp_path / "serial" / "runs.csv")
